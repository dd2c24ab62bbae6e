"""Sessions that survive their worker: checkpoints in Redis (``vcl serve --redis URL``).

Every second (``settings.checkpoint_every``) each session of a process writes what changed:
its `vcl.sessions.checkpoint.Checkpoint` (a few kB of JSON) and the history rows recorded
since the last one, appended to a Redis list. A reload that reaches another worker or host
finds the session there (`SessionManager.resume`): it is rebuilt from the checkpoint and the
rows, claimed by its new worker, and goes on; at most the last interval of the run is lost,
and the page is told how much.

One worker owns a session at a time: a checkpoint is written only by its owner, checked and
written in one Lua script (atomic in Redis), so a worker that lost a session to another (its
student reconnected elsewhere) learns it at its next checkpoint and lets its copy go, and
can never append rows behind the new owner's back.

Keys hold a hash of the session id, never the id (a bearer token): ``vcl:s:<hash>:owner``,
``:cp`` (the checkpoint) and ``:rows`` (the history blocks), all expiring after the grace
period unless refreshed.
"""

from __future__ import annotations

import hashlib
import os
import socket

import numpy as np
import redis.asyncio as aioredis

from .checkpoint import Block, Checkpoint, decode_block

__all__ = ["SessionStore", "worker_name"]

# KEYS: owner, checkpoint, rows. ARGV: worker, ttl (s), reset (1: the history restarts),
# checkpoint JSON, then the new history blocks.
_SAVE = """
local owner = redis.call('GET', KEYS[1])
if owner and owner ~= ARGV[1] then return 0 end
local ttl = tonumber(ARGV[2])
redis.call('SET', KEYS[1], ARGV[1], 'EX', ttl)
if ARGV[3] == '1' then redis.call('DEL', KEYS[3]) end
for i = 5, #ARGV do redis.call('RPUSH', KEYS[3], ARGV[i]) end
redis.call('SET', KEYS[2], ARGV[4], 'EX', ttl)
if redis.call('EXISTS', KEYS[3]) == 1 then redis.call('EXPIRE', KEYS[3], ttl) end
return 1
"""


def worker_name() -> str:
    """This process among all workers and hosts: ``host:pid``."""
    return f"{socket.gethostname()}:{os.getpid()}"


class SessionStore:
    """The checkpoints of one process's sessions in Redis.

    Parameters
    ----------
    url
        ``redis://host:port/db``.
    ttl
        Seconds a checkpoint outlives its last write (the grace period and some).
    """

    def __init__(self, url: str, ttl: float, worker: str | None = None) -> None:
        self.redis = aioredis.from_url(url)
        self.ttl = max(int(ttl + 0.999), 1)
        self.worker = worker or worker_name()
        self._save = self.redis.register_script(_SAVE)

    @classmethod
    def _keys(cls, sid: str) -> tuple[str, str, str]:
        h = cls.key_of(sid)
        return f"vcl:s:{h}:owner", f"vcl:s:{h}:cp", f"vcl:s:{h}:rows"

    async def ping(self) -> None:
        """Raise ConnectionError if Redis cannot be reached."""
        await self.redis.ping()

    async def claim(self, sid: str) -> None:
        """Make this worker the session's owner (a new session, or one resumed here)."""
        owner, _, _ = self._keys(sid)
        await self.redis.set(owner, self.worker, ex=self.ttl)

    async def owner(self, sid: str) -> str | None:
        value = await self.redis.get(self._keys(sid)[0])
        return value.decode() if value is not None else None

    async def save(self, sid: str, cp: Checkpoint, blocks: list[bytes], reset: bool) -> bool:
        """Write a checkpoint and append its new history blocks (``reset``: replace them all).

        Returns False, writing nothing, when another worker owns the session now.
        """
        args = [self.worker, self.ttl, "1" if reset else "0", cp.model_dump_json(), *blocks]
        return bool(await self._save(keys=list(self._keys(sid)), args=args))

    async def load(self, sid: str) -> tuple[Checkpoint, list[tuple[Block, np.ndarray]]] | None:
        """The session's checkpoint and history, or None when Redis holds none."""
        return await self.load_by_key(self.key_of(sid))

    # -- lectures: a broadcast followed from other workers and hosts ----------------------------
    @staticmethod
    def key_of(sid: str) -> str:
        """The hash a session's keys hold instead of its id."""
        return hashlib.sha256(sid.encode()).hexdigest()[:32]

    @staticmethod
    def _lecture(code: str) -> tuple[str, str, str]:
        return f"vcl:lecture:{code}", f"vcl:lecture:{code}:followers", f"vcl:lecture:{code}:live"

    async def register_lecture(self, code: str, sid: str) -> None:
        """Say that lecture ``code`` runs here and shows session ``sid`` (refreshed each round:
        it expires when this worker stops)."""
        key, followers, _ = self._lecture(code)
        await self.redis.set(key, self.key_of(sid), ex=max(self.ttl // 10, 10))

    async def end_lecture(self, code: str) -> None:
        key, followers, _ = self._lecture(code)
        await self.redis.delete(key, followers)

    async def lecture_source(self, code: str) -> str | None:
        """The key hash of the session lecture ``code`` shows, or None (no such lecture)."""
        value = await self.redis.get(self._lecture(code)[0])
        return value.decode() if value is not None else None

    async def load_by_key(self, key: str
                          ) -> tuple[Checkpoint, list[tuple[Block, np.ndarray]]] | None:
        """`load` by the hash the keys hold (a lecture gives that, never the id)."""
        async with self.redis.pipeline(transaction=True) as pipe:
            raw, blocks = await pipe.get(f"vcl:s:{key}:cp").lrange(f"vcl:s:{key}:rows", 0,
                                                                    -1).execute()
        if raw is None:
            return None
        cp = Checkpoint.model_validate_json(raw)
        decoded = [decode_block(b) for b in blocks]
        # A checkpoint is written with its blocks in one script: they always agree.
        if sum(b.rows for b, _ in decoded) != cp.rows:
            raise ValueError("the stored history does not match its checkpoint")
        return cp, decoded

    async def publish(self, code: str, payload: bytes) -> None:
        await self.redis.publish(self._lecture(code)[2], payload)

    def subscriber(self, code: str) -> tuple[aioredis.client.PubSub, str]:
        """A pub/sub connection and the channel of lecture ``code``'s live messages."""
        return self.redis.pubsub(ignore_subscribe_messages=True), self._lecture(code)[2]

    async def set_followers(self, code: str, n: int) -> None:
        """This worker's followers of lecture ``code`` (the instructor sees the sum)."""
        _, followers, _ = self._lecture(code)
        await self.redis.hset(followers, self.worker, n)
        await self.redis.expire(followers, max(self.ttl // 10, 10))

    async def remote_followers(self, code: str) -> int:
        """Followers of lecture ``code`` on the other workers."""
        counts = await self.redis.hgetall(self._lecture(code)[1])
        return sum(int(v) for k, v in counts.items() if k.decode() != self.worker)

    async def delete(self, sid: str) -> None:
        """Forget the session (its student left: the grace period ended on its owner)."""
        owner, cp_key, rows_key = self._keys(sid)
        if await self.owner(sid) in (None, self.worker):
            await self.redis.delete(owner, cp_key, rows_key)

    async def close(self) -> None:
        await self.redis.aclose()
