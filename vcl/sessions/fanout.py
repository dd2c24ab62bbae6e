"""A lecture followed from every worker and host, through Redis (``--redis``; issue 13).

The instructor's session runs on one worker; its students' pages may reach any other. The
lecture's worker adds a `Publisher` to the lecture's followers: every message the followers get
(states with the session id masked, frames, analyses, notices) goes, in order, to the Redis
channel ``vcl:lecture:<code>:live``, and the lecture is registered under its code with the key
of the session it shows (never the id). A worker that gets a follower for a code it does not
hold makes a mirror (`Fanout.mirror`): the shown session rebuilt from its checkpoint, whose
state and history greet the follower, and a subscriber that relays the channel to its local
followers. A Fork there starts from the latest checkpoint (at most a second old). Each worker
counts its followers in Redis, and the instructor sees the sum.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from typing import TYPE_CHECKING

from .. import messages as msgs
from ..protocol import dumps
from .checkpoint import restore
from .lecture import Lecture
from .session import Session
from .store import SessionStore

if TYPE_CHECKING:
    from ..engine import Simulation
    from .manager import SessionManager

__all__ = ["Fanout", "Publisher"]

log = logging.getLogger("vcl.sessions")

#: Relayed messages a publisher may hold while Redis is slow; past it frames are dropped, as a
#: slow follower's connection drops them (states and notices are kept).
PUBLISH_QUEUE = 200


class Publisher:
    """A follower of a lecture that forwards what it gets to the lecture's Redis channel."""

    remote = True

    def __init__(self, store: SessionStore, code: str) -> None:
        self.store, self.code = store, code
        self.queue: asyncio.Queue[tuple[str, bool]] = asyncio.Queue()
        self.task = asyncio.get_running_loop().create_task(self._run())

    def __call__(self, text: str, is_frame: bool) -> None:
        if is_frame and self.queue.qsize() >= PUBLISH_QUEUE:
            return
        self.queue.put_nowait((text, is_frame))

    async def _run(self) -> None:
        while True:
            text, is_frame = await self.queue.get()
            try:
                await self.store.publish(self.code, (b"F" if is_frame else b"M") + text.encode())
            except Exception:  # noqa: BLE001 - Redis away: the local followers still follow
                log.warning("lecture %s: a message could not be published", self.code)

    def close(self) -> None:
        self.task.cancel()


class Fanout:
    """Lectures of one manager published to, and mirrored from, the other workers."""

    def __init__(self, manager: SessionManager, store: SessionStore) -> None:
        self.manager, self.store = manager, store
        self._published: dict[str, tuple[Lecture, Publisher]] = {}
        self._mirrors: dict[str, tuple[Lecture, asyncio.Task[None]]] = {}
        self._reported: dict[str, int] = {}
        #: The session key each mirror was made from (a presented student's, after `show`).
        self._keys: dict[str, str] = {}

    # -- the lecture's own worker -------------------------------------------------------------
    def publish(self, lecture: Lecture) -> None:
        """Let every worker follow ``lecture`` (a broadcast of this worker)."""
        if lecture.code not in self._published:
            pub = Publisher(self.store, lecture.code)
            lecture.followers.append(pub)
            self._published[lecture.code] = (lecture, pub)

    async def round(self) -> None:
        """Once a second (`Keeper`): register the published lectures, end those that ended,
        tell each instructor the followers on other workers, count this worker's mirrors'."""
        live = set(self.manager.lectures.values())
        for code, (lecture, pub) in list(self._published.items()):
            if lecture not in live:
                await asyncio.sleep(0.2)  # the ending notice is published first
                pub.close()
                del self._published[code]
                await self.store.end_lecture(code)
                continue
            await self.store.register_lecture(code, lecture.session.id)
            remote = await self.store.remote_followers(code)
            if remote != lecture.remote_followers:
                lecture.remote_followers = remote
                lecture.tell_owner()
        for code, (lecture, task) in list(self._mirrors.items()):
            key = await self.store.lecture_source(code)
            if key is None:  # its worker stopped without ending it (the key expired)
                notice = msgs.Notice(message="the lecture's server has stopped: what you see "
                                     "stays, but it no longer follows the instructor",
                                     reason="lecture_ended")
                for put in list(lecture.followers):
                    put(dumps(notice), False)
                task.cancel()
                continue
            if key != self._keys.get(code):  # the instructor presents another session
                await self.refresh(lecture)
            n = len(lecture.followers)
            if self._reported.get(code) != n:
                await self.store.set_followers(code, n)
                self._reported[code] = n

    # -- the other workers --------------------------------------------------------------------
    async def mirror(self, code: str) -> Lecture | None:
        """The lecture ``code`` of another worker, mirrored here, or None if there is none."""
        if code in self._mirrors:
            return self._mirrors[code][0]
        key = await self.store.lecture_source(code)
        if key is None:
            return None
        sim = await self._load(key)
        if sim is None:
            return None
        if code in self._mirrors:  # another follower made it meanwhile
            return self._mirrors[code][0]
        self._keys[code] = key
        m = self.manager
        session = Session(f"lecture-{code}", sim, m, tag=f"lecture {code}", lab=m.default_lab)
        lecture = Lecture(code, session)
        lecture.remote = True
        m.lectures[code] = lecture
        task = asyncio.get_running_loop().create_task(self._relay(lecture))
        self._mirrors[code] = (lecture, task)
        log.info("lecture %s followed here from another worker", code)
        return lecture

    async def refresh(self, lecture: Lecture) -> None:
        """The mirrored session brought to the lecture's latest checkpoint (before a Fork, or
        when the lecture shows another session)."""
        key = await self.store.lecture_source(lecture.code)
        sim = await self._load(key) if key is not None else None
        if sim is not None:
            lecture.session.sim = sim
            self._keys[lecture.code] = key  # type: ignore[assignment]

    async def _load(self, key: str) -> Simulation | None:
        saved = await self.store.load_by_key(key)
        if saved is None:
            return None
        cp, blocks = saved
        loop = asyncio.get_running_loop()
        try:
            return await loop.run_in_executor(self.manager.workers.compiler, restore, cp,
                                              blocks, self.manager.registry)
        except Exception as exc:  # noqa: BLE001 - another version's modules
            log.warning("a lecture could not be mirrored here: %s", exc)
            return None

    async def _relay(self, lecture: Lecture) -> None:
        pubsub, channel = self.store.subscriber(lecture.code)
        try:
            await pubsub.subscribe(channel)
            async for message in pubsub.listen():
                data: bytes = message["data"]
                text, is_frame = data[1:].decode(), data[:1] == b"F"
                for put in list(lecture.followers):
                    put(text, is_frame)
                if not is_frame and '"reason":"lecture_ended"' in text:
                    break
        finally:
            with contextlib.suppress(Exception):
                await pubsub.aclose()
            self._mirrors.pop(lecture.code, None)
            self._keys.pop(lecture.code, None)
            self._reported.pop(lecture.code, None)
            if self.manager.lectures.get(lecture.code) is lecture:
                del self.manager.lectures[lecture.code]
            lecture.detach()

    async def close(self) -> None:
        for _, pub in self._published.values():
            pub.close()
        for _, task in self._mirrors.values():
            task.cancel()
