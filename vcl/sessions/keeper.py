"""Keeps a process's sessions in Redis and brings back sessions saved by another process.

The `Keeper` runs beside the sessions of a `vcl.sessions.manager.SessionManager` configured
with ``--redis``: every ``settings.checkpoint_every`` seconds it writes each session's
checkpoint and its new history rows (`vcl.sessions.store.SessionStore`); on a hello naming a
session this process does not hold, it rebuilds the session from Redis (in the compile worker:
a large plant compiles for seconds) and claims it. See docs/deploy.md.
"""

from __future__ import annotations

import asyncio
import logging
import time
from typing import TYPE_CHECKING

from .. import messages as msgs
from ..history import History
from .checkpoint import capture, encode_block, restore
from .fanout import Fanout
from .session import Session
from .store import SessionStore

if TYPE_CHECKING:
    from .manager import SessionManager

__all__ = ["Keeper"]

log = logging.getLogger("vcl.sessions")


class Keeper:
    """Checkpoints of one manager's sessions (see the module docstring)."""

    def __init__(self, manager: SessionManager, store: SessionStore) -> None:
        self.manager = manager
        self.store = store
        #: Per session id: the history it saved into (a Clear makes a new one) and its rows.
        self._saved: dict[str, tuple[History, int]] = {}
        self._task: asyncio.Task[None] | None = None
        #: Lectures followed from other workers (`vcl.sessions.fanout`).
        self.fanout = Fanout(manager, store)

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._run())

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
        await self.fanout.close()
        await self.store.close()

    async def _run(self) -> None:
        every = self.manager.settings.checkpoint_every
        while True:
            await asyncio.sleep(every)
            await self.save_all()
            try:
                await self.fanout.round()
            except Exception:  # noqa: BLE001 - Redis away: the lectures' own workers go on
                log.warning("lectures could not be registered in Redis", exc_info=True)

    async def save_all(self) -> None:
        """One checkpoint of every session (what changed since the last).

        A checkpoint Redis refuses (Redis away, or past its ``maxmemory``) is said in the log
        once a round; the sessions run on, and the next round tries again.
        """
        failed: list[str] = []
        for session in list(self.manager.sessions.values()):
            if session.closed:
                continue
            try:
                await self.save(session)
            except Exception as exc:  # noqa: BLE001 - one session's refusal is not the others'
                failed.append(f"{session.tag}: {exc}")
        if failed:
            log.warning("%d checkpoints were not written to Redis (%s)", len(failed),
                        "; ".join(failed[:3]))

    async def save(self, session: Session) -> None:
        sim = session.sim
        history, rows = self._saved.get(session.id, (None, 0))
        reset = history is not sim.history
        start = 0 if reset else rows
        blocks = [encode_block(cols, data) for cols, data in sim.history.since(start)]
        total = sim.history.rows
        cp = capture(sim, rows=total, saved_at=time.time(), speed=session.speed,
                     running=session.running, epoch=session.epoch,
                     stopped_reason=session.stopped_reason,
                     lab=getattr(session.lab, "name", None) or None,
                     student=session.student, draws=dict(session.draws),
                     replaying=session.played is not None)
        if await self.store.save(session.id, cp, blocks, reset):
            self._saved[session.id] = (sim.history, total)
        else:
            # Another worker took the session (its student reconnected there): let ours go.
            log.info("session %s moved to another worker; this copy is dropped", session.tag)
            await self.manager.drop(session.id)

    def forget(self, sid: str) -> None:
        """The session left this process; its checkpoints stay for another to resume."""
        self._saved.pop(sid, None)

    async def delete(self, sid: str) -> None:
        """The session ended (its grace period passed): its checkpoints go too."""
        self.forget(sid)
        try:
            await self.store.delete(sid)
        except Exception:
            log.warning("a checkpoint could not be deleted from Redis", exc_info=True)

    async def bring_back(self, sid: str, lab: str) -> Session | None:
        """The session ``sid`` of the lab named ``lab`` rebuilt from Redis and claimed here, or
        None if Redis has no such session (or one of another lab, or one that cannot be
        rebuilt on this server: said in the log)."""
        try:
            saved = await self.store.load(sid)
        except Exception:
            log.warning("a checkpoint could not be read from Redis", exc_info=True)
            return None
        if saved is None:
            return None
        cp, blocks = saved
        if (cp.lab or "") != (lab or ""):
            return None
        m = self.manager
        loop = asyncio.get_running_loop()

        def rebuild():  # compiles: off the loop
            sim = restore(cp, blocks, m.registry)
            sim.prepare()
            return sim

        try:
            sim = await loop.run_in_executor(m.workers.compiler, rebuild)
        except Exception as exc:  # another version's modules: a new session, said in the log
            log.warning("a saved session could not be rebuilt here: %s", exc)
            return None
        await self.store.claim(sid)
        lab = m.labs.get(cp.lab) if (m.labs is not None and cp.lab) else None
        session = m.adopt(sid, sim, lab)
        session.speed, session.epoch = cp.speed, cp.epoch
        session.stopped_reason = cp.stopped_reason
        session.student, session.draws = cp.student, dict(cp.draws)
        self._saved[sid] = (sim.history, sim.history.rows)
        if cp.replaying and lab is not None:
            # The playback's read-only mark is the old server's: resumed here, the student
            # could take over another's run. Back to the lab's start, and say so.
            await session.back_to_lab()
            session.restored_notice = msgs.Notice(message=(
                "This session was restored by another server, which does not go on with the "
                "run file it was replaying read-only: the lab's start again (replay the file "
                "to watch it once more)."))
            log.info("session %s restored from Redis at its lab's start (it was replaying)",
                     session.tag)
            return session
        if cp.running:
            session.set_running(True)
        every = m.settings.checkpoint_every
        lost = ("" if not cp.running else
                f"; at most the last {every * cp.speed:.1f} s of the run before its server "
                "stopped were lost" if cp.speed > 0 else
                f"; at most the last {every:.1f} s (wall time) of the run were lost")
        session.restored_notice = msgs.Notice(message=(
            f"This session was restored by another server from its checkpoint at "
            f"t = {sim.t:.2f} s{lost}."))
        log.info("session %s restored from Redis (t = %.2f s, %d rows)", session.tag, sim.t,
                 sim.history.rows)
        return session
