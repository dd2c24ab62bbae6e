"""Live tuning without kicks (issue 11): a change of gains or times in Auto leaves the MV
continuous where an integrator can absorb it, as industrial controllers do; a P-only gain change
moves the MV as its law says. References: the DC motor's steady state from its equations."""

from __future__ import annotations

import numpy as np
import pytest

from vcl.engine import Simulation
from vcl.registry import Registry
from vcl.signals import Signal

REG = Registry.discover([], entry_points=False)
MOTOR, FOPDT, PID, PI2 = (REG.plant("dc_motor"), REG.plant("fopdt"), REG.controller("pid"),
                          REG.controller("pi2"))


def _motor_at(omega: float, **pid: float) -> Simulation:
    sim = Simulation(MOTOR(), PID({"Kc": 10.0, "tau_i": 0.5, "derivative": 0, **pid}))
    sim.set_mode("auto")
    sim.set_signal("setpoint:omega", Signal(kind="constant", offset=omega))
    sim.advance(20_000)
    return sim


def test_a_gain_change_at_steady_state_gives_no_kick():
    """The issue's case: Kc 10 -> 20 at e = 0 moved V from 10.01 V to 20.01 V. The motor at
    omega = 1 needs V = (R b / K + K) omega = 10.01 V (armature and torque balance); after the
    change V stays there and so does omega."""
    sim = _motor_at(1.0)
    p = sim.plant.params
    v_steady = (p["R"] * p["b"] / p["K"] + p["K"]) * 1.0
    assert sim.probe()[0][0] == pytest.approx(v_steady, rel=1e-9)
    sim.set_controller_params({"Kc": 20.0})
    assert sim.probe()[0][0] == pytest.approx(v_steady, rel=1e-9)
    rows = sim.advance(1000)
    cols = sim.history.columns
    assert np.allclose(rows[:, cols.index("V")], v_steady, rtol=1e-9)
    assert np.allclose(rows[:, cols.index("omega")], 1.0, atol=1e-9)


def test_a_change_in_a_transient_keeps_the_mv_continuous():
    sim = _motor_at(0.0, tau_d=0.05, derivative=1)
    sim.set_signal("setpoint:omega", Signal(kind="constant", offset=1.0))
    sim.advance(150)  # in the middle of the response
    for change in ({"Kc": 25.0}, {"tau_i": 0.2}, {"tau_d": 0.1}, {"N": 3.0}):
        before = sim.probe()[0][0]
        sim.set_controller_params(change)
        assert sim.probe()[0][0] == pytest.approx(before, rel=1e-12, abs=1e-12), change
        sim.advance(37)


def test_a_p_only_gain_change_moves_the_mv_as_its_law_says():
    sim = _motor_at(1.0, integral=0)
    u, y = sim.probe()
    e = 1.0 - y[1]
    bias = sim.bias["V"]
    sim.set_controller_params({"Kc": 20.0})
    assert sim.probe()[0][0] == pytest.approx(bias + 20.0 * e, rel=1e-12)


@pytest.mark.parametrize("scheme,change", [(1, {"Ki2": 0.02}), (2, {"tau_i2": 4.0}),
                                           (3, {"Kc": 2.0, "tau_i1": 5.0}), (4, {"tau_b1": 3.0})])
def test_a_pi2_retune_keeps_the_mv_continuous(scheme, change):
    sim = Simulation(FOPDT(), PI2({"scheme": scheme}))
    sim.set_mode("auto")
    sim.set_signal("setpoint:y", Signal(kind="ramp", amplitude=0.01))
    sim.advance(30_000)
    before = sim.probe()[0][0]
    sim.set_controller_params(change)
    assert sim.probe()[0][0] == pytest.approx(before, rel=1e-12, abs=1e-12)
