"""The controller contract.

A controller owns a `ControlStructure`: the manipulated variables (MVs) it drives and the
controlled variables (CVs) it gives set points to, not necessarily as many of one as of the
other. The one-PV-per-MV pairing of chapter 2 is its decentralised special case (``decentralised =
True``: MV ``j`` is driven from CV ``j`` alone, as PID and PI² do on the two tanks).

A controller sees, through `Signals`, the set points of its CVs (a sampled one also their preview
``r(t + k Ts)``: the signal generators are functions of time), the CVs, every plant output, the
plant state where the plant declares it measurable, the measured disturbances, and the MVs
applied last. Two kinds exist (seed 2.3.6):

* continuous (``sampled = False``): its states ``xc`` integrate together with the plant's in the
  same RK step. It provides symbolic `deriv` and `output`, written like a plant's equations.
* sampled (``sampled = True``): it runs in Python every `sample_time` seconds through `step`, and
  its output is held between samples (zero-order hold). MPC is of this kind.

Build, then update (acados' split): `build` runs when the controller is made for a plant and a
structure, and again on any structural change of either (sizes, horizons, a model); live
parameters change without a rebuild, and `plant_changed` tells the controller that a live plant
parameter did. Both kinds give `initial_state` (or `reset`) for bumpless transfer: the state for
which the output equals the MVs being applied at the moment of the switch.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from .model import Parameter, Variable, defaults, validate_params

__all__ = ["Controller", "ControlStructure", "Signals", "Action", "ActionResult",
           "DesignDynamics", "Prediction", "error_feedback"]

Sym = Any


@dataclass(frozen=True)
class ControlStructure:
    """The MVs a controller drives and the CVs it controls (names of plant variables).

    For a decentralised controller the two have the same length and MV ``j`` is paired with CV
    ``j``; a multivariable one may have more or fewer CVs than MVs.
    """

    mvs: tuple[str, ...]
    cvs: tuple[str, ...]

    @classmethod
    def from_pairs(cls, pairs: tuple[tuple[str, str], ...]) -> ControlStructure:
        return cls(tuple(m for m, _ in pairs), tuple(c for _, c in pairs))

    @property
    def pairs(self) -> tuple[tuple[str, str], ...]:
        """``(mv, cv)`` per loop; only meaningful for a square structure."""
        return tuple(zip(self.mvs, self.cvs, strict=False))

    @property
    def square(self) -> bool:
        return len(self.mvs) == len(self.cvs)


@dataclass(frozen=True)
class Action:
    """A button a controller offers in its panel ("Tune from FOPDT", "Optimise ITAE").

    ``needs(plant)`` says why the action cannot apply to ``plant`` (a sentence), or returns
    None when it can; the page shows the button off, with that reason, from the start, and
    asks again whenever the plant or its parameters change. None: always applicable.
    """

    name: str
    label: str
    description: str = ""
    needs: Callable[[Any], str | None] | None = None

    def available(self, plant: Any) -> str | None:
        """None when the action applies to ``plant``; otherwise why not."""
        if self.needs is None or plant is None:
            return None
        try:
            return self.needs(plant)
        except Exception as exc:  # a broken check must not break the state message
            return f"could not check ({exc})"


@dataclass
class ActionResult:
    """What an action produced: new controller parameters, a message, and details to show."""

    params: dict[str, float] = field(default_factory=dict)
    message: str = ""
    details: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class DesignDynamics:
    """A continuous transfer function ``num(s)/den(s)`` (coefficients, highest power first)
    that a controller's gains place, with what it describes (`Controller.design_dynamics`)."""

    title: str
    num: tuple[float, ...]
    den: tuple[float, ...]
    #: What the unit step is a step of, in words.
    step: str = "unit step"
    #: What to change when they are unstable, in words.
    advice: str = ""


