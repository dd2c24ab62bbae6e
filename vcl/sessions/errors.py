"""The errors a session's message can cause, and how they read on the page."""

from __future__ import annotations

from ..engine import ConfigError
from ..labs import LabLocked
from ..model import ParameterError
from ..registry import UnknownModule

__all__ = ["Locked", "SessionLimit", "HANDLED_ERRORS", "describe_error"]


class Locked(Exception):
    """A change the instructor has locked (the session's lab holds it: `vcl.labs.LabLocked`)."""

    def __init__(self, field: str, what: str) -> None:
        self.field = field
        self.message = f"{what} is locked by the instructor"
        super().__init__(self.message)


class SessionLimit(RuntimeError):
    """The server holds as many sessions as it accepts."""


# Errors a message can cause; the connection turns them into an "error" reply.
HANDLED_ERRORS = (ConfigError, ParameterError, UnknownModule, Locked, LabLocked, ValueError)


def describe_error(exc: BaseException) -> tuple[str, str]:
    """``(field, message)`` of an error raised while handling a message."""
    if isinstance(exc, ConfigError | Locked):
        return exc.field, exc.message
    if isinstance(exc, LabLocked):
        return exc.field, str(exc)
    if isinstance(exc, ParameterError):
        return exc.name, exc.message
    if isinstance(exc, UnknownModule):
        return "name", exc.message
    return "message", str(exc)
