"""Batched stepping (issue 13): sessions of one compiled structure advance together, one mapped
call into CasADi for all of them, and each ends exactly where it would have alone.

The reference is the same sessions stepped one by one (`Simulation.advance`), which the engine's
other tests check against analytic solutions and scipy; here every recorded number must agree
to the last bit (the issue asks 1e-12), failures included."""

from __future__ import annotations

import numpy as np
import pytest

from tests._helpers import test_registry
from vcl.engine import Diverged, EngineSettings, Simulation, advance_together
from vcl.signals import Signal

REG = test_registry()

#: A class whose sessions differ in everything a session may change without a new structure.
SIGNALS = [
    Signal("sine", amplitude=1.0, period=2.0),
    Signal("step", amplitude=0.5, start=0.5),  # at a period's end: a jump the left limit serves
    Signal("square", amplitude=0.3, period=0.35, duty=0.4),  # edges inside periods too
    Signal("ramp", amplitude=0.2, start=0.1),
    Signal("constant", offset=0.7),
    Signal("pulse", amplitude=1.0, period=0.8, duty=0.25, start=0.33),
]


def _session(i: int, settings: EngineSettings | None = None) -> Simulation:
    plant = REG.plant("dc_motor")({"J": 0.01 * (1 + 0.1 * i), "R": 1.0 + 0.05 * i})
    sim = Simulation(plant, REG.controller("pid")({"Kc": 1.0 + 0.3 * i, "tau_i": 0.4 + 0.05 * i,
                                                    "tau_d": 0.01 * (i % 3)}),
                     settings or EngineSettings())
    sim.set_signal("setpoint:omega", SIGNALS[i % len(SIGNALS)])
    if i % 4 == 3:  # Manual, its MV driven by a signal of its own
        sim.set_signal("mv:V", SIGNALS[(i + 1) % len(SIGNALS)])
    else:
        sim.set_mode("auto")
    if i % 5 == 2:
        sim.set_signal("disturbance:TL", Signal("step", amplitude=0.01, start=0.9))
    sim.prepare()  # as the server does in a worker: the shapes a batch maps are built
    return sim


def _histories(sims: list[Simulation]) -> list[np.ndarray]:
    return [s.history.table()[1] for s in sims]


def test_a_class_stepped_together_ends_where_each_session_ends_alone():
    together = [_session(i) for i in range(13)]
    alone = [_session(i) for i in range(13)]
    period = together[0].settings.period_steps
    counts: dict[str, int] = {}
    for tick in range(40):
        if tick == 17:  # a retuning and a mode change mid-run, the same in both classes
            for sims in (together, alone):
                sims[4].set_controller_params({"Kc": 5.0})
                sims[3].set_mode("auto")
                sims[8].set_plant_params({"b": 0.3})
        steps = [period] * len(together)
        if tick % 7 == 3:
            steps[1] = period // 2  # a shorter tick (a session catching up, a late wake-up)
        results = advance_together(together, steps, counts)
        for sim, n, out in zip(alone, steps, results, strict=True):
            assert isinstance(out, np.ndarray), out
            np.testing.assert_array_equal(out, sim.advance(n))
    for a, b in zip(_histories(together), _histories(alone), strict=True):
        assert a.shape == b.shape and a.shape[0] >= 150
        np.testing.assert_array_equal(a, b)  # NaN (r and e in Manual) equal NaN
    for a, b in zip(together, alone, strict=True):
        assert a.k == b.k and np.array_equal(a.x, b.x) and np.array_equal(a.xc, b.xc)
    # It was batched: every session but session 1 in every tick was computed by a mapped call
    # (session 1, off the record grid after its shorter ticks, steps alone until back on it).
    assert counts["together"] + counts["alone"] == 40 * 13
    assert counts["together"] >= 40 * 12, counts
    assert any(size >= 8 for _, size in together[0].wiring().program._mapped)


def test_a_session_that_fails_in_a_batch_fails_alone_and_the_others_go_on():
    together = [_session(i) for i in range(8)]  # Manual: 3 and 7, a batch of two
    alone = [_session(i) for i in range(8)]
    for sims in (together, alone):
        # An electrical pole at -R/L = -1e5 1/s: RK4 at 1 ms is unstable there (|lambda dt| >
        # 2.79) and the current passes 1e9 within a few steps.
        sims[2].set_plant_params({"R": 100.0, "L": 1e-3})
        # Session 3 is in Manual: its MV saturates at 24 V until the ramp overflows.
        sims[3].set_signal("mv:V", Signal("ramp", amplitude=1e308, offset=1.7e308, start=0.2))
    period = together[0].settings.period_steps
    failed: dict[int, str] = {}
    for _ in range(12):
        live = [i for i in range(8) if i not in failed]
        results = advance_together([together[i] for i in live], [period] * len(live))
        for i, out in zip(live, results, strict=True):
            if isinstance(out, Exception):
                assert isinstance(out, Diverged)
                with pytest.raises(Diverged) as alone_exc:
                    alone[i].advance(period)
                assert str(out) == str(alone_exc.value)
                np.testing.assert_array_equal(out.rows, alone_exc.value.rows)
                failed[i] = str(out)
            else:
                np.testing.assert_array_equal(out, alone[i].advance(period))
    assert set(failed) == {2, 3}
    assert "diverged at t = " in failed[2]
    assert "the signal mv:V is not a finite number" in failed[3]
    for a, b in zip(_histories(together), _histories(alone), strict=True):
        np.testing.assert_array_equal(a, b)


def test_held_signals_give_the_number_the_signal_gives():
    t = np.linspace(0.0, 2.0, 101)
    for sig in SIGNALS + [Signal("step", amplitude=2.0, offset=-1.0, start=0.0)]:
        for since in (0.0, 0.5, 1.5):
            v = sig.held(since)
            if v is not None:
                assert np.array_equal(sig(t[t >= since]), np.full((t >= since).sum(), v))
    assert Signal("step", amplitude=1.0, start=0.5).held(0.4) is None
    assert Signal("sine", amplitude=1.0).held(10.0) is None
