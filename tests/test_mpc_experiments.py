"""What the MPC experiments (templates/experiments/2x_mpc_*.md) tell students to see, through
the engine."""

from __future__ import annotations

import numpy as np
import pytest

from vcl.controller import ControlStructure
from vcl.docs_render import experiments_dir
from vcl.engine import Simulation
from vcl.registry import Registry
from vcl.signals import Signal

REG = Registry.discover(entry_points=False)


def _text(stem: str) -> str:
    return (experiments_dir() / f"{stem}.md").read_text(encoding="utf-8")


def _final(sim: Simulation, name: str, t: float) -> float:
    cols, data = sim.history.table()
    return float(data[np.argmin(np.abs(data[:, 0] - t)), cols.index(name)])


def test_20_method_I_on_the_reactor():
    text = _text("20_mpc_method_I_cstr")
    assert "0.11" in text and "0.878" in text and "0.659" in text
    sim = Simulation(REG.plant("cstr")(), REG.controller("mpc")({"row": 1}))
    y = sim.controller_signals().y
    assert (round(y[0], 3), round(y[1], 3)) == (0.878, 0.659)
    sim.set_signal("setpoint:c", Signal("constant", offset=float(y[0])))
    sim.set_signal("setpoint:h", Signal("constant", offset=float(y[1])))
    sim.set_mode("auto")
    sim.set_signal("setpoint:c", Signal("step", offset=float(y[0]), amplitude=-0.05, start=5))
    sim.advance(40_000)
    assert _final(sim, "Tc", 39.9) > 300.0  # the coolant temperature rises
    assert abs(_final(sim, "e_c", 39.9)) < 1e-6
    sim.set_signal("disturbance:dF0", Signal("step", amplitude=0.01, start=40))
    sim.advance(60_000)
    assert _final(sim, "F", 99.9) == pytest.approx(0.11, abs=1e-7)
    assert abs(_final(sim, "e_h", 99.9)) < 1e-6 and abs(_final(sim, "e_c", 99.9)) < 1e-6


def test_21_row_23_with_the_estimator():
    _text("21_mpc_row23_estimator")
    sim = Simulation(REG.plant("linear")({"preset": 2, "gain": 1.2}),
                     REG.controller("mpc")({"row": 23}))
    sim.set_structure(ControlStructure(("Tc", "F"), ("yc", "yh")))
    sim.set_mode("auto")
    sim.set_signal("setpoint:yc", Signal("step", amplitude=0.02, start=5))
    sim.set_signal("setpoint:yh", Signal("step", amplitude=0.02, start=5))
    sim.set_signal("disturbance:d", Signal("step", amplitude=1.0, start=100))
    sim.advance(150_000)
    ctrl = sim.controller
    sim.set_controller_params({"lx": 0.8})
    assert sim.controller is ctrl  # no rebuild
    sim.advance(150_000)
    assert abs(_final(sim, "e_yc", 299)) < 1e-8 and abs(_final(sim, "e_yh", 299)) < 1e-8


def _plant_c(row: int) -> Simulation:
    sim = Simulation(REG.plant("linear")({"preset": 5, "gain": 1.2}),
                     REG.controller("mpc")({"row": row, "Np": 5, "Nc": 4}))
    sim.set_mode("auto")
    return sim


@pytest.mark.slow
@pytest.mark.parametrize(("row", "follows"), [(37, True), (1, False)])
def test_22_method_IV_follows_a_ramp(row, follows):
    _text("22_mpc_method_IV_ramp")
    sim = _plant_c(row)
    sim.set_signal("setpoint:y1", Signal("ramp", amplitude=0.01, start=5))
    sim.advance(150_000)
    e_end, e_before = _final(sim, "e_y1", 149), _final(sim, "e_y1", 120)
    if follows:
        assert abs(e_end) < 1e-8
    else:
        assert abs(e_end) > 1e-4 and abs(e_end - e_before) < 1e-6  # a constant error


@pytest.mark.slow
@pytest.mark.parametrize(("row", "offset"), [(1, False), (13, True), (16, True), (19, True),
                                             (22, False)])
def test_23_rows_that_leave_an_offset(row, offset):
    _text("23_mpc_find_the_offset")
    sim = _plant_c(row)
    sim.set_signal("disturbance:p", Signal("step", amplitude=0.1, start=5))
    sim.advance(120_000)
    worst = max(abs(_final(sim, "e_y1", 119)), abs(_final(sim, "e_y2", 119)))
    assert (worst > 1e-4) == offset, worst
