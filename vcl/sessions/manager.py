"""All sessions of one server process: creation, resumption after a reload, expiry, slots."""

from __future__ import annotations

import asyncio
import hmac
import itertools
import logging
import secrets
import time
from typing import Any

from .. import messages as msgs
from ..engine import Simulation
from ..labs import Lab, LabStore, free_lab, lab_from_locks
from ..protocol import dumps
from ..registry import Registry
from ..settings import Settings
from ..workers import Workers
from .batcher import Batcher, Ticks
from .errors import SessionLimit
from .keeper import Keeper
from .lecture import Lecture, fork_simulation, new_code
from .session import Session
from .store import SessionStore

__all__ = ["SessionManager"]

log = logging.getLogger("vcl.sessions")


class SessionManager:
    """All sessions of one server process.

    Parameters
    ----------
    registry
        Where plants and controllers are looked up.
    settings
        Grace period, limits, locks and the default modules.
    """

    def __init__(self, registry: Registry, settings: Settings) -> None:
        self.registry = registry
        self.settings = settings
        self.sessions: dict[str, Session] = {}
        self.workers = Workers(settings.analysis_processes)
        self._expiry: dict[str, asyncio.TimerHandle] = {}
        #: The pacers' shared tick grid and their batched steps (`vcl.sessions.batcher`).
        self.ticks = Ticks()
        self.batcher = Batcher()
        # Logs name sessions by a serial number: the id is a bearer token, and never logged.
        self._serial = itertools.count(1)
        #: The lab of ``/``: the free lab, or the one the ``--lock`` options stand for.
        self.default_lab: Lab = (lab_from_locks(settings.locks) if settings.locks.active()
                                 else free_lab())
        #: Checkpoints in Redis (``--redis URL``), so a session survives its worker.
        self.keeper: Keeper | None = None
        if settings.redis is not None:
            store = SessionStore(settings.redis, ttl=settings.grace_period + 60.0)
            self.keeper = Keeper(self, store)
        #: The labs of ``--labs DIR`` (None: only the default lab is served).
        self.labs: LabStore | None = (LabStore(settings.labs, registry)
                                      if settings.labs is not None else None)
        #: Broadcasts by join code (`vcl.sessions.lecture`), and the instructor link's token.
        self.lectures: dict[str, Lecture] = {}
        self.instructor_token: str = settings.instructor_token or secrets.token_urlsafe(18)

    def _default(self, kind: str) -> Any:
        table = self.registry.plants if kind == "plant" else self.registry.controllers
        sec = self.default_lab.file.plant if kind == "plant" else self.default_lab.file.controller
        wanted = sec.name or (self.settings.default_plant if kind == "plant"
                              else self.settings.default_controller)
        if wanted in table:
            return table[wanted]
        if not table:
            raise SessionLimit(f"no {kind} is registered on this server")
        return next(iter(table.values()))

    def create(self, lab: Lab | None = None, student: str | None = None) -> Session:
        """A new session of ``lab`` (the default lab when None), its task started.

        The simulation starts as the lab says, with the student's draws (from the session id,
        or from ``student``, the name typed, when the lab ties them to names).

        When the server is full, the session whose tab closed longest ago (at least
        ``settings.evict_after`` seconds) gives its slot up; otherwise `SessionLimit`, and
        `retry_after` says when to try again.
        """
        if len(self.sessions) >= self.settings.max_sessions and not self._evict_one():
            raise SessionLimit(f"the server holds its maximum of {self.settings.max_sessions} "
                               f"sessions; try again in {self.retry_after():.0f} s")
        lab = lab or self.default_lab
        sid = secrets.token_urlsafe(24)
        key, seed_from = lab.seed_key(sid, student)
        sim, draws = lab.build(self.registry, key, self.settings.default_plant,
                               self.settings.default_controller)
        session = Session(sid, sim, self, tag=f"#{next(self._serial)}", lab=lab)
        session.student, session.draws, session.seed_from = student, draws, seed_from
        self.sessions[sid] = session
        session.start()
        log.info("session %s created (%d open)", session.tag, len(self.sessions))
        return session

    def adopt(self, sid: str, sim: Simulation, lab: Lab | None = None) -> Session:
        """A session ``sid`` made elsewhere (restored from Redis), registered and started."""
        session = Session(sid, sim, self, tag=f"#{next(self._serial)}", lab=lab)
        self.sessions[sid] = session
        session.start()
        return session

    async def bring_back(self, sid: str, lab: Lab) -> Session | None:
        """The session ``sid`` of ``lab`` from Redis, saved by another worker, or None."""
        if self.keeper is None or len(self.sessions) >= self.settings.max_sessions:
            return None
        session = await self.keeper.bring_back(sid, lab.name)
        if session is not None and sid in self._expiry:  # a hello raced it here
            self._expiry.pop(sid).cancel()
        return session

    async def drop(self, sid: str) -> None:
        """Let a session go that another worker has taken over (its checkpoints stay)."""
        session = self.sessions.pop(sid, None)
        handle = self._expiry.pop(sid, None)
        if handle is not None:
            handle.cancel()
        if self.keeper is not None:
            self.keeper.forget(sid)
        if session is not None:
            await session.close()

    def warm_defaults(self) -> None:
        """Compile the default structure, open and closed, with every chunk shape (in the
        compile worker at start-up), so that the first sessions compile nothing on the loop."""
        sim = Simulation(self._default("plant")(), self._default("controller")())
        sim.prepare()
        sim.set_mode("auto")
        sim.prepare()

    def fast_budget(self, tick: float, own: float) -> float:
        """CPU seconds one "as fast as possible" session may use this tick: its own budget, or
        its even part of the server-wide share of a tick (``settings.fast_share``)."""
        fast = sum(1 for s in self.sessions.values() if s.running and s.speed == 0)
        return min(own, self.settings.fast_share * tick / max(fast, 1))

    def get(self, sid: str) -> Session | None:
        return self.sessions.get(sid)

    def resume(self, sid: str | None) -> Session | None:
        """The session ``sid`` if it still exists; its removal is called off."""
        if not sid:
            return None
        session = self.sessions.get(sid)
        if session is None:
            return None
        handle = self._expiry.pop(sid, None)
        if handle is not None:
            handle.cancel()
        return session

    def release(self, session: Session) -> None:
        """The connection closed: remove the session after the grace period."""
        loop = asyncio.get_running_loop()
        old = self._expiry.pop(session.id, None)
        if old is not None:
            old.cancel()
        session.expires_at = time.time() + self.settings.grace_period
        self._expiry[session.id] = loop.call_later(
            self.settings.grace_period, lambda: loop.create_task(self._expire(session.id))
        )

    # -- slots of closed tabs (issue 13): a full server lends them to new students -------------
    def _closed_for(self, session: Session, now: float) -> float:
        """Seconds since ``session``'s tab closed (-1 while it is connected)."""
        if session.connected or session.expires_at is None:
            return -1.0
        return now - (session.expires_at - self.settings.grace_period)

    def _evict_one(self) -> bool:
        """Remove the session closed longest ago, if that is ``evict_after`` or more."""
        now = time.time()
        closed = [(self._closed_for(s, now), s) for s in self.sessions.values()]
        age, victim = max(closed, key=lambda c: c[0], default=(-1.0, None))
        if victim is None or age < self.settings.evict_after:
            return False
        handle = self._expiry.pop(victim.id, None)
        if handle is not None:
            handle.cancel()
        del self.sessions[victim.id]
        asyncio.get_running_loop().create_task(victim.close())
        log.info("session %s gave its slot to a new one (closed %.0f s ago)", victim.tag, age)
        return True

    def retry_after(self) -> float:
        """Seconds until a full server can take a new session, as far as it can tell."""
        now = time.time()
        waits = [self.settings.evict_after - age for s in self.sessions.values()
                 if (age := self._closed_for(s, now)) >= 0]
        # Every session in use: a slot frees when a tab closes, evict_after later at the earliest.
        return max(1.0, min(waits, default=self.settings.evict_after))

    # -- lectures (issue 10) ---------------------------------------------------------------------
    def is_instructor(self, token: str | None) -> bool:
        """Whether ``token`` is the instructor link's (compared in constant time)."""
        return token is not None and hmac.compare_digest(token.encode(),
                                                         self.instructor_token.encode())

    def broadcast_of(self, owner: Session) -> Lecture | None:
        """The broadcast an instructor's session runs, or None."""
        return next((lec for lec in self.lectures.values()
                     if lec.owner is owner and lec.kind == "broadcast"), None)

    def start_lecture(self, session: Session) -> Lecture:
        """Broadcast ``session`` (an instructor's) under a new join code, or its running one."""
        lecture = self.broadcast_of(session)
        if lecture is None:
            lecture = Lecture(new_code(self.lectures), session)
            self.lectures[lecture.code] = lecture
            log.info("session %s broadcasts as lecture %s", session.tag, lecture.code)
            if self.keeper is not None:  # followed from every worker
                self.keeper.fanout.publish(lecture)
        return lecture

    async def remote_lecture(self, code: str) -> Lecture | None:
        """Lecture ``code`` of another worker, mirrored here (with ``--redis``), or None."""
        return await self.keeper.fanout.mirror(code) if self.keeper is not None else None

    async def fork_lecture(self, lecture: Lecture) -> Session:
        """A follower's Fork: a private session from what the lecture shows now (a mirrored
        lecture's latest checkpoint)."""
        if lecture.remote and self.keeper is not None:
            await self.keeper.fanout.refresh(lecture)
        return self.fork(lecture.session)

    def watch(self, owner: Session, student: Session) -> Lecture:
        """A read-only view of a student's session for the instructor (a lecture of its own)."""
        for lec in self.lectures.values():
            if lec.owner is owner and lec.kind == "watch" and lec.session is student:
                return lec
        lecture = Lecture(new_code(self.lectures), owner, kind="watch", session=student)
        self.lectures[lecture.code] = lecture
        return lecture

    def end_lecture(self, owner: Session) -> None:
        """End every lecture ``owner`` runs, and every lecture that shows it."""
        ended = [lec for lec in self.lectures.values()
                 if lec.owner is owner or lec.session is owner]
        notice = msgs.Notice(message="the lecture has ended: what you see stays, but it no "
                             "longer follows the instructor", reason="lecture_ended")
        for lecture in ended:
            self.lectures.pop(lecture.code, None)
            if lecture.kind == "broadcast" and lecture.owner is not owner:
                # A presented student's session went: the broadcast goes back to its owner.
                self.lectures[lecture.code] = lecture
                lecture.show(lecture.owner)
                continue
            lecture.relay(notice, dumps(notice), False)
            lecture.detach()

    def fork(self, source: Session) -> Session:
        """A private session from ``source``'s state of this instant (a follower's Fork)."""
        if len(self.sessions) >= self.settings.max_sessions and not self._evict_one():
            raise SessionLimit(f"the server holds its maximum of {self.settings.max_sessions} "
                               f"sessions; try again in {self.retry_after():.0f} s")
        sid = secrets.token_urlsafe(24)
        session = Session(sid, fork_simulation(source.sim), self,
                          tag=f"#{next(self._serial)}", lab=source.lab)
        session.speed, session.running, session.epoch = source.speed, source.running, source.epoch
        session.draws, session.seed_from = dict(source.draws), source.seed_from
        self.sessions[sid] = session
        session.start()
        log.info("session %s forked from session %s (%d open)", session.tag, source.tag,
                 len(self.sessions))
        return session

    async def _expire(self, sid: str) -> None:
        self._expiry.pop(sid, None)
        session = self.sessions.get(sid)
        if session is None or session.connected:
            return
        del self.sessions[sid]
        self.end_lecture(session)
        await session.close()
        if self.keeper is not None:
            await self.keeper.delete(sid)
        log.info("session %s removed after its grace period (%d open)", session.tag,
                 len(self.sessions))

    async def close(self) -> None:
        for handle in self._expiry.values():
            handle.cancel()
        self._expiry.clear()
        for session in list(self.sessions.values()):
            await session.close()
        self.sessions.clear()
        if self.keeper is not None:
            await self.keeper.close()  # the checkpoints stay: a restart resumes them
        self.workers.shutdown()
