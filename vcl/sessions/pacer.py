"""The pacing task of a session: advances its simulation against the wall clock.

One period (50 steps of 1 ms at the defaults) per 50 ms tick at speed 1. Everything runs on the
server's event loop and `vcl.engine.Simulation.advance` never yields, so an inbound message is
always handled between two advances: a change applies at the next period boundary without any
locking.
"""

from __future__ import annotations

import asyncio
import logging
import time
from typing import TYPE_CHECKING

import numpy as np

from ..engine import Diverged
from ..history import HistoryFull

if TYPE_CHECKING:
    from .session import Session

__all__ = ["Pacer", "MAX_LAG", "CATCH_UP"]

log = logging.getLogger("vcl.sessions")

#: Seconds of wall time a session may fall behind before the lag is dropped.
MAX_LAG = 1.0
#: Periods a session may advance in one tick while it catches up.
CATCH_UP = 2


class Pacer:
    """Runs ``session``'s simulation while it is running; `wake` starts it again after a stop,
    `halt` (message, reason) stops the run after the present tick."""

    def __init__(self, session: Session) -> None:
        self.session = session
        self.wake = asyncio.Event()
        self.halt: tuple[str, str] | None = None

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
        st = s.sim.settings
        tick = st.period_steps * st.dt  # one period of simulated time per tick at speed 1
        budget = s.manager.settings.tick_budget
        anchor: tuple[float, int, float] | None = None  # (wall time, step count, speed)
        next_tick = loop.time()
        while not s.closed:
            if not s.running:
                self.wake.clear()
                await self.wake.wait()
                next_tick = loop.time()
                anchor = None
                continue
            now = loop.time()
            if s.speed == 0:
                rows = self._advance_for(s.manager.fast_budget(tick, budget))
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
                rows = self._advance_steps(n - n % st.record_every, budget)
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
            next_tick += tick
            now = loop.time()
            if now - next_tick > tick:
                next_tick = now  # the cadence slips; the simulated time does not
            await asyncio.sleep(max(0.0, next_tick - now))

    def _advance_steps(self, n: int, budget: float) -> np.ndarray | None:
        """Advance ``n`` steps in periods, stopping early when the CPU budget is spent."""
        s = self.session
        period = s.sim.settings.period_steps
        parts: list[np.ndarray] = []
        start = time.perf_counter()
        while n > 0 and self.halt is None:
            k = min(n, period)
            parts.append(self._advance(k))
            n -= k
            if time.perf_counter() - start > budget:
                break  # asked for more than one core can give: run slower, starve nobody
        return np.concatenate(parts) if parts else self._empty()

    def _advance_for(self, budget: float) -> np.ndarray | None:
        """As fast as possible: whole periods until the tick's CPU budget is spent."""
        s = self.session
        period = s.sim.settings.period_steps
        parts: list[np.ndarray] = []
        start = time.perf_counter()
        while s.running and self.halt is None and time.perf_counter() - start < budget:
            parts.append(self._advance(period))
        return np.concatenate(parts) if parts else self._empty()

    def _empty(self) -> np.ndarray:
        s = self.session
        return np.empty((0, len(s.sim.history.columns)))

    def _advance(self, n: int) -> np.ndarray:
        """Rows of ``n`` steps; on a failure, the rows before it, and `_halt` says why."""
        s = self.session
        try:
            return s.sim.advance(n)
        except Diverged as exc:
            # The good steps before the blow-up are in the history: they go out in this tick's
            # frame, in order, and the run stops after it (see _run).
            self.halt = (str(exc), "diverged")
            return exc.rows if exc.rows.size else self._empty()
        except HistoryFull as exc:
            self.halt = (str(exc), "history_full")
        except Exception as exc:  # a module bug stops this run only, never the server
            log.exception("session %s: advance failed", s.tag)
            self.halt = (f"the simulation failed: {exc}", "error")
        return self._empty()
