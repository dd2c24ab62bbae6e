"""The pacing task of a session: advances its simulation against the wall clock.

One period (50 steps of 1 ms at the defaults) per 50 ms tick at speed 1. Everything runs on the
server's event loop, and a period's steps are computed in one piece between two messages, so a
change applies at the next period boundary without any locking. At real time the pacers of a
process tick together and their periods are computed together (`vcl.sessions.batcher`): a
message that comes while a pacer's ask waits for its turn applies before those steps.

A sampled controller's samples are the exception: its `step` (an MPC's QP) may take longer than
any session may hold the loop, so the pacer computes each sample itself (`Sampler`): in a
worker thread, unless the controller's recent samples all took less than the step budget. While
a sample computes, the loop serves the other sessions; the session's own messages still apply,
and a sample whose session changed meanwhile (another controller, a Clear) is dropped.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .. import messages as msgs
from ..engine import Diverged
from ..history import HistoryFull
from ..recording import STRUCTURAL, RunFileError
from ..registry import UnknownModule
from . import handlers
from .batcher import mark

if TYPE_CHECKING:
    from .session import Session

__all__ = ["Pacer", "Sampler", "MAX_LAG", "CATCH_UP", "FAST_SAMPLES"]

log = logging.getLogger("vcl.sessions")

#: Seconds of wall time a session may fall behind before the lag is dropped.
MAX_LAG = 1.0
#: Periods a session may advance in one tick while it catches up.
CATCH_UP = 2
#: Consecutive samples under the step budget after which a controller computes on the loop.
FAST_SAMPLES = 20


@dataclass
class Sampler:
    """Where a session's sampled controller computes its samples: in a worker thread until its
    last `FAST_SAMPLES` samples each took less than the step budget, on the loop after that
    (a thread's hand-over costs more than a fast step), and in a worker again from the first
    slow one. Counted per controller instance: a new controller starts in the worker."""

    controller: object = None
    fast: int = 0

    def off_loop(self, controller: object) -> bool:
        if controller is not self.controller:
            self.controller, self.fast = controller, 0
        return self.fast < FAST_SAMPLES

    def took(self, seconds: float, budget: float) -> None:
        self.fast = self.fast + 1 if seconds < budget else 0


class Pacer:
    """Runs ``session``'s simulation while it is running; `wake` starts it again after a stop,
    `halt` (message, reason) stops the run after the present tick."""

    def __init__(self, session: Session) -> None:
        self.session = session
        self.wake = asyncio.Event()
        self.halt: tuple[str, str] | None = None
        self.sampler = Sampler()

    async def run(self) -> None:
        """Pace the simulation against the wall clock.

        Simulated time is anchored to the wall clock: each tick advances the steps owed since
        the anchor, so a late wake-up (a busy event loop) is made good at the next tick instead
        of being lost. Catching up is bounded (`CATCH_UP` periods per tick, so a hiccup never
        looks like fast-forward), and a lag beyond `MAX_LAG` seconds (a host that cannot keep
        up, a compile) is dropped by re-anchoring.
        """
        s = self.session
        loop = asyncio.get_running_loop()
        budget = s.manager.settings.tick_budget
        anchor: tuple[float, int, float] | None = None  # (wall time, step count, speed)
        due: int | None = None  # the next tick, counted on the process's grid
        while not s.closed:
            st = s.sim.settings  # a replayed run file brings its own simulation
            tick = st.period_steps * st.dt  # one period of simulated time per tick at speed 1
            if not s.running:
                self.wake.clear()
                await self.wake.wait()
                anchor = due = None
                continue
            if s.player is not None:
                await self._replay_due()
                if not s.running:
                    continue
            now = loop.time()
            if s.speed == 0:
                rows = await self._advance_for(s.manager.fast_budget(tick, budget))
                anchor = None
            else:
                steps_per_s = s.speed / st.dt
                if anchor is None or anchor[2] != s.speed or s.sim.k < anchor[1]:
                    # (Re)start, a new speed, or a Clear: owe one period now.
                    anchor = (now - tick, s.sim.k, s.speed)
                owed = anchor[1] + (now - anchor[0]) * steps_per_s - s.sim.k
                if owed > MAX_LAG * steps_per_s:
                    anchor = (now - tick, s.sim.k, s.speed)
                    owed = tick * steps_per_s
                cap = CATCH_UP * st.period_steps * max(s.speed, 1.0)
                n = int(min(max(owed, 0.0), cap))
                # Whole record intervals only (the rest is owed to the next tick): chunks then
                # keep to the few compiled shapes (vcl.engine.chunk_length).
                n -= n % st.record_every
                if self.batchable():
                    rows = await self._advance_together(n)
                else:
                    rows = await self._advance_steps(n, budget)
            if rows is not None:
                try:
                    s.send_frame(rows)
                except Exception as exc:  # a bug here must stop this run, not kill the task
                    log.exception("session %s: sending a frame failed", s.tag)
                    self.halt = self.halt or (f"the server could not send a frame: {exc}",
                                                "error")
            if self.halt is not None:
                message, reason = self.halt
                self.halt = None
                s.stop(message, reason)
            # The next instant of the process's tick grid: every pacer of this tick length
            # wakes then, so that their steps are served together (`vcl.sessions.batcher`).
            # A tick that ran late is made up at once (an instant already past wakes its
            # pacers in the next turn, still together); one more than a tick late skips to the
            # grid's next instant: the cadence slips, the simulated time does not.
            # Instants are counted in whole ticks, never summed, so that every pacer names
            # the same instant by the same number.
            now = loop.time()
            due = due + 1 if due is not None else None
            if due is None or abs(due * tick - now) > tick:  # (or the tick's length changed)
                due = math.floor(now / tick) + 1
            await s.manager.ticks.wait(due * tick)

    def batchable(self) -> bool:
        """Whether this tick's steps may be computed with other sessions': at real time or
        slower, no replay (its changes cut the steps), no sampled controller in Auto (its
        samples compute in a worker). Asked when the pacer asks and again when the batch is
        served: a change made in between may take the session out."""
        s = self.session
        return 0 < s.speed <= 1 and s.player is None and not (
            s.sim.controller.sampled and s.sim.mode == "auto")

    async def _advance_together(self, n: int) -> np.ndarray:
        """``n`` steps computed with the other sessions of this turn (`vcl.sessions.batcher`),
        at most `CATCH_UP` periods. Rows of a run that changed after they were computed (a
        Clear, a new plant, a re-pairing) are not sent: they are in that run's history."""
        s = self.session
        done = await s.manager.batcher.advance(s, n) if n > 0 else None
        if done is None:
            return self._empty()
        if done.failure is not None:
            self._halt_for(done.failure)
        return done.rows if done.mark == mark(s) else self._empty()

    async def _advance_steps(self, n: int, budget: float) -> np.ndarray | None:
        """Advance ``n`` steps in periods, stopping early when the CPU budget is spent."""
        s = self.session
        period = s.sim.settings.period_steps
        parts: list[np.ndarray] = []
        start = time.perf_counter()
        # A Stop that came while a sample computed (the loop served it meanwhile) ends the
        # tick: the run must not go on past what the page was told when it stopped.
        while n > 0 and self.halt is None and s.running:
            k = self._cap(min(n, period))
            if k == 0:
                break  # a replayed change is due: it applies at the next tick
            parts.append(await self._advance(k))
            n -= k
            if time.perf_counter() - start > budget:
                break  # asked for more than one core can give: run slower, starve nobody
        return np.concatenate(parts) if parts else self._empty()

    async def _advance_for(self, budget: float) -> np.ndarray | None:
        """As fast as possible: whole periods until the tick's CPU budget is spent."""
        s = self.session
        period = s.sim.settings.period_steps
        parts: list[np.ndarray] = []
        start = time.perf_counter()
        while s.running and self.halt is None and time.perf_counter() - start < budget:
            k = self._cap(period)
            if k == 0:
                break
            parts.append(await self._advance(k))
        return np.concatenate(parts) if parts else self._empty()

    def _cap(self, n: int) -> int:
        """``n`` steps, or fewer when a replayed run's next change (or its end) comes first."""
        p = self.session.player
        return n if p is None else min(n, p.steps_to_next())

    async def _replay_due(self) -> None:
        """Make the replayed run's changes that are due now, as the handlers make a user's
        (one that may need a new compiled structure is rehearsed in the compile worker); at the
        run's end, stop and say so."""
        s = self.session
        p = s.player
        try:
            while p is s.player and (ev := p.due()) is not None:
                p.prepare(ev)
                if ev.kind in STRUCTURAL:
                    await handlers.prepared(s, "replaying the run file",
                                            lambda sim, ev=ev: p.apply(ev, sim))
                else:
                    p.apply(ev)
                if p is not s.player:
                    return  # the user took over while it was prepared
                p.applied(ev)
                if ev.kind in ("clear", "plant"):
                    s.epoch += 1
                s.changed()
        except (RunFileError, Diverged, UnknownModule) as exc:
            s.player = None
            s.stop(f"the replay stopped: {getattr(exc, 'message', exc)}", "replay")
            return
        if p is s.player and p.done:
            s.player = None
            s.running = False
            s.stopped_reason = "replayed"
            then = ("press Clear Chart to go back to your own run" if s.played is not None
                    else "change anything to go on from here")  # a lab's: read-only
            s.send(msgs.Stopped(reason="replayed", t=s.sim.t, message=(
                f"the run file was replayed to its end (t = {s.sim.t:.6g} s); {then}")))
            s.send_state()

    def _empty(self) -> np.ndarray:
        s = self.session
        return np.empty((0, len(s.sim.history.columns)))

    def _halt_for(self, exc: Exception) -> None:
        """Stop the run after this tick, saying why ``exc`` stopped it."""
        if isinstance(exc, Diverged):
            self.halt = (str(exc), "diverged")
        elif isinstance(exc, HistoryFull):
            self.halt = (str(exc), "history_full")
        else:  # a module bug stops this run only, never the server
            log.error("session %s: advance failed", self.session.tag, exc_info=exc)
            self.halt = (f"the simulation failed: {exc}", "error")

    async def _advance(self, n: int) -> np.ndarray:
        """Rows of ``n`` steps; on a failure, the rows before it, and `_halt` says why."""
        s = self.session
        parts: list[np.ndarray] = []
        try:
            if not s.sim.controller.sampled or s.sim.mode != "auto":
                return s.sim.advance(n)
            start, end, epoch = s.sim.k, s.sim.k + n, s.epoch
            while s.sim.k < end and self.halt is None and not s.closed and s.running:
                if s.epoch != epoch or s.sim.k < start:
                    break  # a Clear (or a new plant) while a sample computed: a new run
                if s.sim.sample_due():
                    await self._sample()
                    continue
                # Up to the next sample (or all of it, if a message switched to Manual or to a
                # continuous controller while the sample computed).
                parts.append(s.sim.advance(end - s.sim.k, until_sample=True))
            return np.concatenate(parts) if parts else self._empty()
        except Exception as exc:
            # The good steps before a blow-up are in the history: they go out in this tick's
            # frame, in order, and the run stops after it (see run).
            self._halt_for(exc)
            if isinstance(exc, Diverged) and exc.rows.size:
                parts.append(exc.rows)
        return np.concatenate(parts) if parts else self._empty()

    async def _sample(self) -> None:
        """Compute the sample that is due, in a worker unless the controller is known fast.

        The sample applies only if the session is where it was when the sample started (same
        controller, same step, still in Auto); otherwise it is dropped and the next advance
        takes the sample again for what the session is now.
        """
        s = self.session
        sim, ctrl, k, epoch = s.sim, s.sim.controller, s.sim.k, s.epoch
        changes = len(sim.changes)
        sig = sim.sample_signals()
        budget = s.manager.settings.step_budget

        def timed() -> tuple[object, float]:
            started = time.perf_counter()
            uc = ctrl.step(sig)
            return uc, time.perf_counter() - started

        if self.sampler.off_loop(ctrl):
            uc, took = await asyncio.get_running_loop().run_in_executor(
                s.manager.workers.controllers, timed)
        else:
            uc, took = timed()
        self.sampler.took(took, budget)
        if sim.scripted_overruns is not None:
            # A replayed run: its samples overrun where the recorded run's did, not where this
            # machine's load makes them (vcl.recording).
            took = math.inf if k in sim.scripted_overruns else 0.0
        # A change made meanwhile (a retuning keeps the controller) is dropped as well: the
        # sample is taken again after it, which is the order a replay of the run makes.
        if sim is s.sim and sim.controller is ctrl and sim.k == k and s.epoch == epoch \
                and len(sim.changes) == changes and sim.sample_due():
            sim.apply_sample(uc, took)
