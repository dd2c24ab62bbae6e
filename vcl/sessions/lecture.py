"""Lecture broadcast (issue 10): the instructor's session shown live to the class, read-only.

A `Lecture` is an instructor's session and the connections that follow it. What the
instructor's page receives of the run (states, frames, analyses, checks, stops) is encoded once
and queued to every follower as the same text; a follower's connection drops frames past its own
limit, as any connection does, so a slow phone never holds up the class. A state is relayed with
the session id replaced by the lecture's code: the id is a bearer token, and a follower that knew
it could take the instructor's session over.

A follower never drives the lecture: its connection accepts only ``ping`` and ``fork``
(vcl/web/lecture.py). ``fork`` gives it a private session made from the instructor's state of
that instant: plant and controller states, history, parameters, signals (`fork_simulation`).
"""

from __future__ import annotations

import copy
import secrets
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from .. import messages as msgs
from .. import protocol as pm
from ..engine import ConfigError, Simulation
from ..protocol import dumps
from .errors import Locked

if TYPE_CHECKING:
    from .session import Session

__all__ = ["Lecture", "RELAYED", "fork_simulation", "handle", "new_code"]

#: Outbound message types the followers of a lecture get too.
RELAYED = frozenset({"state", "frame", "analysis", "stopped", "checks", "view"})

# No 0/O or 1/I: a code read off a projector is typed without doubt.
_ALPHABET = "ABCDEFGHJKLMNPQRSTUVWXYZ23456789"

Put = Callable[[str, bool], None]


def new_code(taken: set[str] | dict[str, Any]) -> str:
    """A short join code (6 characters) not in ``taken``."""
    while True:
        code = "".join(secrets.choice(_ALPHABET) for _ in range(6))
        if code not in taken:
            return code


class Lecture:
    """A session shown to followers: the instructor's broadcast (``kind`` "broadcast"), or a
    student's session the instructor watches ("watch").

    ``owner`` is the instructor's session, told how many follow; ``session`` is the one shown:
    the owner's own, or a student's it presents to the class (`show`).
    """

    def __init__(self, code: str, owner: Session, kind: str = "broadcast",
                 session: Session | None = None) -> None:
        self.code = code
        self.owner = owner
        self.kind = kind
        self.session = session or owner
        self.session.audiences.append(self)
        self.followers: list[Put] = []
        #: Followers on other workers (counted in Redis, `vcl.sessions.fanout`).
        self.remote_followers = 0
        #: A mirror of another worker's lecture (`vcl.sessions.fanout.Fanout.mirror`).
        self.remote = False

    def show(self, session: Session) -> None:
        """Show ``session`` instead: the followers get its state and whole history now."""
        if session is self.session:
            return
        if self in self.session.audiences:
            self.session.audiences.remove(self)
        self.session = session
        session.audiences.append(self)
        state = dumps(session.state().model_copy(update={"session": self.masked_id}))
        history = dumps(session.history_message("resume"))
        for put in list(self.followers):
            put(state, False)
            put(history, False)
        session.request_analysis(delay=0.0)

    def detach(self) -> None:
        """The lecture ends: nothing more is relayed."""
        if self in self.session.audiences:
            self.session.audiences.remove(self)
        self.followers.clear()

    @property
    def masked_id(self) -> str:
        return f"lecture-{self.code}"

    def relay(self, msg: msgs.BaseModel | None, text: str, is_frame: bool) -> None:
        """Queue one outbound message of the instructor's session to every follower."""
        if not self.followers:
            return
        if isinstance(msg, msgs.State):
            text = dumps(msg.model_copy(update={"session": self.masked_id}))
        for put in list(self.followers):
            put(text, is_frame)

    def welcome(self, catalog: dict[str, Any]) -> msgs.Welcome:
        s = self.session
        state = s.state().model_copy(update={"session": self.masked_id})
        return msgs.Welcome(session=self.masked_id, resumed=False, catalog=catalog, state=state,
                            lab=s.lab.summary(None), following=self.code)

    def status(self) -> msgs.BroadcastState:
        here = sum(1 for f in self.followers if not getattr(f, "remote", False))
        return msgs.BroadcastState(on=True, code=self.code,
                                   followers=here + self.remote_followers,
                                   url=f"/lecture/{self.code}/")

    def tell_owner(self) -> None:
        """The instructor's page learns the follower count (of its broadcast)."""
        if self.kind == "broadcast":
            self.owner.send(self.status())


def fork_simulation(sim: Simulation) -> Simulation:
    """A private copy of ``sim`` that may run on its own: the history and the dead-time buffer
    are copied too (a snapshot shares them, which only a reader may)."""
    fork = sim.snapshot()
    fork.history = copy.deepcopy(fork.history)
    fork._delay = copy.deepcopy(fork._delay)  # noqa: SLF001 - the engine's own buffer, copied
    return fork


def _instructor(session: Session, what: str) -> None:
    if not session.instructor:
        raise Locked("type", f"{what} (the instructor's link opens a page that may)")


def _student(session: Session, ref: str) -> Session:
    """The session of the instructor's lab whose serial number is ``ref``."""
    for other in session.manager.sessions.values():
        if other.tag == f"#{ref}" and other.lab.name == session.lab.name and other is not session:
            return other
    raise ConfigError("ref", f"there is no session {ref} in this lab (it may have expired)")


def overview(session: Session) -> msgs.ClassOverview:
    """The sessions of the instructor's lab: anonymous unless the student typed a name."""
    broadcast = session.manager.broadcast_of(session)
    rows = []
    for other in session.manager.sessions.values():
        if other is session or other.lab.name != session.lab.name or other.instructor:
            continue
        rows.append(msgs.SessionRow(
            ref=other.tag.lstrip("#"), student=other.student, mode=other.sim.mode,
            t=other.sim.t, time_unit=other.sim.plant.time_unit, running=other.running,
            connected=other.connected,
            checks_met=other.checks_met, checks_total=len(other.lab.file.checks),
            presented=broadcast is not None and broadcast.session is other,
            replaying=other.played is not None))
    return msgs.ClassOverview(lab=session.lab.name, sessions=rows)


def handle(session: Session, msg: Any) -> None:
    """The instructor's page: ``broadcast``, ``show_tab``, ``overview``, ``watch``,
    ``present``; ``fork`` is a follower's (its connection handles it)."""
    manager = session.manager
    match msg:
        case pm.Broadcast():
            _instructor(session, "broadcasting")
            if msg.on:
                manager.start_lecture(session).tell_owner()
            else:
                manager.end_lecture(session)
                session.send(msgs.BroadcastState(on=False, code=None, followers=0, url=None))
        case pm.ShowTab():
            broadcast = manager.broadcast_of(session)
            if broadcast is not None:
                broadcast.relay(None, dumps(msgs.View(tab=msg.tab)), False)
        case pm.Overview():
            _instructor(session, "the class overview")
            session.send(overview(session))
        case pm.Watch():
            _instructor(session, "watching a student's session")
            lecture = manager.watch(session, _student(session, msg.ref))
            session.send(msgs.Watching(ref=msg.ref, code=lecture.code,
                                       url=f"/lecture/{lecture.code}/"))
        case pm.Present():
            _instructor(session, "presenting a student's session")
            broadcast = manager.broadcast_of(session)
            if broadcast is None:
                raise ConfigError("ref", "start the broadcast first: the class sees what it "
                                  "shows")
            broadcast.show(_student(session, msg.ref) if msg.ref is not None else session)
            session.send(overview(session))
        case pm.Fork():
            raise ConfigError("type", "fork is for a page that follows a lecture")
