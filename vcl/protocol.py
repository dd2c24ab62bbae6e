"""The websocket protocol: every inbound message as a pydantic model (docs/protocol.md).

Inbound messages are a tagged union on ``type``; ``extra="forbid"`` makes a misspelt field an
error that names it. Outbound messages are plain dicts built by the session and passed through
`json_safe`, which turns every non-finite float into ``null``: the page never sees NaN/Infinity.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
import orjson
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, field_validator

__all__ = [
    "Inbound",
    "parse_inbound",
    "ProtocolError",
    "json_safe",
    "dumps",
    "SignalModel",
]

Finite = Annotated[float, Field(allow_inf_nan=False)]


class _Msg(BaseModel):
    # strict: "0.1" or true where a number belongs is an error naming the field, not a number.
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class SignalModel(_Msg):
    """A signal generator setting (see `vcl.signals.Signal`)."""

    kind: Literal["constant", "step", "ramp", "sine", "square", "pulse", "sawtooth"] = "constant"
    amplitude: Finite = 0.0
    offset: Finite = 0.0
    period: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 1.0
    duty: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] = 0.5
    start: Finite = 0.0


class Hello(_Msg):
    """First message of a connection; ``session`` resumes a session within its grace period.

    ``lab`` names the lab of the page (``/lab/NAME/``; None: the lab of ``/``), ``name`` the
    student's name when one was typed (the lab may tie its per-student draws to it)."""

    type: Literal["hello"]
    session: str | None = None
    lab: str | None = Field(default=None, pattern=r"^[a-z0-9][a-z0-9_-]{0,63}$")
    name: str | None = Field(default=None, min_length=1, max_length=64)
    #: The instructor's token (the link ``vcl serve`` prints): this session may broadcast.
    instructor: str | None = Field(default=None, min_length=1, max_length=128)
    #: A lecture's join code: follow the instructor's broadcast session, read-only.
    follow: str | None = Field(default=None, pattern=r"^[A-Z0-9]{4,8}$")


class Run(_Msg):
    type: Literal["run"]


class Stop(_Msg):
    type: Literal["stop"]


class Clear(_Msg):
    type: Literal["clear"]


class SetParams(_Msg):
    type: Literal["set_params"]
    target: Literal["plant", "controller"]
    values: dict[str, Finite] = Field(min_length=1, max_length=64)


class SetPlant(_Msg):
    type: Literal["set_plant"]
    name: str = Field(min_length=1, max_length=64)


class SetController(_Msg):
    type: Literal["set_controller"]
    name: str = Field(min_length=1, max_length=64)


class SetMode(_Msg):
    type: Literal["set_mode"]
    mode: Literal["manual", "auto"]


class SetName(_Msg):
    """The student's name, typed in the page (the free lab's field): the export carries it.
    Empty: anonymous again."""

    type: Literal["set_name"]
    name: str = Field(max_length=64)


class SetTracking(_Msg):
    """Whether the set point tracks the PV in Manual (closing the loop starts at e = 0)."""

    type: Literal["set_tracking"]
    on: bool


class SetPairing(_Msg):
    type: Literal["set_pairing"]
    pairing: list[tuple[str, str]] = Field(min_length=1, max_length=32)


class SetStructure(_Msg):
    """The MVs a (multivariable) controller drives and the CVs it controls; not square."""

    type: Literal["set_structure"]
    mvs: list[str] = Field(min_length=1, max_length=256)
    cvs: list[str] = Field(min_length=1, max_length=256)


class SetBias(_Msg):
    type: Literal["set_bias"]
    mv: str
    value: Finite


class SetSignal(_Msg):
    type: Literal["set_signal"]
    target: str = Field(pattern=r"^(setpoint|mv|disturbance):[A-Za-z_][A-Za-z0-9_]*$")
    signal: SignalModel


class SetSetpoint(_Msg):
    """The set-point needle: the loop's set point becomes a constant ``value``."""

    type: Literal["set_setpoint"]
    pv: str | None = None
    value: Finite


class SetSpeed(_Msg):
    """Simulated seconds per wall-clock second; 0 runs as fast as possible."""

    type: Literal["set_speed"]
    factor: Annotated[float, Field(ge=0, le=1000, allow_inf_nan=False)]

    @field_validator("factor")
    @classmethod
    def _not_tiny(cls, v: float) -> float:
        if 0 < v < 0.01:
            raise ValueError("speed factor must be 0 (as fast as possible) or at least 0.01")
        return v


class HistoryRequest(_Msg):
    """Ask for recorded samples between ``t0`` and ``t1`` (the look-back slider)."""

    type: Literal["history"]
    t0: Finite
    t1: Finite
    max_points: Annotated[int, Field(ge=10, le=20000)] = 2000