@dataclass(frozen=True)
class Prediction:
    """The trajectories one sample of a predictive controller predicts (`Controller.predicted`).

    ``series`` maps a plant variable's name (a CV or an MV) to its polyline ``(t, y)``: times
    in simulated seconds from the sample's time ``t0`` on, values in the variable's units (an
    MV as a staircase, held between moves). ``sample`` counts the controller's samples, so a
    reader can tell a new prediction from the one it has."""

    t0: float
    sample: int
    series: dict[str, tuple[list[float], list[float]]]


@dataclass
class Signals:
    """What a controller sees at one instant: CasADi symbols inside `Controller.output` and
    `Controller.deriv`, numbers in `initial_state`, `reset` and `step`.

    Attributes
    ----------
    r, y
        Set points and values of the CVs, one entry per CV.
    bias
        One per MV: the manual output, where the controller starts from.
    outputs
        Every plant output, in the plant's order.
    d
        The measured disturbances, in the plant's order.
    x
        The plant state, where the plant declares it measurable (``Plant.measurable_state``);
        None otherwise.
    u
        The MVs applied now (numeric only): at a take-over, the ones to continue from; at a
        sample, the ones held since the last.
    preview
        Set points over the controller's `preview` horizon, shape (preview, CVs): row ``k`` is
        ``r(t + k Ts)`` (numeric, sampled controllers).
    xc
        The state of the controller being replaced when it is rebuilt with new structural
        parameters (same class), so it can carry over what still means the same; None on
        Manual -> Auto and when another controller takes over.
    t
        Time in seconds (numeric only).
    chunk
        Inside `Controller.output` and `Controller.deriv` of a controller with a `chunk_size`:
        the symbols of the values `Controller.chunk_values` computes before each chunk.
    """

    r: Any
    y: Any
    bias: Any
    outputs: Any = None
    d: Any = None
    x: Any = None
    u: Any = None
    preview: Any = None
    xc: Any = None
    t: float = 0.0
    chunk: Any = None


