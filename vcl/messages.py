"""Outbound websocket messages (server to page), typed like the inbound ones (`vcl.protocol`).

Every message a session or a connection sends is one of these models; `vcl.protocol.dumps`
writes it as JSON (NaN and Infinity as null). docs/protocol.md documents each one, and
tests/test_protocol_docs.py checks that the document and these models name the same messages
and fields; the tests' websocket client validates every message it receives against `Outbound`.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

__all__ = [
    "Outbound", "OUTBOUND", "Welcome", "State", "Frame", "History", "Analysis", "Stopped",
    "ActionProgress", "ActionResult", "Checks", "CheckVerdict", "BroadcastState", "View",
    "ClassOverview", "SessionRow", "Watching",
    "Notice", "Pong", "Error",
    "Structure", "Overruns",
    "parse_outbound", "BaseModel",
]


class _Out(BaseModel):
    model_config = ConfigDict(extra="forbid", arbitrary_types_allowed=True)


class Structure(_Out):
    mvs: list[str]
    cvs: list[str]


class Overruns(_Out):
    count: int
    worst: float


class ReplayState(_Out):
    """A run file being played back (`vcl.recording`)."""

    name: str
    events: int
    applied: int
    t_end: float
    #: In a lab: played back read-only (no change takes over; Clear goes back to the lab).
    read_only: bool = False
    #: The playback reached the run's end (a read-only replay stays until Clear).
    ended: bool = False


class State(_Out):
    """The whole configuration, sent after every change (and inside `Welcome`)."""

    type: Literal["state"] = "state"
    session: str
    plant: str
    controller: str
    plant_title: str
    controller_title: str
    plant_params: dict[str, float]
    controller_params: dict[str, float]
    mode: Literal["manual", "auto"]
    loop: Literal["open", "closed"]
    pairing: list[list[str]]
    structure: Structure
    bias: dict[str, float]
    signals: dict[str, dict[str, Any]]
    solver: str
    dt: float
    t: float
    running: bool
    speed: float
    columns: list[dict[str, Any]]
    transfer_functions: list[dict[str, Any]] | None
    locks: dict[str, Any]
    rows: int
    epoch: int
    period: float
    record_dt: float
    action: str | None
    stopped_reason: str | None
    dead_time: float
    controller_notes: list[str]
    plant_info: dict[str, Any]
    controller_info: dict[str, Any]
    preparing: str | None
    overruns: Overruns
    #: Closing the loop sets each constant set point to its PV (on by default).
    setpoint_tracking: bool = True
    #: A run file being played back, or None.
    replay: ReplayState | None = None


class Welcome(_Out):
    type: Literal["welcome"] = "welcome"
    session: str
    resumed: bool
    catalog: dict[str, Any]
    state: State
    lab: dict[str, Any]  # `vcl.labs.Lab.summary`: title, experiment, what is hidden, checks
    instructor: bool = False  # the instructor's session: it may broadcast
    following: str | None = None  # a lecture's join code: this page follows it, read-only
    forked: bool = False  # a private session forked from the lecture


class PredictedSeries(BaseModel):
    """One variable's predicted polyline: times (simulated s) and values (its units)."""

    t: list[float]
    y: list[float]


class Prediction(BaseModel):
    """What a predictive controller's latest sample predicts (`vcl.controller.Prediction`)."""

    t0: float
    sample: int
    series: dict[str, PredictedSeries]


class Frame(_Out):
    """Rows recorded in one tick. Built with ``model_construct`` on the hot path (20 a second
    per session, from the engine's own arrays), validated by the tests' client."""

    type: Literal["frame"] = "frame"
    columns: list[str]
    rows: Any  # (k, columns) numbers, null where a column is empty (r and e in Manual)
    t: float
    running: bool
    epoch: int
    #: The latest sample's prediction, in the first frame after it (a controller that
    #: `predicts`, in Auto); null in the others.
    prediction: Prediction | None = None


