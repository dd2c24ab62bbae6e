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
    """The instructor's session broadcast to its followers."""

    def __init__(self, code: str, session: Session) -> None:
        self.code = code
        self.session = session
        self.followers: list[Put] = []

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
        return msgs.BroadcastState(on=True, code=self.code, followers=len(self.followers),
                                   url=f"/lecture/{self.code}/")


def fork_simulation(sim: Simulation) -> Simulation:
    """A private copy of ``sim`` that may run on its own: the history and the dead-time buffer
    are copied too (a snapshot shares them, which only a reader may)."""
    fork = sim.snapshot()
    fork.history = copy.deepcopy(fork.history)
    fork._delay = copy.deepcopy(fork._delay)  # noqa: SLF001 - the engine's own buffer, copied
    return fork


def handle(session: Session, msg: Any) -> None:
    """``broadcast`` and ``show_tab`` from the instructor's page; ``fork`` is a follower's."""
    manager = session.manager
    match msg:
        case pm.Broadcast():
            if not session.instructor:
                raise Locked("type", "broadcasting (the instructor's link opens a page that "
                             "may)")
            if msg.on:
                lecture = manager.start_lecture(session)
                session.send(lecture.status())
            else:
                manager.end_lecture(session)
                session.send(msgs.BroadcastState(on=False, code=None, followers=0, url=None))
        case pm.ShowTab():
            if session.lecture is not None:
                session.send(msgs.View(tab=msg.tab))
        case pm.Fork():
            raise ConfigError("type", "fork is for a page that follows a lecture")
