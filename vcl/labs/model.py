"""What a lab file may say: the TOML document as pydantic models (data only, never code).

``extra="forbid"`` everywhere, so a misspelt key is an error that names it (with its file and
line, `vcl.labs.load`); an item is either a bare value (a start value the student may change) or
a table saying how it is held: ``locked`` (a fixed value), ``min``/``max`` (a narrower range),
``random`` (drawn per student). docs/instructors.md shows every key.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, model_validator

from ..protocol import SignalModel

__all__ = [
    "LabFile", "ParamRule", "ModuleSection", "ModeItem", "TrackingItem", "SpeedItem", "PairingItem",
    "SignalItem", "Hide", "CheckSpec", "TABS", "PANELS", "GRAPHS", "METRICS",
]

#: Tabs a lab may hide (the Simulation tab, where the lab runs, stays).
TABS = ("info", "plant", "controller", "analysis")
#: Panels a lab may hide: the page's element of each is in static/js/lab.js.
PANELS = ("animation", "plant_params", "controller_params", "generator", "export")
#: Graphs of the Analysis tab (static/js/analysis.js).
GRAPHS = ("step", "pz", "bode", "nyquist", "nichols", "rlocus")
#: What a check measures on the run (vcl.labs.checks).
METRICS = ("overshoot", "settling_time", "rise_time", "offset", "iae", "itae", "mv_limit")

Finite = Annotated[float, Field(allow_inf_nan=False)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _bare_value(v: Any) -> Any:
    """``K = 2.0`` means ``K = {value = 2.0}`` (a start value, free)."""
    return v if isinstance(v, dict | BaseModel) else {"value": v}


class ParamRule(_Model):
    """How one parameter is held: a start value, locked, bounded, or drawn per student."""

    value: Finite | None = None
    locked: bool = False
    min: Finite | None = None
    max: Finite | None = None
    random: Literal["uniform", "loguniform", "normal"] | None = None
    mean: Finite | None = None
    sd: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None

    @model_validator(mode="after")
    def _coherent(self) -> ParamRule:
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ValueError(f"min ({self.min:g}) is above max ({self.max:g})")
        if self.random is not None and self.value is not None:
            raise ValueError("give a value or a random draw, not both")
        if self.random in ("uniform", "loguniform") and (self.min is None or self.max is None):
            raise ValueError(f"a {self.random} draw needs min and max")
        if self.random == "loguniform" and self.min is not None and self.min <= 0:
            raise ValueError("a loguniform draw needs min > 0")
        if self.random == "normal" and (self.mean is None or self.sd is None):
            raise ValueError("a normal draw needs mean and sd (min and max clip it)")
        if self.random != "normal" and (self.mean is not None or self.sd is not None):
            raise ValueError("mean and sd belong to random = \"normal\"")
        if self.locked and self.value is None and self.random is None:
            raise ValueError("a locked parameter needs its value (or a random draw)")
        if self.value is not None:
            lo = -math.inf if self.min is None else self.min
            hi = math.inf if self.max is None else self.max
            if not lo <= self.value <= hi:
                raise ValueError(f"value {self.value:g} is outside min..max")
        return self

    @property
    def bounded(self) -> bool:
        return self.min is not None or self.max is not None


ParamEntry = Annotated[ParamRule, BeforeValidator(_bare_value)]


class ModuleSection(_Model):
    """``[plant]`` or ``[controller]``: the module, whether students may swap it, its parameters.

    ``locked`` fixes the module only: its parameters stay free unless they are locked themselves
    (or ``lock_params`` locks every one not listed).
    """

    name: str | None = Field(None, min_length=1, max_length=64)
    locked: bool = False
    lock_params: bool = False
    params: dict[str, ParamEntry] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _named(self) -> ModuleSection:
        if self.locked and self.name is None:
            raise ValueError("locked needs the module's name")
        return self


class ModeItem(_Model):
    value: Literal["manual", "auto"] = "manual"
    locked: bool = False


class TrackingItem(_Model):
    """"Set point tracks PV in Manual" (on by default); locked: students cannot switch it."""

    value: bool = True
    locked: bool = False


class SpeedItem(_Model):
    value: Annotated[float, Field(ge=0, le=1000, allow_inf_nan=False)] = 1.0
    locked: bool = False


class PairingItem(_Model):
    """The PV of each MV (``[["u", "y"]]``); locked: the pairing and structure are fixed."""

    value: list[tuple[str, str]] | None = None
    locked: bool = False


class SignalItem(SignalModel):
    """A generator of the lab (``[signals."setpoint:y"]``); locked: students cannot change it."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)
    locked: bool = False


class Hide(_Model):
    """What the page leaves out: tabs (absent from the page and its keyboard order), panels,
    chart traces (variable names) and graphs of the Analysis tab."""

    tabs: list[Literal["info", "plant", "controller", "analysis"]] = Field(default_factory=list)
    panels: list[Literal["animation", "plant_params", "controller_params", "generator",
                         "export"]] = Field(default_factory=list)
    plots: list[str] = Field(default_factory=list)
    analysis: list[Literal["step", "pz", "bode", "nyquist", "nichols", "rlocus"]] = Field(
        default_factory=list)


class CheckSpec(_Model):
    """One specification on the run, e.g. overshoot <= 5 (%) on the response to a step.

    The response is the one that starts at ``after`` (the scenario's step time) and is judged
    until ``until`` (None: the run's end); ``pv`` names the loop (None: the first).
    """

    metric: Literal["overshoot", "settling_time", "rise_time", "offset", "iae", "itae",
                    "mv_limit"]
    max: Finite | None = None
    min: Finite | None = None
    pv: str | None = None
    after: Finite = 0.0
    until: Finite | None = None
    band: Annotated[float, Field(gt=0, lt=1)] = 0.02  # settling band (2 %)
    label: str = ""

    @model_validator(mode="after")
    def _bound(self) -> CheckSpec:
        if self.metric == "mv_limit":
            if self.max is not None or self.min is not None:
                raise ValueError("mv_limit takes no min or max: it is met when no MV limit "
                                 "is hit")
        elif self.max is None and self.min is None:
            raise ValueError(f"the check on {self.metric} needs max (or min)")
        if self.until is not None and self.until <= self.after:
            raise ValueError("until must be after 'after'")
        return self


def _item(cls: type) -> Any:
    """``mode = "auto"`` means ``mode = {value = "auto"}``."""
    return Annotated[cls, BeforeValidator(_bare_value)]


class LabFile(_Model):
    """A whole lab file (docs/instructors.md)."""

    title: str = Field(min_length=1, max_length=200)
    summary: str = Field("", max_length=2000)
    experiment: str = Field("", max_length=100_000)
    seed: Literal["session", "name"] = "session"
    plant: ModuleSection = Field(default_factory=ModuleSection)
    controller: ModuleSection = Field(default_factory=ModuleSection)
    mode: _item(ModeItem) = Field(default_factory=ModeItem)  # type: ignore[valid-type]
    tracking: _item(TrackingItem) = Field(  # type: ignore[valid-type]
        default_factory=TrackingItem)
    speed: _item(SpeedItem) = Field(default_factory=SpeedItem)  # type: ignore[valid-type]
    pairing: _item(PairingItem) = Field(default_factory=PairingItem)  # type: ignore[valid-type]
    signals: dict[Annotated[str, Field(pattern=r"^(setpoint|mv|disturbance):[A-Za-z_]\w*$")],
                  SignalItem] = Field(default_factory=dict)
    hide: Hide = Field(default_factory=Hide)
    checks: list[CheckSpec] = Field(default_factory=list, max_length=32)
