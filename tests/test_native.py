"""Native code (`vcl.native`): the period a class shares, built with the machine's C compiler,
gives the same bits as CasADi's virtual machine, so that batching, `vcl replay` and the
engine's other tests (against analytic solutions and scipy) hold whichever computed a run.

The reference of every comparison here is CasADi's virtual machine; the builds use the real
compiler (gcc from Debian in CI)."""

from __future__ import annotations

import time

import casadi as ca
import numpy as np
import pytest

from tests.test_batched_stepping import _histories, _session
from vcl import native
from vcl.compile import NATIVE_FROM
from vcl.engine import EngineSettings, advance_together


@pytest.fixture
def built(tmp_path):
    """Native builds on, into a cache of this test's own; off again afterwards."""
    cfg = native.configure(True, tmp_path)
    assert cfg.enabled, "no C compiler: .ci/run installs gcc"
    yield tmp_path
    native.configure(False)


def _run(sims, ticks):
    period = sims[0].settings.period_steps
    for _ in range(ticks):
        for out in advance_together(sims, [period] * len(sims)):
            assert not isinstance(out, Exception), out
    return _histories(sims)


#: A time step of this module's own: its compiled program is shared with no other test (dt is
#: part of the compile cache's key), so its reference is surely CasADi's virtual machine.
SETTINGS = EngineSettings(dt=7e-4)


def _class() -> list:
    return [_session(i, SETTINGS) for i in range(NATIVE_FROM + 5)]


def test_a_class_on_native_code_records_the_virtual_machines_bits(built):
    native.configure(False)
    vm = _run(_class(), 30)
    prog = _class()[0]._program()
    assert all(e.fn.class_name() != "External" for e in prog._pinned.values())
    native.configure(True, built)
    # The first batch of a class asks for the build (its 10 sessions in Auto: one structure);
    # it runs in the background.
    _run(_class(), 1)
    deadline = time.monotonic() + 120
    while not any(e.fn.class_name() == "External" for e in prog._pinned.values()):
        assert time.monotonic() < deadline, "the native build never arrived"
        time.sleep(0.2)
    assert list(built.glob("native/*.so"))
    for a, b in zip(vm, _run(_class(), 30), strict=True):
        assert np.array_equal(a, b, equal_nan=True)


def test_a_build_that_gives_other_bits_is_not_used(built):
    x = ca.SX.sym("x", 3)
    # x / 3 and x * (1 / 3) round differently for some x: the last bit is checked.
    assert not native._same_bits(ca.Function("f", [x], [x / 3.0]),
                                 ca.Function("f", [x], [x * (1.0 / 3.0)]), 4)
    f = ca.Function("f", [x], [ca.sin(x) * 3.0 + ca.exp(-x)])
    assert native._same_bits(f, f, 4)


def test_a_library_is_built_once_and_then_loaded_from_the_cache(built):
    x = ca.SX.sym("x", 2)
    f = ca.Function("g", [x], [ca.cos(x) / (1.0 + x * x)])
    first = native.build(f)
    assert first is not None and first.class_name() == "External"
    libs = list(built.glob("native/*.so"))
    assert len(libs) == 1
    stamp = libs[0].stat().st_mtime_ns
    second = native.build(f)
    assert second is not None and libs[0].stat().st_mtime_ns == stamp
    arg = ca.DM([0.3, -2.0])
    assert np.array_equal(np.asarray(second(arg)), np.asarray(f(arg)))


def test_without_a_compiler_the_virtual_machine_computes_everything(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("CC", raising=False)
    try:
        assert not native.configure(True, tmp_path).enabled
        x = ca.SX.sym("x")
        assert native.build(ca.Function("h", [x], [2 * x])) is None
    finally:
        native.configure(False)