class Controller:
    """Base class of every controller module.

    Attributes
    ----------
    name, title, summary, parameters, doc
        As for plants. `parameters` may be extended per instance in `build` (one weight per CV).
    decentralised
        True when MV ``j`` is driven from CV ``j`` alone (one loop per pair); the structure must
        then be square.
    n_states
        Continuous states per loop of a decentralised controller; `build` may set `nx` (the
        total) instead.
    sampled
        True for a discrete-time controller run by `step` every `sample_time`.
    gain_parameter
        The parameter the Analysis tab's root locus varies (None: a factor on the whole law).
    preview
        Set points a sampled controller receives per sample (``Signals.preview`` rows).
    """

    name: ClassVar[str] = ""
    title: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    parameters: tuple[Parameter, ...] = ()
    doc: ClassVar[str] = ""
    sampled: ClassVar[bool] = False
    decentralised: ClassVar[bool] = True
    n_states: ClassVar[int] = 0
    gain_parameter: ClassVar[str | None] = None
    #: Whether closing the loop may set its constant set points to the PVs (the page's "set
    #: point tracks the PV in Manual"). False for a law whose set points are not values to hold
    #: but shifts from a neutral 0 (the flocking law moves its path by the centroid's).
    setpoint_tracking: ClassVar[bool] = True
    #: True when the compiled law depends on the plant's parameters (an LQR gain solved from
    #: the plant's model): every plant parameter change then rebuilds the controller.
    follows_plant: ClassVar[bool] = False
    actions: ClassVar[tuple[Action, ...]] = ()
    #: What a sampled controller records beside the plant (an MPC's estimated disturbances),
    #: declared per build like a plant's variables and given by `recorded_values` after each
    #: sample; held between samples, empty in Manual, charted and exported like any column.
    recorded: tuple[Variable, ...] = ()
    #: True when `predicted` gives the trajectories the latest sample predicts (an MPC's): the
    #: page offers to overlay them on the chart.
    predicts: ClassVar[bool] = False
    #: Values a continuous controller computes from the state at the start of each chunk of
    #: steps (`chunk_values`), constant within it and seen as ``Signals.chunk``: a swarm's
    #: neighbour lists, which let the compiled step skip the pairs that cannot act. 0: none.
    chunk_size: int = 0

    def __init__(
        self,
        params: Mapping[str, float] | None = None,
        plant: Any = None,
        structure: ControlStructure | None = None,
        *,
        carry: bool = False,
    ) -> None:
        """Build for ``plant`` and ``structure``; ``carry``: ``params`` come from the controller
        being rebuilt, and those the new build no longer declares (a weight of a CV that is
        gone) are dropped instead of refused."""
        self.structure = structure or ControlStructure(("u",), ("y",))
        if self.decentralised and not self.structure.square:
            raise ValueError(f"{self.name} controls one CV per MV: give it as many CVs "
                             f"({len(self.structure.cvs)}) as MVs ({len(self.structure.mvs)})")
        self.nx = self.n_states * len(self.structure.mvs)
        self.preview = 1
        self.plant = plant
        if plant is not None:
            self.build(plant)
        self.params: dict[str, float] = defaults(self.parameters)
        given = dict(params or {})
        if carry:
            declared = {q.name for q in self.parameters}
            given = {k: v for k, v in given.items() if k in declared}
        self.params.update(validate_params(self.parameters, given))
        self.check_params(self.params)
        self._conversion: tuple[tuple[str, ...], dict[str, float]] | None = None

    @property
    def n_loops(self) -> int:
        """MVs driven (the loops of a decentralised controller)."""
        return len(self.structure.mvs)

    def build(self, plant: Any) -> None:
        """Prepare for ``plant`` and `structure`; runs again on every structural change.

        May set `nx`, `preview` and ``self.parameters`` (parameters whose number follows the
        plant or the structure); ``self.params`` is not set yet when it runs.
        """

    @classmethod
    def structure_for(cls, plant: Any) -> ControlStructure | None:
        """The structure this controller takes when it is chosen for ``plant`` (or ``plant``
        for it), or None: the plant's default pairing (a multivariable controller chosen mid-run
        keeps the structure in place).

        A law that drives every MV from the whole state, with no set point per MV (a swarm's
        flocking law), names its own here, so that the record holds no loop per MV.
        """
        return None

    @classmethod
    def contract_plants(cls) -> list[Any]:
        """Plant instances the contract checker builds and runs this controller for (default:
        none given, so one and two first-order lags). A controller written for one kind of plant
        (a flocking law for unicycles) names instances of that plant."""
        return []

    def plant_changed(self, plant: Any) -> None:
        """A live parameter of ``plant`` changed (an MPC re-linearises its model here).

        Not called when `follows_plant` is set: the controller is rebuilt instead."""

    def actuator_limits(self) -> list[tuple[float, float]]:
        """The plant's actuator limits (`vcl.Variable.limits`) of each MV of `structure`,
        ``(-inf, inf)`` where it declares none. The engine saturates the applied MVs there
        whatever the controller says; a controller with output limits and anti-windup
        (PID, PI², LQR) narrows them to its own ``u_min``/``u_max`` so that its integrators
        know when the actuator is saturated."""
        inf = float("inf")
        by_name = {v.name: v.limits for v in getattr(self.plant, "inputs", ())}
        return [tuple(map(float, by_name[m])) if by_name.get(m) else (-inf, inf)
                for m in self.structure.mvs]

    def output_limits(self, p: Mapping[str, Sym], j: int) -> tuple[Sym, Sym]:
        """Loop ``j``'s output limits: ``p["u_min"]``, ``p["u_max"]`` within the actuator's."""
        lo, hi = self.actuator_limits()[j]
        u_min, u_max = p["u_min"], p["u_max"]
        fmax, fmin = (np.fmax, np.fmin) if isinstance(u_min, float | int) else (_fmax, _fmin)
        return (fmax(u_min, lo) if lo > -np.inf else u_min,
                fmin(u_max, hi) if hi < np.inf else u_max)

    @classmethod
    def check_params(cls, params: Mapping[str, float]) -> None:
        """Check relations between parameters (each alone is checked by its declaration).

        Raise `vcl.ParameterError` naming the parameter, e.g. an output limit u_min above
        u_max. Called on every change, before it is applied.
        """

    @classmethod
    def convert_params(
        cls, old: Mapping[str, float], changes: Mapping[str, float]
    ) -> tuple[dict[str, float], list[str]]:
        """Parameters after the structural change ``changes`` of ``old``, and notes on it.

        Called before the controller is rebuilt for a structural parameter (e.g. the PI²'s
        scheme), so that the parameters of the new structure can be converted from the present
        tuning. Values in ``changes`` win over any conversion. Default: ``{**old, **changes}``.
        """
        return {**old, **changes}, []

    def note_conversion(self, notes: list[str]) -> None:
        """Keep ``notes`` from `convert_params`; `notes` shows them until a parameter changes."""
        self._conversion = (tuple(notes), dict(self.params)) if notes else None

    def structure_key(self) -> tuple[float, ...]:
        """Values the compiled law depends on beyond the live parameters (equal keys share
        compiled code): the structural parameters, and the plant's when `follows_plant`."""
        own = tuple(self.params[p.name] for p in self.parameters if not p.live)
        if self.follows_plant and self.plant is not None:
            return own + tuple(sorted(self.plant.params.items()))
        return own

    def param_vector(self) -> np.ndarray:
        return np.array([self.params[p.name] for p in self.parameters], dtype=float)

    # -- continuous controllers ----------------------------------------------------------------
    def deriv(self, xc: Sym, sig: Signals, p: Mapping[str, Sym], dt: float) -> Sym:
        """d(xc)/dt (`nx` entries; loop by loop for a decentralised controller)."""
        return []

    def output(self, xc: Sym, sig: Signals, p: Mapping[str, Sym], dt: float) -> Sym:
        """The MVs of `structure`, in its order."""
        raise NotImplementedError

    def initial_state(
        self, sig: Signals, p: Mapping[str, float], dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """State and bias that make the output equal ``sig.u`` now (bumpless transfer).

        Returns ``(xc, bias)``; a controller without enough states to absorb the jump moves the
        bias instead (manual reset), as a P-only controller on a plant would.
        """
        return np.zeros(self.nx), sig.bias

    def retune(self, old: Mapping[str, float], new: Mapping[str, float], xc: np.ndarray,
               sig: Signals, dt: float) -> np.ndarray | None:
        """The state that keeps the output continuous when live parameters change in Auto.

        ``old`` and ``new`` are the parameters before and after; ``xc`` the present state,
        ``sig`` the present signals. Return the new state, or None to keep ``xc`` (the output
        then moves as the law says: a P-only controller's gain change moves its output, and
        that is what it means). An integral state re-scaled here is what industrial
        controllers do so that a retune at steady state gives no kick. Default: None.
        """
        return None

    # -- sampled controllers -------------------------------------------------------------------
    def sample_time(self, p: Mapping[str, float]) -> float:
        """Sample time in seconds of a sampled controller."""
        raise NotImplementedError

    def reset(self, sig: Signals) -> None:
        """Prepare a sampled controller to take over bumplessly from ``sig.u``."""

    def step(self, sig: Signals) -> np.ndarray:
        """One sample of a sampled controller at ``sig.t``: the MVs to hold until the next."""
        raise NotImplementedError

    def recorded_values(self) -> Sequence[float]:
        """The values of `recorded` after the latest `step` (NaN where there is none yet)."""
        return [float("nan")] * len(self.recorded)

    def predicted(self) -> Prediction | None:
        """What the latest sample predicts (`predicts` controllers): the CVs and MVs over the
        horizon as polylines in absolute units and simulated time; None before a sample."""
        return None

    def chunk_values(self, x: np.ndarray, xc: np.ndarray, p: np.ndarray,
                     seconds: float) -> np.ndarray:
        """The `chunk_size` values for a chunk of ``seconds`` starting from the plant state
        ``x`` and the controller state ``xc``, with the controller's parameter vector ``p``.

        The compiled program is shared by every session of the same structure: the result
        must depend on the arguments and the structure only. It may change how fast the step
        runs, never what it computes."""
        return np.zeros(0)

    # -- analysis ------------------------------------------------------------------------------
    def transfer_function(self, p: Mapping[str, float], dt: float) -> Any | None:
        """The per-loop transfer function from error to MV of a decentralised linear controller
        (``control.TransferFunction``, the same on every loop), or None."""
        return None

    def design_dynamics(self, p: Mapping[str, float]) -> list[DesignDynamics]:
        """Linear dynamics that the gains place although the loop is not linear (a flocking
        law's position error per axis): the Analysis tab shows each one's poles and unit-step
        response and says when they are unstable. Empty (the default): none."""
        return []

    def linear_model(self, p: Mapping[str, float], dt: float) -> Any | None:
        """The controller as a ``control.StateSpace`` from ``[r (CVs); outputs (all)]`` to the
        MVs, where it is linear (None: it is not, or has no model).

        The default builds it from `transfer_function`: ``u_j = C (r_j - y_cv_j)`` per loop. A
        sampled controller returns a discrete model with its sample time.
        """
        tf = self.transfer_function(p, dt)
        if tf is None or self.plant is None:
            return None
        names = [v.name for v in self.plant.outputs]
        return error_feedback(tf, [names.index(cv) for cv in self.structure.cvs], len(names))

    # -- notes ---------------------------------------------------------------------------------
    def notes(self) -> list[str]:
        """Remarks on the current parameters that the page shows under them (optional).

        Called after every change; return short sentences, or an empty list (the default). A
        note informs and never blocks: invalid values are refused by `validate_params` instead.
        The base class returns the notes of the last `convert_params` while the parameters are
        the ones it produced; an override should include ``super().notes()``.
        """
        conv = self._conversion
        return list(conv[0]) if conv is not None and conv[1] == self.params else []

    # -- actions -------------------------------------------------------------------------------
    def run_action(
        self, name: str, plant: Any, progress: Callable[[float, str], None]
    ) -> ActionResult:
        """Run the action ``name`` for ``plant`` (in a worker thread; may take seconds).

        ``progress(fraction, text)`` reports progress to the page. The session applies
        ``result.params`` to the running controller at the next period boundary.
        """
        raise KeyError(name)

    @classmethod
    def info(cls, instance: Controller | None = None) -> dict[str, object]:
        """JSON-ready declaration: of ``instance`` as built when given (its parameters may
        follow the plant), else of the class."""
        params = instance.parameters if instance is not None else cls.parameters
        return {
            "name": cls.name,
            "title": cls.title,
            "summary": cls.summary,
            "parameters": [p.info() for p in params],
            "sampled": cls.sampled,
            "decentralised": cls.decentralised,
            "recorded": [v.info() for v in getattr(instance, "recorded", cls.recorded)],
            "predicts": cls.predicts,
            "actions": [{"name": a.name, "label": a.label, "description": a.description,
                         "unavailable": a.available(getattr(instance, "plant", None))}
                        for a in cls.actions],
        }


def _fmax(a: Any, b: float) -> Any:
    import casadi as ca

    return ca.fmax(a, b)


def _fmin(a: Any, b: float) -> Any:
    import casadi as ca

    return ca.fmin(a, b)


def error_feedback(C: Any, cv_rows: list[int], ny: int) -> Any:
    """The decentralised law ``u_j = C (r_j - y_{cv_j})`` as a ``control.StateSpace`` from
    ``[r (CVs); y (all ny outputs)]`` to the MVs (``cv_rows``: the outputs that are the CVs)."""
    import control

    c1 = control.ss(C)
    n = len(cv_rows)
    blocks = control.append(*([c1] * n)) if n > 1 else c1
    sel = np.zeros((n, ny))
    sel[np.arange(n), cv_rows] = 1.0
    # e = r - y_cv: [I, -S] maps [r; y] onto the errors the blocks act on.
    E = np.hstack([np.eye(n), -sel])
    return control.ss(blocks.A, blocks.B @ E, blocks.C, blocks.D @ E, blocks.dt)
