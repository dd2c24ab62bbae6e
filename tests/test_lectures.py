"""Lecture parts without a browser (issue 10): join codes, the fork's own copy of the run, the
instructor's token kept out of the log."""

from __future__ import annotations

import numpy as np

from vcl.engine import Simulation
from vcl.registry import default_registry
from vcl.sessions.lecture import _ALPHABET, fork_simulation, new_code
from vcl.signals import Signal
from vcl.web.security import redact


def test_join_codes_avoid_look_alike_characters():
    taken = {new_code(set()) for _ in range(200)}
    assert all(len(c) == 6 and set(c) <= set(_ALPHABET) for c in taken)
    assert not set("01OI") & set(_ALPHABET)
    assert new_code(taken) not in taken


def test_a_fork_runs_on_its_own_and_leaves_the_lecture_as_it_was():
    reg = default_registry([])
    sim = Simulation(reg.plants["fopdt"]({"theta": 1.0}), reg.controllers["pid"]())
    sim.set_mode("auto")
    sim.set_signal("setpoint:y", Signal(kind="step", amplitude=1.0, start=0.5))
    sim.advance(3000)
    fork = fork_simulation(sim)
    assert fork.t == sim.t and np.array_equal(fork.x, sim.x)
    before_cols, before = sim.history.table()
    fork.set_controller_params({"Kc": 5.0})
    fork.advance(2000)  # appends to its own history and dead-time buffer
    after_cols, after = sim.history.table()
    assert after_cols == before_cols and np.array_equal(after, before, equal_nan=True)
    sim.advance(2000)  # the lecture goes on with its own gain
    _, ours = sim.history.table()
    _, theirs = fork.history.table()
    assert ours.shape == theirs.shape
    assert np.array_equal(ours[:before.shape[0]], theirs[:before.shape[0]], equal_nan=True)
    y = sim.history.all_columns().index("y")
    assert not np.allclose(ours[-1, y], theirs[-1, y])  # Kc 1 and Kc 5 part ways
    assert sim.controller.params["Kc"] == 1.0


def test_the_instructor_token_is_redacted_from_the_access_log():
    line = 'GET /?instructor=s3cr3t-T0ken HTTP/1.1'
    assert redact(line) == 'GET /?instructor=… HTTP/1.1'
    assert redact("/lab/hw/?student=ann&instructor=abc") == "/lab/hw/?student=ann&instructor=…"
