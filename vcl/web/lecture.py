"""A follower's connection to a lecture (issue 10): it receives the instructor's run and may
only ``ping`` or ``fork``; anything else is refused, so it can never drive the lecture."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .. import messages as msgs
from ..protocol import Fork, Ping
from ..sessions import Session, SessionLimit, SessionManager, dumps

if TYPE_CHECKING:
    from .websocket import Connection

__all__ = ["follow"]

READ_ONLY = ("this page follows the lecture, read-only: Fork makes a copy of your own to "
             "change")


async def follow(conn: Connection, manager: SessionManager, catalog: dict[str, Any],
                 code: str) -> Session | None:
    """Follow lecture ``code`` until the client forks (its new session) or leaves (None)."""
    lecture = manager.lectures.get(code) or await manager.remote_lecture(code)
    if lecture is None:
        conn.send(msgs.Error(field="follow", message=f"there is no lecture {code} (it may have "
                             "ended; check the code on the instructor's screen)",
                             request="hello"))
        return None
    conn.send(lecture.welcome(catalog))
    conn.put(dumps(lecture.session.history_message("resume")))
    lecture.followers.append(conn.put)
    lecture.tell_owner()  # the instructor sees one more follower
    lecture.session.request_analysis(delay=0.0)  # the newcomer's Analysis tab, relayed
    try:
        while (msg := await conn.next_message()) is not None:
            if isinstance(msg, Ping):
                conn.send(msgs.Pong(t=lecture.session.sim.t))
            elif isinstance(msg, Fork):
                if manager.lectures.get(code) is not lecture or lecture.session.closed:
                    conn.error("type", "the lecture has ended: there is nothing to fork", "fork")
                    continue
                try:
                    session = await manager.fork_lecture(lecture)
                except SessionLimit as exc:
                    conn.error("session", str(exc), "fork")
                    continue
                if conn.put in lecture.followers:
                    lecture.followers.remove(conn.put)
                session.attach(conn.put, conn.queued_frames, conn.kick)
                conn.send(msgs.Welcome(session=session.id, resumed=False, catalog=catalog,
                                       state=session.state(), lab=session.lab.summary(None),
                                       forked=True))
                session.send(session.history_message("resume"))
                session.request_analysis(delay=0.0)
                return session
            else:
                conn.error("type", READ_ONLY, getattr(msg, "type", None))
        return None
    finally:
        if conn.put in lecture.followers:
            lecture.followers.remove(conn.put)
        if manager.lectures.get(code) is lecture:
            lecture.tell_owner()
