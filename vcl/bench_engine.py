"""What a period of one session costs in the engine, and what the alternatives measured against
the engine's choices cost (`vcl bench --engine`; docs/architecture.md quotes a kept run).

On DC motor + PID in Auto following a sine set point, a period of 50 steps of 1 ms:

* the whole period (`vcl.engine.Simulation.advance`), wall clock and CPU;
* the compiled function of that period alone, called as the engine calls it (through its
  buffer, `vcl.compile.Evaluation`) and through CasADi's DM conversion, which the buffer
  replaced; the two must give the same numbers to the last bit;
* the same function for a class of sessions: one buffered call per session against one call
  of CasADi's ``map`` over all of them, per session (batched stepping's premise);
* a whole period of that class, each session advanced by itself against all of them together
  (`vcl.engine.advance_together`, what the server does at real time), per session; the two
  must record the same numbers to the last bit;
* the period's function built as native code (`vcl.native`, what the server does for a
  structure a class shares), alone and for the class together; again the same bits.

Each figure is CPU time of the measuring thread (the period's also wall clock), the median of
several repeats, the figures compared timed in turn within each repeat: a ratio holds on a
loaded machine where the wall-clock figures do not.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from . import native
from .compile import _BACKGROUND, _NATIVE, Evaluation
from .engine import Simulation, advance_together
from .signals import Signal

__all__ = ["EngineFigures", "engine_bench", "format_engine"]


@dataclass(frozen=True)
class EngineFigures:
    """Microseconds (medians of ``repeats``), per period of ``steps`` steps."""

    steps: int
    repeats: int
    sessions: int
    period_us: float  # Simulation.advance, wall clock
    period_cpu_us: float  # the same, CPU time of this process (as are the figures below)
    buffer_us: float  # the period's compiled function through its buffer
    dm_us: float  # the same function through a DM argument and result
    identical: bool  # the buffer's and the DM's results agree to the last bit
    per_session_us: float  # one buffered call per session, per session
    mapped_us: float  # one mapped call over every session, per session
    mapped_identical: bool  # the mapped call's results are the calls' one by one, to the bit
    alone_us: float = 0.0  # a whole period of each session by itself, per session
    together_us: float = 0.0  # the same period of all of them together, per session
    together_identical: bool = False  # both recorded the same numbers, to the bit
    native_us: float = 0.0  # the period's function as native code, through its buffer
    native_together_us: float = 0.0  # the class's period together, on native code
    native_identical: bool = False  # native code gave the virtual machine's bits, everywhere

    @property
    def casadi_share(self) -> float:
        """The compiled function's part of a period's CPU."""
        return self.buffer_us / self.period_cpu_us

    def as_dict(self) -> dict[str, Any]:
        return asdict(self) | {"casadi_share": self.casadi_share}


def _medians_us(fns: list[Callable[[], object]], calls: int, repeats: int) -> list[float]:
    """CPU microseconds a call of each of ``fns``, medians of ``repeats``, the functions timed in
    turn within each repeat (so that a change of the machine's load shows in all of them).

    CPU time of the calling thread: the process's other threads (the engine's packer, which
    the first call of each function may set to work and which is let finish first; a native
    library's loader, the numerical libraries' spinning workers) would otherwise be counted
    in it, which doubled the native code's figure.
    """
    for fn in fns:
        fn()
    _settle()
    runs: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for fn, out in zip(fns, runs, strict=True):
            t0 = time.thread_time()
            for _ in range(calls):
                fn()
            out.append((time.thread_time() - t0) / calls * 1e6)
    return [statistics.median(r) for r in runs]


def engine_bench(repeats: int = 7, calls: int = 500, sessions: int = 100,
                 progress: Callable[[str], None] = lambda s: None) -> EngineFigures:
    """Measure the figures of `EngineFigures` (in this process, no server)."""
    from .bench import bench_simulation

    sim = bench_simulation()
    sim.set_signal("setpoint:omega", Signal("sine", amplitude=1.0, period=5.0))
    steps = sim.settings.period_steps
    progress("a period of DC motor + PID ...")
    for _ in range(200):  # past the step's start, every chunk shape packed
        sim.advance(steps)
    walls, cpus = [], []
    for _ in range(repeats):  # one pass for both clocks
        w0, c0 = time.perf_counter(), time.thread_time()
        for _ in range(calls):
            sim.advance(steps)
        walls.append((time.perf_counter() - w0) / calls * 1e6)
        cpus.append((time.thread_time() - c0) / calls * 1e6)
    period, period_cpu = statistics.median(walls), statistics.median(cpus)

    # The function and argument of the period the engine calls: the one it called last.
    seen: list[tuple[Evaluation, np.ndarray]] = []
    call = Evaluation.__call__

    def spy(self: Evaluation, parts: list[Any]) -> np.ndarray:
        seen.append((self, np.concatenate(parts)))
        return call(self, parts)

    Evaluation.__call__ = spy  # type: ignore[method-assign]
    try:
        sim.advance(steps)
    finally:
        Evaluation.__call__ = call  # type: ignore[method-assign]
    ev, arg = seen[-1]
    progress("its compiled function, through the buffer and through DM ...")
    by_buffer = ev([arg])
    by_dm = np.asarray(ev.fn(ca.DM(arg))).ravel()
    identical = bool(np.array_equal(by_buffer, by_dm))
    buffer_us, dm_us = _medians_us([lambda: ev([arg]),
                                    lambda: np.asarray(ev.fn(ca.DM(arg))).ravel()],
                                   calls, repeats)

    progress(f"{sessions} sessions: a call each, or one mapped call ...")
    # Each session its own state: the argument's first entries are z0.
    args = np.repeat(arg[:, None], sessions, axis=1)
    nz = sim.x.size + sim.xc.size
    args[:nz] += np.linspace(0.0, 1e-3, sessions)[None, :]
    columns = [np.ascontiguousarray(args[:, j]) for j in range(sessions)]
    mapped = Evaluation(ev.fn.map(sessions))
    flat = [args.ravel(order="F")]
    one_by_one = np.stack([ev([c]) for c in columns], axis=1)
    mapped_identical = bool(np.array_equal(mapped(flat).reshape(one_by_one.shape, order="F"),
                                           one_by_one))
    rounds = max(1, 4 * calls // sessions)
    each, together = (us / sessions for us in _medians_us(
        [lambda: [ev([c]) for c in columns], lambda: mapped(flat)], rounds, repeats))

    progress(f"{sessions} sessions, a whole period each by itself or all together ...")
    alone, batch, identical_class = _two_classes(sessions, steps)
    alone_us, together_us = (us / sessions for us in _medians_us(
        [lambda: [s.advance(steps) for s in alone],
         lambda: advance_together(batch, [steps] * sessions)], max(1, calls // sessions),
        repeats))
    figures = EngineFigures(steps=steps, repeats=repeats, sessions=sessions, period_us=period,
                            period_cpu_us=period_cpu, buffer_us=buffer_us, dm_us=dm_us,
                            identical=identical, per_session_us=each, mapped_us=together,
                            mapped_identical=mapped_identical, alone_us=alone_us,
                            together_us=together_us, together_identical=identical_class)
    if not native.configure(True).enabled:
        return figures
    progress("the period's function as native code (a C compiler builds it) ...")
    built = native.build(ev.fn)
    if built is None:
        return figures
    fast = Evaluation(built)
    prog = batch[0]._program()
    for key in [k for k in prog._pinned if k[0] == steps]:
        prog._go_native(key)  # what a class's batch asks for in the server
    _settle()
    # Alone, a session's chunks take the variants for its constant rows: CasADi's machine.
    alone, batch, same_class = _two_classes(sessions, steps)
    same = same_class and np.array_equal(fast([arg]), by_buffer)
    (native_us,) = _medians_us([lambda: fast([arg])], calls, repeats)
    (native_together,) = _medians_us([lambda: advance_together(batch, [steps] * sessions)],
                                     max(1, calls // sessions), repeats)
    return replace(figures, native_us=native_us, native_together_us=native_together / sessions,
                   native_identical=same)


def _settle() -> None:
    """Wait until the engine's background threads (the packer, the native builder: one thread
    each) have done what was asked of them so far."""
    for pool in (_BACKGROUND, _NATIVE):
        pool.submit(lambda: None).result()


def _two_classes(sessions: int, steps: int) -> tuple[list[Simulation], list[Simulation], bool]:
    """Two equal classes (`_class`), the first stepped a period each by itself and the second
    together, and whether both recorded the same numbers to the last bit."""
    alone, batch = _class(sessions), _class(sessions)
    same = all(np.array_equal(a, b) for a, b in zip(
        [s.advance(steps) for s in alone], advance_together(batch, [steps] * sessions),
        strict=True))
    return alone, batch, same


def _class(sessions: int) -> list[Simulation]:
    """DC motor + PID sessions following sine set points of their own, warmed (as the server
    warms a structure in a worker) and run past their first periods."""
    from .bench import bench_simulation

    sims = []
    for i in range(sessions):
        sim = bench_simulation()
        sim.set_signal("setpoint:omega", Signal("sine", amplitude=1.0, period=5.0 + 0.01 * i))
        sim.prepare()
        sim.advance(20 * sim.settings.period_steps)
        sims.append(sim)
    return sims


def format_engine(f: EngineFigures) -> str:
    return "\n".join([
        f"A period ({f.steps} steps, DC motor + PID in Auto, sine set point), medians of "
        f"{f.repeats}:",
        f"  Simulation.advance:                 {f.period_cpu_us:8.1f} us CPU "
        f"({f.period_us:.1f} us wall clock)",
        f"  its compiled function (buffer):     {f.buffer_us:8.1f} us "
        f"({100 * f.casadi_share:.0f} % of the period's CPU)",
        f"  the same through DM:                {f.dm_us:8.1f} us "
        f"({'bit-identical' if f.identical else 'DIFFERENT results'})",
        f"  {f.sessions} sessions, a call each:       {f.per_session_us:8.1f} us a session",
        f"  {f.sessions} sessions, one mapped call:   {f.mapped_us:8.1f} us a session "
        f"({'bit-identical' if f.mapped_identical else 'DIFFERENT results'})",
        f"  {f.sessions} sessions, a period each alone:  {f.alone_us:8.1f} us a session",
        f"  {f.sessions} sessions, a period together:   {f.together_us:8.1f} us a session "
        f"({'bit-identical' if f.together_identical else 'DIFFERENT results'})",
        *([f"  its compiled function, native code:  {f.native_us:8.1f} us",
           f"  {f.sessions} sessions together, native:    {f.native_together_us:8.1f} us a session "
           f"({'bit-identical' if f.native_identical else 'DIFFERENT results'})"]
          if f.native_us else []),
    ])
