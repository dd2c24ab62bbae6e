"""Run files: a run as its start and every change with its step, and its replay (issue 10).

A `Simulation` records each change made through its ``set_*`` methods (and a Clear) as a
`vcl.engine.Change`, with the step ``k`` at which it applied. A `RunFile` is that record at the
boundary, validated by pydantic: the modules the simulation was made with (`Start`), the typed
events (one model per kind, tagged by ``kind``), the step the run had reached (``end_k``) and the
lab it belongs to. `replay` makes a new simulation from the start and applies each event at its
step, advancing in between: the same calls on the same time grid (time is ``k * dt``), so the
replay's samples are the original's (a test compares them to 1e-12; in practice they are equal).

What a run file cannot reproduce is said in it: a record over `vcl.engine.MAX_CHANGES` changes
is marked incomplete and is refused, and a forked session's file starts where its original's did
(the fork copies the original's record, so the replay runs the original's part too).
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .controller import ControlStructure
from .engine import ConfigError, EngineSettings, Simulation
from .registry import Registry
from .signals import Signal

__all__ = ["RunFile", "Start", "LabRef", "Event", "run_file", "replay", "Player",
           "RunFileError", "load_run", "RUN_LINE", "STRUCTURAL", "start_simulation"]

#: The export line that carries the run file (after ``# ``): ``vcl replay EXPORT.csv`` reads it.
RUN_LINE = "run file: "


#: Events that may need a new compiled structure (the server rehearses them in a worker).
STRUCTURAL = frozenset({"mode", "plant", "controller", "pairing", "structure", "plant_params",
                        "controller_params", "clear"})


class RunFileError(ValueError):
    """A run file that cannot be read or replayed; the message says why in plain words."""


class _M(BaseModel):
    model_config = ConfigDict(extra="forbid")


class _Event(_M):
    k: int = Field(ge=0, description="the step (counted from the last Clear) it applied at")
    t: float = Field(description="k times dt, in seconds (for reading; k is what counts)")
    after_sample: bool = Field(False, description="a sampled controller's sample due at this "
                               "step was taken before the change")


class ModeEvent(_Event):
    kind: Literal["mode"]
    mode: Literal["manual", "auto"]
    track: bool = False


class TrackingEvent(_Event):
    kind: Literal["tracking"]
    on: bool


class PlantParamsEvent(_Event):
    kind: Literal["plant_params"]
    values: dict[str, float]


class ControllerParamsEvent(_Event):
    kind: Literal["controller_params"]
    values: dict[str, float]


class PlantEvent(_Event):
    kind: Literal["plant"]
    name: str
    params: dict[str, float] | None = None


class ControllerEvent(_Event):
    kind: Literal["controller"]
    name: str
    params: dict[str, float] | None = None


class PairingEvent(_Event):
    kind: Literal["pairing"]
    loops: list[tuple[str, str]]


class StructureEvent(_Event):
    kind: Literal["structure"]
    mvs: list[str]
    cvs: list[str]


class SignalEvent(_Event):
    kind: Literal["signal"]
    target: str
    signal: dict[str, Any]


class BiasEvent(_Event):
    kind: Literal["bias"]
    mv: str
    value: float


class StateEvent(_Event):
    kind: Literal["state"]
    x: list[float]


class ClearEvent(_Event):
    kind: Literal["clear"]


class SpeedEvent(_Event):
    kind: Literal["speed"]
    factor: float = Field(ge=0)


class OverrunEvent(_Event):
    kind: Literal["overrun"]


Event = Annotated[
    ModeEvent | TrackingEvent | PlantParamsEvent | ControllerParamsEvent | PlantEvent
    | ControllerEvent | PairingEvent | StructureEvent | SignalEvent | BiasEvent | StateEvent
    | ClearEvent | SpeedEvent | OverrunEvent,
    Field(discriminator="kind"),
]


class Start(_M):
    """What the simulation was made with, before any change."""

    plant: str
    plant_params: dict[str, float]
    controller: str
    controller_params: dict[str, float]
    settings: dict[str, Any]


class LabRef(_M):
    """The lab a run belongs to (the name, and the SHA-256 of its file as the session read it)."""

    name: str
    title: str = ""
    sha256: str | None = None
    student: str | None = None
    draws: dict[str, float] = Field(default_factory=dict)


class RunFile(_M):
    """A run: its start, every change with its step, and where it ended."""

    format: Literal["vcl-run"] = "vcl-run"
    version: Literal[1] = 1
    lab: LabRef | None = None
    start: Start
    events: list[Event]
    end_k: int = Field(ge=0, description="the step the run had reached (counted from Clear)")
    complete: bool = Field(True, description="false: changes were left out (too many)")

    @property
    def dt(self) -> float:
        return float(EngineSettings(**self.start.settings).dt)

    @property
    def end_t(self) -> float:
        return self.end_k * self.dt


def run_file(sim: Simulation, lab: LabRef | None = None) -> RunFile:
    """The run file of ``sim`` now (read only: a snapshot may be given from a worker)."""
    events = [{"k": c.k, "t": c.t, "kind": c.kind, "after_sample": c.after_sample, **c.args}
              for c in sim.changes]
    return RunFile.model_validate({
        "lab": lab, "start": sim.start, "events": events, "end_k": sim.k,
        "complete": sim.changes_complete})


def load_run(text: str, where: str = "the run file") -> RunFile:
    """A run file from JSON, or from an export that carries one (its ``# run file:`` line).

    Raises `RunFileError` naming the field that is wrong.
    """
    stripped = text.lstrip()
    if not stripped.startswith("{"):
        m = re.search(r"^# " + re.escape(RUN_LINE) + r"(\{.*\})$", text, re.MULTILINE)
        if m is None:
            raise RunFileError(f"{where} is neither a run file (JSON) nor an export that "
                               "carries one (a '# run file:' line)")
        stripped = m.group(1)
    try:
        data = json.loads(stripped)
    except json.JSONDecodeError as exc:
        raise RunFileError(f"{where} is not valid JSON (line {exc.lineno}, column "
                           f"{exc.colno}: {exc.msg})") from None
    try:
        return RunFile.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"])
        raise RunFileError(f"{where}: {loc or 'the file'}: {err['msg']}") from None


def start_simulation(run: RunFile, registry: Registry) -> Simulation:
    """The simulation ``run`` starts from, before its first event."""
    if not run.complete:
        raise RunFileError("the run file is incomplete (the run made more changes than a "
                           "run file keeps), so it cannot be replayed")
    s = run.start
    try:
        settings = EngineSettings(**s.settings)
    except TypeError as exc:
        raise RunFileError(f"start.settings: {exc}") from None
    plant = registry.plant(s.plant)(s.plant_params)
    sim = Simulation(plant, registry.controller(s.controller)(s.controller_params), settings)
    # The replay's own samples overrun exactly where the recorded run's did (wall-clock ones
    # would depend on this machine's load).
    sim.scripted_overruns = set()
    return sim


def apply_event(sim: Simulation, ev: Any, registry: Registry) -> None:
    """Make one recorded change (the same call the session made)."""
    match ev:
        case ModeEvent():
            sim.set_mode(ev.mode, track=ev.track)
        case TrackingEvent():
            sim.set_setpoint_tracking(ev.on)
        case PlantParamsEvent():
            sim.set_plant_params(ev.values)
        case ControllerParamsEvent():
            sim.set_controller_params(ev.values)
        case PlantEvent():
            sim.set_plant(registry.plant(ev.name), ev.params)
        case ControllerEvent():
            sim.set_controller(registry.controller(ev.name), ev.params)
        case PairingEvent():
            sim.set_pairing(tuple((mv, pv) for mv, pv in ev.loops))
        case StructureEvent():
            sim.set_structure(ControlStructure(tuple(ev.mvs), tuple(ev.cvs)))
        case SignalEvent():
            sim.set_signal(ev.target, Signal(**ev.signal))
        case BiasEvent():
            sim.set_bias(ev.mv, ev.value)
        case StateEvent():
            sim.set_state(np.asarray(ev.x, dtype=float))
        case ClearEvent():
            sim.clear()
        case SpeedEvent():
            sim.note("speed", factor=ev.factor)
        case OverrunEvent():
            pass  # the sample at this step overruns by script (and records it again)


class Player:
    """Plays a run file back on a simulation, step by step (`vcl replay`, the page's playback).

    `advance` moves the simulation on by at most ``n`` steps, applying each event when its step
    is reached; the run's overruns are scripted (`Simulation.scripted_overruns`).
    ``on_speed`` is told of each recorded speed change.
    """

    def __init__(self, run: RunFile, registry: Registry, sim: Simulation | None = None,
                 on_speed: Callable[[float], None] | None = None) -> None:
        self.run = run
        self.registry = registry
        self.sim = sim if sim is not None else start_simulation(run, registry)
        self.next = 0
        self.on_speed = on_speed
        #: Set when the user chose a speed during the playback: the run's own are then ignored.
        self.own_speed = False
        self.name = ""  # what the page calls it (the file's name)
        self._script()

    def _script(self) -> None:
        """The overrun steps of the present part of the run (from its last Clear)."""
        ks: set[int] = set()
        for e in self.run.events[self.next:]:
            if isinstance(e, ClearEvent):
                break
            if isinstance(e, OverrunEvent):
                ks.add(e.k)
        self.sim.scripted_overruns = ks

    @property
    def done(self) -> bool:
        return self.next >= len(self.run.events) and self.sim.k >= self.run.end_k

    def steps_to_next(self) -> int:
        """Steps until the next event (or the run's end)."""
        if self.next < len(self.run.events):
            return max(0, self.run.events[self.next].k - self.sim.k)
        return max(0, self.run.end_k - self.sim.k)

    def due(self) -> Any:
        """The next event if it applies at the present step, else None."""
        if self.next >= len(self.run.events):
            return None
        ev = self.run.events[self.next]
        if ev.k > self.sim.k:
            return None
        if ev.k < self.sim.k:
            raise RunFileError(f"events[{self.next}]: step {ev.k} lies before step "
                               f"{self.sim.k}, where the replay already is (the events must "
                               "be in order)")
        return ev

    def prepare(self, ev: Any, sim: Simulation | None = None) -> None:
        """What comes before ``ev`` at its step: the sample taken first in the recorded run."""
        sim = sim or self.sim
        if ev.after_sample and sim.sample_due():
            sim._controller_sample()  # noqa: SLF001 - the recorded order: sample, then change

    def apply(self, ev: Any, sim: Simulation | None = None) -> None:
        """Make ``ev`` on ``sim`` (the player's, or a copy a worker rehearses it on)."""
        try:
            apply_event(sim or self.sim, ev, self.registry)
        except (ConfigError, ValueError) as exc:
            raise RunFileError(f"events[{self.run.events.index(ev)}] ({ev.kind} at t = "
                               f"{ev.t:.6g} s) cannot be made here: {exc}") from None

    def applied(self, ev: Any) -> None:
        """``ev`` was made: go on to the next event."""
        self.next += 1
        if isinstance(ev, ClearEvent):
            self._script()
        if isinstance(ev, SpeedEvent) and self.on_speed is not None:
            self.on_speed(ev.factor)

    def apply_due(self) -> None:
        """Apply every event whose step is the present one."""
        while (ev := self.due()) is not None:
            self.prepare(ev)
            self.apply(ev)
            self.applied(ev)

    def advance(self, n: int) -> np.ndarray:
        """Up to ``n`` steps, events applied on the way; returns the rows recorded."""
        parts = []
        left = int(n)
        self.apply_due()
        while left > 0 and not self.done:
            m = min(left, self.steps_to_next())
            if m == 0:
                break
            parts.append(self.sim.advance(m))
            left -= m
            self.apply_due()
        if not parts:
            return np.empty((0, len(self.sim.history.columns)))
        return np.concatenate(parts)

    def finish(self) -> Simulation:
        """Play the rest of the run; the simulation as the run ended."""
        self.apply_due()
        while not self.done:
            self.advance(max(self.steps_to_next(), 1))
        return self.sim


def replay(run: RunFile, registry: Registry) -> Simulation:
    """The simulation of ``run`` replayed to its end (`vcl replay`).

    Raises `RunFileError` (a module this server lacks, an event out of order or refused) and
    `vcl.engine.Diverged` where the recorded run diverged too.
    """
    return Player(run, registry).finish()