class Analyse(_Msg):
    """Recompute the analysis now; ``pv`` chooses the loop shown (MIMO plants)."""

    type: Literal["analyse"]
    pv: str | None = Field(default=None, max_length=64)


class Ping(_Msg):
    type: Literal["ping"]


class Broadcast(_Msg):
    """The instructor's session starts (``on``) or ends its broadcast to the class."""

    type: Literal["broadcast"]
    on: bool


class Fork(_Msg):
    """A follower takes a private session from the instructor's state of this instant."""

    type: Literal["fork"]


class ShowTab(_Msg):
    """The tab the instructor shows: a broadcast's followers show it too."""

    type: Literal["show_tab"]
    tab: Literal["info", "plant", "controller", "analysis", "simulation"]


class Overview(_Msg):
    """The instructor's page asks for the class overview: the sessions of its lab."""

    type: Literal["overview"]


class Watch(_Msg):
    """The instructor opens a student's session read-only (``ref`` from the overview)."""

    type: Literal["watch"]
    ref: str = Field(pattern=r"^[0-9]{1,9}$")


class Present(_Msg):
    """The instructor's broadcast shows a student's session (``ref``), or its own (null)."""

    type: Literal["present"]
    ref: str | None = Field(default=None, pattern=r"^[0-9]{1,9}$")


class RunAction(_Msg):
    """Run a controller action (a button of the controller's panel, e.g. a tuning rule)."""

    type: Literal["action"]
    name: str = Field(min_length=1, max_length=64)


Inbound = Annotated[
    Hello
    | Run
    | Stop
    | Clear
    | SetParams
    | SetPlant
    | SetController
    | SetMode
    | SetTracking
    | SetName
    | SetPairing
    | SetStructure
    | SetBias
    | SetSignal
    | SetSetpoint
    | SetSpeed
    | HistoryRequest
    | Analyse
    | Ping
    | RunAction
    | Broadcast
    | Fork
    | ShowTab
    | Overview
    | Watch
    | Present,
    Field(discriminator="type"),
]

_ADAPTER: TypeAdapter[Any] = TypeAdapter(Inbound)


class ProtocolError(ValueError):
    """An inbound message that failed validation; ``field`` and ``message`` go to the page."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


def parse_inbound(raw: str | bytes) -> Any:
    """Validate one JSON message; raise `ProtocolError` naming the first bad field."""
    try:
        return _ADAPTER.validate_json(raw)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"]) or "message"
        # Pydantic puts the tag in the location of union members: drop it for readability.
        parts = loc.split(".")
        if len(parts) > 1 and parts[0] in _TAGS:
            loc = ".".join(parts[1:])
        msg = err["msg"]
        if err["type"] == "union_tag_invalid":
            loc, msg = "type", f"unknown message type (known: {', '.join(sorted(_TAGS))})"
        elif err["type"] == "union_tag_not_found":
            loc, msg = "type", "missing message type"
        elif err["type"] == "json_invalid":
            loc, msg = "message", f"not valid JSON ({err.get('ctx', {}).get('error', msg)})"
        raise ProtocolError(loc, msg) from None


_TAGS = {
    "hello", "run", "stop", "clear", "set_params", "set_plant", "set_controller", "set_mode",
    "set_tracking", "set_pairing", "set_structure", "set_bias", "set_signal", "set_setpoint",
    "set_speed", "history", "analyse", "ping", "action", "broadcast", "fork", "show_tab",
    "overview", "watch", "present",
}


def json_safe(obj: Any) -> Any:
    """Copy of ``obj`` with numpy types made plain and every NaN/Infinity replaced by None."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind == "f":
            arr = obj.astype(object)
            arr[~np.isfinite(obj)] = None
            return arr.tolist()
        return obj.tolist()
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


_ORJSON_OPTIONS = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS


def dumps(msg: Any) -> str:
    """JSON text of an outbound message.

    orjson writes every NaN and Infinity (also inside numpy arrays) as ``null``, so nothing
    non-finite can reach the page, and it is some twenty times faster than the standard library
    on a frame, which matters at 20 frames a second for every session of the process.
    """
    return orjson.dumps(msg, default=_default, option=_ORJSON_OPTIONS).decode()


def _default(obj: Any) -> Any:
    # orjson serialises C-contiguous float arrays natively; anything else numpy goes through
    # json_safe, which keeps the NaN-to-null rule.
    if isinstance(obj, np.ndarray | np.generic):
        return json_safe(obj)
    if isinstance(obj, BaseModel):  # an outbound message (vcl.messages), maybe nested
        extra = obj.__pydantic_extra__
        return {**obj.__dict__, **extra} if extra else obj.__dict__
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")
