"""A session as data and back (issue 13): a run restored from its checkpoint goes on exactly
as the run that was never interrupted, and its history is the same, row for row."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vcl.controller import ControlStructure
from vcl.engine import Simulation
from vcl.registry import default_registry
from vcl.sessions.checkpoint import Checkpoint, capture, decode_block, encode_block, restore
from vcl.signals import Signal

REG = default_registry()


def _saved(sim: Simulation) -> tuple[Checkpoint, list]:
    """Checkpoint through its wire form (JSON and bytes), as Redis would hold it."""
    blocks = [decode_block(encode_block(c, d)) for c, d in sim.history.since(0)]
    cp = capture(sim, rows=sim.history.rows, saved_at=0.0, speed=1.0, running=True, epoch=3)
    return Checkpoint.model_validate_json(cp.model_dump_json()), blocks


def _configure(case: str) -> Simulation:
    if case == "fopdt_pi2":  # dead time: the delay buffer must come along
        sim = Simulation(REG.plant("fopdt")({"theta": 0.37}), REG.controller("pi2")())
        sim.set_signal("setpoint:y", Signal(kind="ramp", amplitude=0.5, start=0.2))
    elif case == "two_tanks_lqr":  # a multivariable controller with integral states
        sim = Simulation(REG.plant("two_tanks")(), REG.controller("lqr")())
        sim.set_structure(ControlStructure(("q1", "q2"), ("h1", "h2")))
        sim.set_signal("setpoint:h2", Signal(kind="step", amplitude=0.05, start=0.3,
                                             offset=sim.controller_signals().y[1]))
    elif case == "discrete_linear_pid":  # a sampled plant: its held inputs come along
        sim = Simulation(REG.plant("linear")(), REG.controller("pid")())
        assert sim.plant.sample_time() > 0
        cv = sim.structure.cvs[0]
        sim.set_signal(f"setpoint:{cv}", Signal(kind="step", amplitude=0.1, start=0.2,
                                               offset=float(sim.controller_signals().y[0])))
    else:  # the DC motor under PID, a disturbance step and a re-pairing's new segment
        sim = Simulation(REG.plant("dc_motor")(), REG.controller("pid")())
        sim.set_signal("setpoint:omega", Signal(kind="step", amplitude=2.0, start=0.1))
        sim.set_signal("disturbance:TL", Signal(kind="step", amplitude=0.01, start=0.6))
    sim.advance(400)
    sim.set_mode("auto")
    sim.advance(733)
    return sim


@pytest.mark.parametrize("case", ["dc_motor_pid", "fopdt_pi2", "two_tanks_lqr",
                                  "discrete_linear_pid"])
def test_a_restored_run_goes_on_exactly_as_the_uninterrupted_one(case):
    a = _configure(case)
    cp, blocks = _saved(a)
    b = restore(cp, blocks, REG)
    assert json.loads(cp.model_dump_json())["epoch"] == 3
    ra, rb = a.advance(1500), b.advance(1500)
    np.testing.assert_allclose(rb, ra, rtol=0, atol=1e-12)
    ca_, ta = a.history.table()
    cb, tb = b.history.table()
    assert ca_ == cb
    np.testing.assert_array_equal(np.isnan(ta), np.isnan(tb))
    np.testing.assert_allclose(np.nan_to_num(tb), np.nan_to_num(ta), rtol=0, atol=1e-12)
    assert b.events == a.events


def test_blocks_since_a_count_are_what_was_recorded_after_it():
    sim = _configure("dc_motor_pid")
    n = sim.history.rows
    sim.advance(500)
    new = sim.history.since(n)
    assert sum(len(d) for _, d in new) == sim.history.rows - n == 50
    _, table = sim.history.table()
    np.testing.assert_array_equal(new[-1][1], table[n:][:, : len(new[-1][0])])


def test_a_checkpoint_of_other_modules_is_refused_in_plain_words():
    cp, blocks = _saved(_configure("dc_motor_pid"))
    with pytest.raises(KeyError, match="unknown plant 'motor_v2'"):
        restore(cp.model_copy(update={"plant": "motor_v2"}), blocks, REG)
    with pytest.raises(ValueError, match="does not fit"):
        restore(cp.model_copy(update={"x": [0.0]}), blocks, REG)


def test_the_redis_memory_figure_of_docs_deploy():
    """docs/deploy.md: the DC motor's history takes 6.4 kB a second, 23 MB an hour, in Redis."""
    sim = Simulation(REG.plant("dc_motor")(), REG.controller("pid")())
    sim.advance(1000)  # one second
    [(cols, data)] = sim.history.since(0)
    raw = encode_block(cols, data)
    body = len(raw) - raw.index(b"\n") - 1
    assert body == 6400
    text = (Path(__file__).parents[1] / "docs" / "deploy.md").read_text(encoding="utf-8")
    assert f"{len(cols)} recorded columns" in text and "6.4 kB a second" in text
    assert f"{body * 3600 / 1e6:.0f} MB an hour" in text


def test_set_point_tracking_off_survives_a_restore():
    # With tracking off the loop closes on the set point typed in Manual, not on the PV: a
    # restore that forgot the option would close at e = 0 and run another course.
    a = Simulation(REG.plant("dc_motor")(), REG.controller("pid")())
    a.set_setpoint_tracking(False)
    a.set_bias("V", 5.0)
    a.advance(400)
    cp, blocks = _saved(a)
    b = restore(cp, blocks, REG)
    assert not b.track_setpoint
    for sim in (a, b):
        sim.set_mode("auto")
    np.testing.assert_allclose(b.advance(800), a.advance(800), rtol=0, atol=1e-12)
