"""Declarations shared by every plant and controller module.

A module describes itself with typed data (parameters, variables, pairings) rather than with
docstrings or page markup, so the page, the CLI, the export and the contract checker all read the
same facts. See docs/authoring.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

__all__ = [
    "Parameter",
    "Variable",
    "Role",
    "ParameterError",
    "validate_params",
    "defaults",
    "require_ordered",
]

Role = Literal["state", "mv", "pv", "disturbance", "derived"]


class ParameterError(ValueError):
    """A parameter value that a module cannot accept (unknown name, out of range, not finite)."""

    def __init__(self, name: str, message: str) -> None:
        super().__init__(f"{name}: {message}")
        self.name = name
        self.message = message


@dataclass(frozen=True)
class Parameter:
    """One adjustable parameter of a plant or controller.

    Parameters
    ----------
    name
        Identifier used in messages, the CLI (``--set name=value``) and the export.
    label
        Text shown next to the control in the page; also its accessible name.
    unit
        SI unit as text ("kg m^2", "s", "" for dimensionless).
    default, min, max
        Default value and the closed range the module accepts.
    description
        One sentence shown as help in the page.
    live
        True when a change applies to the running simulation at the next period boundary;
        False when it needs the module to be rebuilt (the run still goes on, see engine).
    kind
        "float", "int" or "bool" (a bool is sent as 0 or 1 and shown as a switch).
    log
        Suggest a logarithmic slider.
    shown_when
        Show the parameter only when other parameters have given values (see the field).
    choices
        For an "int" parameter, the name of each value from ``min`` to ``max`` (PI²'s scheme:
        ``("1: Kc + Ki1/s + Ki2/s²", ...)``); the page shows a menu instead of a number box.
    cell
        ``(table, row, column)``: the page shows the parameter as a cell of the table titled
        ``table`` (the MPC's weights per CV), named by its column and row headers, so the label
        must read ``"column row"``. Empty: a field of its own.
    """

    name: str
    label: str
    unit: str
    default: float
    min: float
    max: float
    description: str = ""
    live: bool = True
    kind: Literal["float", "int", "bool"] = "float"
    log: bool = False  # suggest a logarithmic slider (gains and time constants over decades)
    #: Show this parameter only when each named parameter has one of the given values, e.g.
    #: ``(("scheme", (1.0,)),)`` for a gain that only scheme 1 uses. Empty: always shown.
    shown_when: tuple[tuple[str, tuple[float, ...]], ...] = ()
    #: Names of the values of an "int" parameter, from ``min`` up (the page shows a menu).
    choices: tuple[str, ...] = ()
    #: ``(table, row, column)`` of the page's table this parameter is a cell of; empty: none.
    cell: tuple[str, str, str] = ()

    def check(self, value: float) -> float:
        """Return ``value`` coerced to this parameter's kind, or raise `ParameterError`."""
        if isinstance(value, bool):
            value = float(value)
        if not isinstance(value, int | float):
            raise ParameterError(self.name, f"expected a number, got {type(value).__name__}")
        v = float(value)
        if not math.isfinite(v):
            raise ParameterError(self.name, "must be a finite number")
        if v < self.min or v > self.max:
            raise ParameterError(
                self.name,
                f"{v:g} is out of range [{self.min:g}, {self.max:g}] {self.unit}".rstrip(),
            )
        if self.kind == "int":
            if v != round(v):
                raise ParameterError(self.name, f"{v:g} is not a whole number")
            return float(round(v))
        if self.kind == "bool":
            if v not in (0.0, 1.0):
                raise ParameterError(self.name, "must be 0 (off) or 1 (on)")
        return v

    def info(self) -> dict[str, object]:
        """JSON-ready description for the page and ``vcl list --json``."""
        return {
            "name": self.name,
            "label": self.label,
            "unit": self.unit,
            "default": self.default,
            "min": self.min,
            "max": self.max,
            "description": self.description,
            "live": self.live,
            "kind": self.kind,
            "log": self.log,
            "shown_when": {name: list(values) for name, values in self.shown_when},
            "choices": list(self.choices),
            "cell": list(self.cell) or None,
        }


@dataclass(frozen=True)
class Variable:
    """A signal of a plant: a state, manipulated variable, process variable or disturbance.

    ``range`` is the span the animation and the sliders use by default; it bounds nothing.
    ``limits`` (MVs only) bounds what the actuator can apply: a motor's supply voltage, a valve's
    0-100 %. The engine saturates the applied MV there in Manual and Auto alike, as the device
    would, and a controller's own output limits act within them.
    ``color`` is the one colour used for this variable everywhere (seed 2.2.1).
    """

    name: str
    label: str
    unit: str
    color: str
    role: Role
    range: tuple[float, float] = (0.0, 1.0)
    description: str = ""
    #: Recorded in the history and the export (a swarm records derived outputs instead of
    #: every robot's state). A variable not recorded is not charted either.
    recorded: bool = True
    #: Chart pane the variable is drawn in ("" : the pane of its role).
    group: str = ""
    #: For a disturbance: whether a controller sees it (`vcl.controller.Signals.d`).
    measured: bool = True
    #: For an MV: the actuator's physical limits (low, high), or None for none.
    limits: tuple[float, float] | None = None

    def info(self) -> dict[str, object]:
        return {
            "name": self.name,
            "label": self.label,
            "unit": self.unit,
            "color": self.color,
            "role": self.role,
            "range": list(self.range),
            "description": self.description,
            "recorded": self.recorded,
            "group": self.group,
            "measured": self.measured,
            "limits": list(self.limits) if self.limits is not None else None,
        }


def defaults(parameters: tuple[Parameter, ...]) -> dict[str, float]:
    """Default values of ``parameters`` as a dict."""
    return {p.name: float(p.default) for p in parameters}


def validate_params(
    parameters: tuple[Parameter, ...], values: Mapping[str, float], *, partial: bool = True
) -> dict[str, float]:
    """Check ``values`` against the declarations and return them coerced.

    Raises `ParameterError` naming the first bad parameter; unknown names are errors so that a
    misspelt parameter is never silently ignored.
    """
    by_name = {p.name: p for p in parameters}
    out: dict[str, float] = {} if partial else defaults(parameters)
    for name, value in values.items():
        if name not in by_name:
            import difflib

            close = difflib.get_close_matches(name, list(by_name), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            known = ", ".join(by_name) or "none"
            raise ParameterError(name, f"unknown parameter (known: {known}){hint}")
        out[name] = by_name[name].check(value)
    return out


def require_ordered(params: Mapping[str, float], low: str, high: str) -> None:
    """Raise `ParameterError` on ``low`` unless ``params[low] <= params[high]`` (limits)."""
    if params[low] > params[high]:
        raise ParameterError(low, f"{params[low]:g} is above {high} = {params[high]:g}")


@dataclass(frozen=True)
class Pairing:
    """Which process variable each manipulated variable controls in Auto (one loop per MV)."""

    loops: tuple[tuple[str, str], ...] = field(default_factory=tuple)  # (mv, pv)