class History(_Out):
    type: Literal["history"] = "history"
    reason: Literal["request", "resume"]
    columns: list[str]
    rows: Any
    t0: float | None
    t1: float | None
    t: float
    epoch: int


class Analysis(_Out):
    """The Analysis and Controller tabs' data; the fields beyond these are those of
    `vcl.analysis.analyse`, documented there."""

    model_config = ConfigDict(extra="allow")
    type: Literal["analysis"] = "analysis"
    epoch: int
    banner: str
    closed: bool
    controller: dict[str, Any]
    elapsed_ms: float


class Stopped(_Out):
    type: Literal["stopped"] = "stopped"
    reason: str
    message: str
    t: float


class ActionProgress(_Out):
    type: Literal["action_progress"] = "action_progress"
    name: str
    fraction: float
    text: str


class ActionResult(_Out):
    type: Literal["action_result"] = "action_result"
    name: str
    message: str
    params: dict[str, float]
    details: dict[str, Any]
    applied: bool
    note: str


class CheckVerdict(_Out):
    """One of a lab's checks judged on the run (`vcl.labs.checks.CheckResult`)."""

    label: str
    metric: str
    status: Literal["met", "not met", "pending"]
    value: float | None
    limit: float | None
    bound: str
    margin: float | None
    unit: str
    text: str


class Checks(_Out):
    """The lab's checks judged on the run so far, about twice a second while it changes."""

    type: Literal["checks"] = "checks"
    results: list[CheckVerdict]
    t: float
    epoch: int


class BroadcastState(_Out):
    """To the instructor: the broadcast's join code and how many follow it."""

    type: Literal["broadcast"] = "broadcast"
    on: bool
    code: str | None
    followers: int
    url: str | None


class View(_Out):
    """To a broadcast's followers: the tab the instructor shows."""

    type: Literal["view"] = "view"
    tab: str


class SessionRow(_Out):
    """One session of the class overview (no session id: ``ref`` is its serial number)."""

    ref: str
    student: str | None
    mode: Literal["manual", "auto"]
    t: float
    #: The unit of ``t``: the session's plant's (`Plant.time_unit`).
    time_unit: str = "s"
    running: bool
    connected: bool
    checks_met: int | None
    checks_total: int
    presented: bool
    #: The session plays a run file back read-only: its time and checks are the run's, not
    #: the student's own.
    replaying: bool = False


class ClassOverview(_Out):
    """To the instructor: the sessions of its lab (the class overview)."""

    type: Literal["overview"] = "overview"
    lab: str
    sessions: list[SessionRow]


class Watching(_Out):
    """To the instructor: a student's session is followed at ``url`` (read-only)."""

    type: Literal["watching"] = "watching"
    ref: str
    code: str
    url: str


class Notice(_Out):
    type: Literal["notice"] = "notice"
    message: str
    reason: str | None = None  # "replaced": the session was opened in another tab


class Pong(_Out):
    type: Literal["pong"] = "pong"
    t: float


class Error(_Out):
    type: Literal["error"] = "error"
    field: str
    message: str
    request: str | None = None
    retry_after: float | None = None  # a full server: seconds until a slot may be free


Outbound = Annotated[
    Welcome | State | Frame | History | Analysis | Stopped | ActionProgress | ActionResult
    | Checks | BroadcastState | View | ClassOverview | Watching | Notice | Pong | Error,
    Field(discriminator="type"),
]

#: Message type -> model.
OUTBOUND: dict[str, type[_Out]] = {
    m.model_fields["type"].default: m
    for m in (Welcome, State, Frame, History, Analysis, Stopped, ActionProgress, ActionResult,
              Checks, BroadcastState, View, ClassOverview, Watching, Notice, Pong, Error)
}

_ADAPTER: TypeAdapter[Any] = TypeAdapter(Outbound)


def parse_outbound(obj: dict[str, Any]) -> Any:
    """Validate a received message (already decoded) against the outbound models."""
    return _ADAPTER.validate_python(obj)
