"""Where a server's slow work runs, so that no session's frames ever wait for it.

Three pools, one job each:

* ``threads``: short numpy work on snapshots (history windows, the analysis's inputs, the
  controller actions such as tuning) in two threads;
* ``compiler``: one thread compiling new structures (measured: while a 450-tank cascade
  compiles for 1 s there, the event loop's longest wait is some 20 ms);
* ``analysis``: a process pool for the analysis itself. python-control on a large plant is
  seconds of Python-heavy work that holds the interpreter lock for up to 1.5 s at a time (a
  450-tank cascade: 10.7 s in all); in another process it delays nobody. The analysis takes
  plain data (`vcl.analysis.AnalysisInput`), so plugin classes need not import there.
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

__all__ = ["Workers", "lower_priority", "NICE"]

log = logging.getLogger("vcl.workers")


#: Niceness of the compile thread and the analysis processes: on a busy machine the real-time
#: sessions get the cores first, and slow work waits (Linux; elsewhere it is a no-op).
NICE = 10


def lower_priority() -> None:
    """Initializer of the slow pools: lower this thread's (or process's) scheduling priority."""
    import os
    import threading

    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), NICE)
    except (AttributeError, OSError):  # not Linux, or not allowed: run at normal priority
        pass


def _follow_parent(server: int) -> None:
    """Initializer of an analysis process: lower its priority, and end it with its server.

    A server that is killed (or stops before its pool is shut down) would otherwise leave its
    analysis processes behind, each some 150 MB, for ever: Linux's parent-death signal ends
    them with it, and a watchdog thread (where that signal is not available) notices the
    parent has gone within a second.
    """
    import os
    import signal
    import threading

    lower_priority()
    parent = server  # the server's pid, given at the pool's creation: it may be gone already
    try:
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass

    def watch() -> None:
        import time

        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(0)

    threading.Thread(target=watch, name="vcl-parent-watch", daemon=True).start()


def _warm() -> bool:
    """Import the analysis in a fresh worker before the first request needs it."""
    import vcl.analysis  # noqa: F401

    return True


class Workers:
    """The pools of one server process.

    Parameters
    ----------
    analysis_processes
        Processes of the analysis pool; 0 runs the analysis in ``threads`` instead (tests of
        the analysis's results, a machine where a process cannot be started).
    """

    def __init__(self, analysis_processes: int = 1) -> None:
        self.threads = ThreadPoolExecutor(max_workers=2, thread_name_prefix="vcl-worker")
        # One compile at a time, apart from the rest: a class switching plants queues here, and
        # an analysis never waits behind a compile of seconds.
        self.compiler = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vcl-compile",
                                           initializer=lower_priority)
        # Samples of sampled controllers (an MPC's QP) that take longer than the step budget
        # (vcl.sessions.pacer.Sampler): CasADi releases the interpreter lock while it solves.
        self.controllers = ThreadPoolExecutor(max_workers=2, thread_name_prefix="vcl-controller")
        self._processes = analysis_processes
        self._pool: ProcessPoolExecutor | None = None

    def _analysis_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            # spawn: a fork of a process running threads and an event loop is not safe.
            self._pool = ProcessPoolExecutor(self._processes,
                                             mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_follow_parent,
                                             initargs=(os.getpid(),))
            self._pool.submit(_warm)
        return self._pool

    def start(self) -> None:
        """Start the analysis processes now (they take a second or two to import)."""
        if self._processes > 0:
            self._analysis_pool()

    async def analyse(self, sim: Any, pv: str | None) -> dict[str, Any]:
        """The Analysis tab's result for a snapshot ``sim`` (a `vcl.engine.Simulation`)."""
        from .analysis import analyse_controller, analyse_input, analysis_input

        loop = asyncio.get_running_loop()
        inp = await loop.run_in_executor(self.threads, analysis_input, sim, pv)
        controller = await loop.run_in_executor(
            self.threads, analyse_controller, sim.controller, sim.settings.dt)
        if self._processes > 0:
            try:
                result = await loop.run_in_executor(self._analysis_pool(), analyse_input, inp)
            except BrokenProcessPool:
                log.warning("the analysis process died; starting another")
                self._pool = None
                result = await loop.run_in_executor(self._analysis_pool(), analyse_input, inp)
        else:
            result = await loop.run_in_executor(self.threads, analyse_input, inp)
        return {**result, "controller": controller}

    def shutdown(self) -> None:
        self.threads.shutdown(wait=False, cancel_futures=True)
        self.compiler.shutdown(wait=False, cancel_futures=True)
        self.controllers.shutdown(wait=False, cancel_futures=True)
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
