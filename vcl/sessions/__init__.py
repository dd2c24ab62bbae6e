"""Sessions: one live simulation per connected user (seed 2.3.5), kept through a reload.

The package is split by job and composed by the manager:

* `session`: the core: one simulation, its connection, the state message;
* `pacer`: the task that advances the simulation against the wall clock;
* `handlers`: the inbound messages, dispatched by `match` over the `vcl.protocol` union;
* `manager`: creates sessions with unguessable ids, keeps a disconnected one for a grace period
  so that reloading the tab resumes it, lends a closed tab's slot to a new student;
* `errors`: what a refused message says.

The slow work of every session runs in `vcl.workers`. See docs/protocol.md for every message.
"""

from ..protocol import dumps
from .errors import HANDLED_ERRORS, Locked, SessionLimit, describe_error
from .manager import SessionManager
from .session import Session, snapshot

__all__ = [
    "Session",
    "SessionManager",
    "Locked",
    "SessionLimit",
    "snapshot",
    "dumps",
    "HANDLED_ERRORS",
    "describe_error",
]
