"""A lab's checks judged live (issue 10): about twice a second, in a worker, while the run changes.

The checks read a snapshot of the history (`vcl.labs.checks.check_run`), so the run goes on
meanwhile; nothing is computed when the lab states no checks, and nothing is sent while the
run, its epoch and the connection stay as they were.
"""

from __future__ import annotations

import asyncio
import logging
from typing import TYPE_CHECKING

from .. import messages as msgs
from ..labs.checks import check_run

if TYPE_CHECKING:
    from .session import Session

__all__ = ["run_checks", "CHECK_INTERVAL"]

log = logging.getLogger("vcl.sessions")

#: Seconds between two judgements of a running session's checks.
CHECK_INTERVAL = 0.5


async def run_checks(session: Session) -> None:
    """The task that sends a "checks" message whenever the verdicts may have changed."""
    specs = list(session.lab.file.checks)
    loop = asyncio.get_running_loop()
    last: tuple | None = None
    while not session.closed:
        await asyncio.sleep(CHECK_INTERVAL)
        if not session.connected:
            last = None  # a page that comes back gets the verdicts again
            continue
        key = (session.epoch, session.sim.history.rows, session.sim.mode, session.sim.t)
        if key == last:
            continue
        last = key
        snap = session.sim.snapshot()
        epoch = session.epoch
        try:
            results = await loop.run_in_executor(session.manager.workers.threads, check_run,
                                                 snap, specs)
        except Exception as exc:  # noqa: BLE001 - a bad check must not end the session
            log.warning("session %s: the lab's checks failed: %r", session.tag, exc)
            continue
        session.checks_met = sum(r.status == "met" for r in results)  # the class overview's
        session.send(msgs.Checks(results=[r.to_dict() for r in results], t=snap.t, epoch=epoch))
