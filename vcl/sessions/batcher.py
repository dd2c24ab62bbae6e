"""Batched stepping in a server process (issue 13): the pacers of one process tick together and
the sessions that ask for steps in the same turn of the event loop advance together.

A class on one plant is the common case: 300 students on the DC motor share one compiled
structure, and `vcl.engine.advance_together` advances them in one mapped call into CasADi
instead of 300 calls, with the Python around the call done once for all of them where it can.
Two things make the asks meet:

* `Ticks`: every pacer of a tick length wakes at the same instants (whole multiples of the
  tick on the loop's clock), so the pacers of a class run in the same turn of the loop;
* `Batcher`: a pacer's `advance` only queues its ask; the queue is served after the turn,
  `BATCH_MAX` sessions a call, the loop serving its sockets between two calls.

A change a session's user makes while its ask waits applies before the steps, as it would had
it come a moment earlier: the batch reads each session as it is when it is served.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..compile import MAP_MAX
from ..engine import Diverged, advance_together

if TYPE_CHECKING:
    from .session import Session

__all__ = ["Batcher", "Done", "Ticks", "BATCH_MAX", "mark"]

#: Sessions advanced in one call of `advance_together` (and held on the loop by it): one
#: mapped call of CasADi's, some 64 sessions' arithmetic, about 5 ms.
BATCH_MAX = MAP_MAX


class Ticks:
    """Wake-ups at shared instants: `wait` resolves at ``when``, together with every other
    wait for the same instant (one timer for all of them)."""

    def __init__(self) -> None:
        self._waiting: dict[float, list[asyncio.Future[None]]] = {}

    def wait(self, when: float) -> asyncio.Future[None]:
        """A future of its own (cancelling it cancels no other wait) done at ``when``."""
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[None] = loop.create_future()
        waiting = self._waiting.get(when)
        if waiting is None:
            waiting = self._waiting[when] = []
            loop.call_at(when, self._ring, when)
        waiting.append(fut)
        return fut

    def _ring(self, when: float) -> None:
        for fut in self._waiting.pop(when, ()):
            if not fut.done():
                fut.set_result(None)


@dataclass(frozen=True)
class Done:
    """What a session's ask came to: the rows recorded (in order), the failure that stopped it
    (`vcl.engine.Diverged` with its good rows among ``rows``, `vcl.history.HistoryFull`, a
    module's bug) or None, and `mark` of the session when they were computed."""

    rows: np.ndarray
    failure: Exception | None
    mark: tuple


def mark(session: Session) -> tuple:
    """What rows belong to: the simulation, the run (a Clear or a new plant starts a new one,
    `Session.epoch`) and the recorded columns."""
    return (session.sim, session.epoch, tuple(session.sim.history.columns))


class Batcher:
    """Queues the sessions' asks for steps and serves them together after the loop's turn."""

    def __init__(self) -> None:
        self._asks: list[tuple[Session, int, asyncio.Future[Done | None]]] = []
        self._scheduled = False
        #: Periods advanced ``"together"`` (in a mapped call) and ``"alone"`` since the
        #: start (`/api/health` shows them).
        self.counts: dict[str, int] = {"together": 0, "alone": 0}

    def advance(self, session: Session, n: int) -> asyncio.Future[Done | None]:
        """``n`` steps of ``session``, in periods, computed in one piece (no message comes
        between them); None when, before its turn, the session stopped, closed or changed so
        that it steps alone (`vcl.sessions.pacer.Pacer.batchable`)."""
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[Done | None] = loop.create_future()
        self._asks.append((session, n, fut))
        if not self._scheduled:
            self._scheduled = True
            loop.call_soon(self._serve)
        return fut

    def _serve(self) -> None:
        asks, self._asks = self._asks[:BATCH_MAX], self._asks[BATCH_MAX:]
        if self._asks:
            asyncio.get_running_loop().call_soon(self._serve)  # the loop's sockets first
        else:
            self._scheduled = False
        live = []
        for s, n, fut in asks:
            if fut.done():
                continue  # its pacer was cancelled (the session closed)
            if s.closed or not s.running or s.pacer.halt is not None \
                    or not s.pacer.batchable():
                fut.set_result(None)  # the next tick steps it as it is now
            else:
                live.append((s, n, fut))
        left = [n for _, n, _ in live]
        rows: list[list[np.ndarray]] = [[] for _ in live]
        failures: list[Exception | None] = [None] * len(live)
        # Period by period, all sessions at a time: a session catching up asks for two.
        while todo := [i for i, n in enumerate(left) if n > 0 and failures[i] is None]:
            sims = [live[i][0].sim for i in todo]
            steps = [min(left[i], sim.settings.period_steps) for i, sim in zip(todo, sims,
                                                                               strict=True)]
            try:
                results: list = advance_together(sims, steps, self.counts)
            except Exception as exc:  # noqa: BLE001 - a bug: every session asking hears of it
                results = [exc] * len(todo)
            for i, k, out in zip(todo, steps, results, strict=True):
                left[i] -= k
                if isinstance(out, Exception):
                    failures[i] = out
                    if isinstance(out, Diverged) and out.rows.size:
                        rows[i].append(out.rows)
                else:
                    rows[i].append(out)
        for (s, _, fut), got, failure in zip(live, rows, failures, strict=True):
            if not fut.done():
                width = len(s.sim.history.columns)
                fut.set_result(Done(np.concatenate(got) if got else np.empty((0, width)),
                                    failure, mark(s)))
