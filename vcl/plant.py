"""The plant contract: what a plant module declares and the equations it provides.

A plant is a nonlinear input/output system in the style of python-control's ``nlsys``::

    dx/dt = f(t, x, u, d, p)        y = h(t, x, u, d, p)

with states ``x``, manipulated variables ``u``, disturbances ``d``, process variables ``y`` and
parameters ``p``. ``f`` and ``h`` are written once with arithmetic and CasADi functions
(``ca.sin``, ``ca.exp``...) and are traced symbolically: the engine compiles them with the
controller into one RK4 step (fast enough for hundreds of sessions per process) and the analysis
gets exact Jacobians for linearisation. ``p`` maps parameter names to symbols, so a live parameter
change needs no rebuild; only parameters declared ``live=False`` rebuild the module.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from .model import Parameter, Variable, defaults, validate_params

__all__ = ["Plant"]

Sym = Any  # a casadi SX expression (or a float when evaluated numerically)


class Plant:
    """Base class of every plant module.

    Subclasses set the class attributes and implement `f` (and `h` when the process variables
    are not simply states). The per-build declarations (`states`, `inputs`, `outputs`,
    `disturbances`, `pairings`) may be class attributes, or be set in `build` when they depend
    on a structural parameter (a swarm's number of robots).

    Attributes
    ----------
    name, title
        Registry id (``dc_motor``) and the title shown in the page.
    parameters
        Declared parameters (`vcl.model.Parameter`).
    doc
        Markdown with TeX math (``$...$``, ``$$...$$``) for the Plant tab.
    animation
        JavaScript source of the animation (see docs/authoring.md), or None for the generic
        bar-gauge animation built from the variables' declarations.
    time_scale
        Seconds of simulated time that show one response (a step and its settling); the live
        chart's default time window.
    time_unit
        The unit of the plant's time, "s" or "min" (the CSTR's equations are per minute): the
        engine's time and every time parameter are in it, and the page says so on its axes,
        readings and speed menu ("1× (1 min per second)"). A plant whose unit follows a
        structural parameter sets it in `build` (the linear plant's CSTR preset).
    pairings
        For each manipulated variable, the process variables it may control in Auto; the first
        is the default.
    """

    name: ClassVar[str] = ""
    title: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    parameters: ClassVar[tuple[Parameter, ...]] = ()
    doc: ClassVar[str] = ""
    animation: ClassVar[str | None] = None
    #: Simulated seconds a student needs to see one response: the live chart's default window.
    time_scale: ClassVar[float] = 10.0
    #: The unit of simulated time: "s", or "min" for equations per minute (the page runs one
    #: unit of it per second at speed 1).
    time_unit: str = "s"

    states: tuple[Variable, ...] = ()
    inputs: tuple[Variable, ...] = ()
    outputs: tuple[Variable, ...] = ()
    disturbances: tuple[Variable, ...] = ()
    pairings: Mapping[str, tuple[str, ...]] = {}
    #: Outputs computed from the state for the record and the chart only (a swarm's centroid,
    #: spread and closest distance), given by `derive`; no controller sees them.
    derived: tuple[Variable, ...] = ()
    #: True when a controller may read the plant state (`vcl.controller.Signals.x`), as an
    #: LQR or an MPC with full-state measurement would.
    measurable_state: ClassVar[bool] = False

    def __init__(self, params: Mapping[str, float] | None = None) -> None:
        self.params: dict[str, float] = defaults(self.parameters)
        self.params.update(validate_params(self.parameters, params or {}))
        self.check_params(self.params)
        self.build()

    @classmethod
    def check_params(cls, params: Mapping[str, float]) -> None:
        """Check relations between parameters (each alone is checked by its declaration).

        Raise `vcl.ParameterError` naming the parameter. Called on every change, before it is
        applied.
        """

    # -- structure ---------------------------------------------------------------------------
    def build(self) -> None:
        """Set the per-build declarations from ``self.params`` (structural parameters)."""

    def structure_key(self) -> tuple[float, ...]:
        """Values of the parameters that need a rebuild; equal keys share compiled code."""
        return tuple(self.params[p.name] for p in self.parameters if not p.live)

    # -- equations ---------------------------------------------------------------------------
    def f(self, t: Sym, x: Sym, u: Sym, d: Sym, p: Mapping[str, Sym]) -> Sym:
        """State derivative; return a list or a CasADi column of length ``len(states)``."""
        raise NotImplementedError

    def h(self, t: Sym, x: Sym, u: Sym, d: Sym, p: Mapping[str, Sym]) -> Sym:
        """Process variables; by default the states named like the outputs."""
        names = [s.name for s in self.states]
        return [x[names.index(o.name)] for o in self.outputs]

    def derive(self, t: Sym, x: Sym, u: Sym, d: Sym, p: Mapping[str, Sym]) -> Sym:
        """The derived outputs (one per `derived` variable), written like `h`."""
        return []

    def x0(self) -> np.ndarray:
        """Initial state for the current parameters (zeros by default)."""
        return np.zeros(len(self.states))

    def sample_time(self) -> float:
        """Sample time of a discrete plant (0: continuous, the default).

        A discrete plant moves only at its samples, by `update`; its `f` returns zeros (the
        engine's RK steps between samples then hold the state) and `h` gives the outputs."""
        return 0.0

    def update(self, t: float, x: np.ndarray, u: np.ndarray, d: np.ndarray,
               p: Mapping[str, float]) -> np.ndarray:
        """The state at the next sample of a discrete plant, from the state, MVs and
        disturbances held over this one (numbers, not symbols)."""
        raise NotImplementedError

    def u0(self) -> np.ndarray:
        """The MVs at the start, Manual's first bias (zeros by default).

        A plant in absolute units (a reactor's coolant temperature in K) starts at its
        operating point instead of at 0."""
        return np.zeros(len(self.inputs))

    def dead_time(self, p: Mapping[str, float]) -> float:
        """Input dead time in seconds applied to every manipulated variable (0: none)."""
        return 0.0

    def linear_model(self, p: Mapping[str, float]) -> Any | None:
        """An exact linear model (``control.StateSpace`` from [u, d] to y), if the plant has one.

        The analysis uses it when given; otherwise it linearises `f` and `h` at the current
        operating point with CasADi's exact Jacobians.
        """
        return None

    # -- helpers the framework uses ------------------------------------------------------------
    @classmethod
    def info(cls, instance: Plant | None = None) -> dict[str, object]:
        """JSON-ready declaration for the page and ``vcl list --json``."""
        plant = instance if instance is not None else cls()
        return {
            "name": cls.name,
            "title": cls.title,
            "summary": cls.summary,
            "parameters": [p.info() for p in cls.parameters],
            "states": [v.info() for v in plant.states],
            "inputs": [v.info() for v in plant.inputs],
            "outputs": [v.info() for v in plant.outputs],
            "disturbances": [v.info() for v in plant.disturbances],
            "derived": [v.info() for v in plant.derived],
            "pairings": {k: list(v) for k, v in plant.pairings.items()},
            "has_animation": cls.animation is not None,
            "time_scale": float(cls.time_scale),
            "time_unit": plant.time_unit,
        }

    def symbols(self) -> dict[str, ca.SX]:
        """CasADi symbols of the parameters, in declaration order."""
        return {p.name: ca.SX.sym(p.name) for p in self.parameters}

    def param_vector(self) -> np.ndarray:
        return np.array([self.params[p.name] for p in self.parameters], dtype=float)

    def default_pairing(self) -> tuple[tuple[str, str], ...]:
        """One loop per manipulated variable, each with its first allowed process variable."""
        return tuple((mv.name, self.pairings[mv.name][0]) for mv in self.inputs)
