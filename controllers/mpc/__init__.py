"""Offset-free model predictive control (seed chapter 4, Appendix B.2): methods I-IV in the 48
variants of Table 4-1, with hard input and input-rate bounds and soft output bounds.

The numerics live beside the controller, as they serve it only:

- `core`: the variants, the predictor, the closed-form law and the estimators;
- `qp`: the constrained sample through CasADi's conic interface;
- `plant_model`: the discrete affine model of the plant at the MPC's sample time.
"""

from __future__ import annotations

import math

import numpy as np

from vcl import Controller, Parameter, Signals, Variable, register_controller
from vcl.controller import Prediction

from .core import ESTIMATORS, FORMS, METHODS, VARIANTS, Law, Memory, Variant, Weights, fast_step
from .plant_model import delay_samples, plant_model, with_input_delay
from .qp import QP, SOLVERS, Bounds

__all__ = ["MPC"]

NONE = 1e6  # a bound at or beyond ±1e6 is no bound
_ONE = np.ones(1)


ROW_NAMES = tuple(f"{v.row}: {v.method}, {v.state[:3]}. state, {v.output[:3]}. output, "
                  f"estimator {v.estimator}" for v in VARIANTS)
SOLVER_NAMES = tuple(SOLVERS)

DOC = r"""
## Offset-free MPC (Table 4-1)

At every sample $T_s$ the controller predicts the CVs over $N_p$ samples from a linear model of
the plant, chooses $N_c$ moves of the MVs (held after the last) that minimise

$$J = \sum_{j=1}^{N_p} \lVert r(k+j) - y(k+j) \rVert_Q^2 + \lVert \cdot \rVert_R^2
      + \sum_{j=1}^{N_p} \lVert z(k+j) \rVert_S^2 + \sum_{j=1}^{N_p} \lVert w(k+j) \rVert_W^2$$

and applies the first. Four methods remove the steady-state offset (seed 4.3):

| method | what it adds | R weighs |
|---|---|---|
| I | integral states $z(k+1) = z(k) + r(k) - y(k)$ weighted by S | $u$ |
| II | nothing: the cost weighs the input velocity | $\Delta u$ |
| III | integral states and the velocity cost | $\Delta u$ |
| IV | integral and double-integral states $w(k+1) = w(k) + z(k)$, weighted by S and W | $u$ |

Each method predicts with a **standard** or an **incremental** state equation (the increment
form cancels a constant state disturbance) and a **standard** or **incremental** output
equation (the increment form starts from the measured output, so a constant output
disturbance cancels), and estimates the state with **none** (the plant's state is measured),
the **standard** estimator (4-13)-(4-15) or the **incremental** one (4-90)-(4-92): 4 × 2 × 2 × 3
= the 48 rows of Table 4-1, chosen by **row** or by the four choices. On a plant whose state is
neither measured nor an output (the DC motor's current, the tank cascade), the default row 1
and a row kept through a plant swap run with the standard estimator instead of none, as a
note under the parameters says; choosing estimator none there is refused.

The estimators follow the seed's MATLAB code (B.2.2), which produced the table: the standard
one uses $u(k-1)$ (the printed $u(k)$ is a misprint) and the incremental one updates $\hat d$ and
$\hat p$ with the standard innovation. **estimator form** = "printed" uses the incremental
innovation for them as (4-91), (4-92) print it. The gains are $L_x = l_x C^+$,
$L_d = l_d C^+$ and $L_p = l_p I$.

### The model

The model comes from the plant: a discrete plant's own matrices, or the linearisation at the
operating point where the loop is closed, discretised by zero-order hold at $T_s$ (re-done when
a plant parameter changes). On a nonlinear plant the model is right only near that point: the
mismatch is real, and only the offset-free variants remove its offset. A plant's dead time θ
(the FOPDT's) is in the model as a delay line of round(θ / Ts) samples of the MVs, so the
prediction knows that a move reaches the plant only then.

### Weights and bounds

One Q, S, W per CV and one R per MV, in the two tables under the controller's parameters (per
CV: Q, S, W and the soft bounds; per MV: R and the hard bounds, in the variables' units); a CV
with Q = S = W = 0 is left uncontrolled (the seed's reactor temperature). With **scaled
weights** on (the default) they act on the variables divided by the spans of their declared
ranges, so that 1 means as much on a concentration as on a temperature; off, on the variables
as they are, as the seed's weights do.

Bounds: hard on each MV ($u_{min}$, $u_{max}$) and its rate per sample ($\Delta u_{max}$);
soft on each CV ($y_{min}$, $y_{max}$, exceeded only at the price ρ per unit squared). Values at
±1e6 mean no bound. With bounds the sample is a QP solved by the chosen solver (daqp by
default), unless the closed-form law's moves already meet every bound; without, it is the
closed-form law. When a bound is active the notes say which one and at which move (a soft
output bound that holds: from which step of the horizon); a QP that
cannot be solved is said in plain words and the last feasible move is held.

### What it thinks

The Simulation chart overlays the latest sample's predicted CVs and moves over the horizon,
dashed (*Show predictions*), and records the estimated disturbances d̂ and p̂ beside the plant.

### Taking over

The first sample after the loop is closed holds the MVs it takes over from and records one
sample of history (the incremental forms need $\hat x(k-1)$); the controller acts from the
second sample on, with its integral states at zero.
"""


#: The titles of the page's tables of per-CV and per-MV parameters (`Parameter.cell`).
CV_TABLE = "Per CV: weights and soft bounds"
MV_TABLE = "Per MV: weight and hard bounds"


def _cv_params(cv: str, unit: str = "") -> tuple[Parameter, ...]:
    def cell(col: str) -> tuple[str, str, str]:
        return (CV_TABLE, cv, col)

    return (
        Parameter(f"Q_{cv}", f"Q {cv}", "", 1.0, 0.0, 1e6, f"Weight of {cv}'s tracking error",
                  cell=cell("Q")),
        Parameter(f"S_{cv}", f"S {cv}", "", 1.0, 0.0, 1e6, f"Weight of {cv}'s error integral "
                  "(methods I, III, IV)", cell=cell("S")),
        Parameter(f"W_{cv}", f"W {cv}", "", 0.5, 0.0, 1e6, f"Weight of {cv}'s double integral "
                  "(method IV)", cell=cell("W")),
        Parameter(f"ymin_{cv}", f"ymin {cv}", unit, -NONE, -NONE, NONE,
                  f"Soft lower bound on {cv} (-1e6: none)", cell=cell("ymin")),
        Parameter(f"ymax_{cv}", f"ymax {cv}", unit, NONE, -NONE, NONE,
                  f"Soft upper bound on {cv} (1e6: none)", cell=cell("ymax")),
    )


def _mv_params(mv: str, unit: str = "") -> tuple[Parameter, ...]:
    def cell(col: str) -> tuple[str, str, str]:
        return (MV_TABLE, mv, col)

    return (
        Parameter(f"R_{mv}", f"R {mv}", "", 0.5, 1e-9, 1e6, f"Weight of {mv} (its velocity for "
                  "methods II, III)", log=True, cell=cell("R")),
        Parameter(f"umin_{mv}", f"umin {mv}", unit, -NONE, -NONE, NONE,
                  f"Lower bound on {mv} (-1e6: none)", cell=cell("umin")),
        Parameter(f"umax_{mv}", f"umax {mv}", unit, NONE, -NONE, NONE,
                  f"Upper bound on {mv} (1e6: none)", cell=cell("umax")),
        Parameter(f"dumax_{mv}", f"Δumax {mv}", unit, NONE, 0.0, NONE,
                  f"Largest change of {mv} per sample (1e6: none)", cell=cell("Δumax")),
    )


@register_controller
class MPC(Controller):
    name = "mpc"
    title = "Offset-free MPC (Table 4-1)"
    summary = "Model predictive control, methods I-IV in 48 variants; bounds; QP via CasADi."
    doc = DOC
    sampled = True
    decentralised = False
    predicts = True
    parameters = (
        Parameter("row", "row", "", 1, 1, 48, "Row of Table 4-1 (sets the four choices below)",
                  live=False, kind="int", choices=ROW_NAMES),
        Parameter("method", "method", "", 1, 1, 4, "Offset-free method", live=False,
                  kind="int", choices=("I: integral states", "II: input velocity",
                                       "III: both", "IV: double integral states")),
        Parameter("state_eq", "state equation", "", 0, 0, 1, "Form of the state equation",
                  live=False, kind="int", choices=FORMS),
        Parameter("output_eq", "output equation", "", 0, 0, 1, "Form of the output equation",
                  live=False, kind="int", choices=FORMS),
        Parameter("estimator", "estimator", "", 0, 0, 2, "State and disturbance estimator",
                  live=False, kind="int", choices=ESTIMATORS),
        Parameter("estimator_form", "estimator form", "", 0, 0, 1, "Innovation of d̂ and p̂ in "
                  "the incremental estimator", live=False, kind="int",
                  choices=("B.2 code", "printed (4-91), (4-92)")),
        Parameter("Np", "Np", "", 12, 1, 200, "Prediction horizon (samples)", live=False,
                  kind="int"),
        Parameter("Nc", "Nc", "", 3, 1, 50, "Control horizon (moves)", live=False, kind="int"),
        Parameter("Ts", "Ts", "s", 1.0, 1e-3, 1e4, "Sample time", live=False, log=True),
        Parameter("lx", "lx", "", 0.2, 0.0, 2.0, "State estimator gain (Lx = lx C⁺)"),
        Parameter("ld", "ld", "", 0.1, 0.0, 2.0, "State-disturbance gain (Ld = ld C⁺)"),
        Parameter("lp", "lp", "", 0.03, 0.0, 2.0, "Output-disturbance gain (Lp = lp I)"),
        Parameter("solver", "QP solver", "", 0, 0, len(SOLVER_NAMES) - 1, "Solver of the "
                  "constrained sample", kind="int", choices=SOLVER_NAMES),
        Parameter("rho", "ρ", "", 1e4, 1e-3, 1e9, "Price of exceeding a soft output bound",
                  log=True),
        Parameter("scaled", "scaled weights", "", 1, 0, 1, "Weights act on the variables "
                  "divided by their declared ranges' spans (off: on the variables as they are, "
                  "as the seed's weights do)", kind="bool"),
    )

    # ------------------------------------------------------------------ parameters
    @classmethod
    def convert_params(cls, old, changes):
        """The row and the four choices name the same thing: keep them in step."""
        new = {**old, **changes}
        if "row" in changes:
            v = Variant.of_row(int(changes["row"]))
            new.update(method=METHODS.index(v.method) + 1, state_eq=FORMS.index(v.state),
                       output_eq=FORMS.index(v.output), estimator=ESTIMATORS.index(v.estimator))
        elif any(k in changes for k in ("method", "state_eq", "output_eq", "estimator")):
            new["row"] = cls.variant_of(new).row
        return new, []

    @staticmethod
    def variant_of(p) -> Variant:
        return Variant(METHODS[int(p["method"]) - 1], FORMS[int(p["state_eq"])],
                       FORMS[int(p["output_eq"])], ESTIMATORS[int(p["estimator"])])

    @classmethod
    def check_params(cls, params):
        from vcl import ParameterError

        if params["Nc"] > params["Np"]:
            raise ParameterError("Nc", f"the control horizon ({params['Nc']:g}) must not exceed "
                                 f"the prediction horizon Np ({params['Np']:g})")
        for k, v in params.items():
            if k.startswith("umin_") and v > params.get("umax_" + k[5:], v):
                raise ParameterError(k, f"the lower bound is above the upper bound of {k[5:]}")
            if k.startswith("ymin_") and v > params.get("ymax_" + k[5:], v):
                raise ParameterError(k, f"the lower bound is above the upper bound of {k[5:]}")

    # ------------------------------------------------------------------ build
    def build(self, plant) -> None:
        st = self.structure
        mvs = [v.name for v in plant.inputs]
        outs = [v.name for v in plant.outputs]
        self.mv_idx = [mvs.index(m) for m in st.mvs]
        self.cv_idx = [outs.index(c) for c in st.cvs]
        states = [v.name for v in plant.states]
        self._x_from_y = ([outs.index(s) for s in states]
                          if set(states) <= set(outs) else None)
        base = list(type(self).parameters)
        ts_plant = float(plant.sample_time())
        # A sample time that suits the plant: its own when it is discrete, else about 1/60 of
        # the time one response takes (the CSTR's minute).
        ts = ts_plant if ts_plant > 0 else float(plant.time_scale) / 60.0
        base[[p.name for p in base].index("Ts")] = Parameter(
            "Ts", "Ts", plant.time_unit, ts, ts_plant if ts_plant > 0 else 1e-3, 1e4, "Sample time"
            + (" (a multiple of the plant's)" if ts_plant > 0 else ""), live=False, log=True)
        out_units = {v.name: v.unit for v in plant.outputs}
        in_units = {v.name: v.unit for v in plant.inputs}
        self.parameters = (*base,
                           *(q for cv in st.cvs for q in _cv_params(cv, out_units.get(cv, ""))),
                           *(q for mv in st.mvs for q in _mv_params(mv, in_units.get(mv, ""))))
        self._law: Law | None = None
        self._law_key: tuple | None = None
        self._qp: QP | None = None
        self._qp_key: tuple | None = None
        self._model = None
        self._model_stale = True
        self._m: np.ndarray | None = None  # the law's memory, packed (`core.FastStep`)
        self._fast = self._fast_law = None
        self._seen = None
        self._bounded = False
        self._last = None
        self._x_zero = np.zeros(len(plant.states))
        self._nx = len(plant.states)  # the plant's states in the model (before the delay line)
        self._nd = 0  # the dead time in samples: a delay line of as many inputs in the model
        self._first = True
        # d̂ (one per state of the model) and p̂ (one per CV), recorded beside the plant.
        units = {v.name: v.unit for v in plant.outputs}
        self.recorded = (
            *(Variable(f"dhat_{v.name}", f"d̂ {v.label}", v.unit, "#8c564b", "derived",
                       description=f"Estimated state disturbance of {v.name}")
              for v in plant.states),
            *(Variable(f"phat_{cv}", f"p̂ {cv}", units.get(cv, ""), "#e377c2", "derived",
                       description=f"Estimated output disturbance of {cv}") for cv in st.cvs))
        self._notes: list[str] = []
        self._k = 0

    def __init__(self, params=None, plant=None, structure=None, *, carry=False):
        params = dict(params or {})
        self._built_notes: list[str] = []
        four = ("method", "state_eq", "output_eq", "estimator")
        if "row" in params and not all(k in params for k in four):
            params = type(self).convert_params(params, {"row": params["row"]})[0]
        elif any(k in params for k in four) and "row" not in params:
            full = {p.name: p.default for p in type(self).parameters if p.name in four}
            params["row"] = self.variant_of({**full, **params}).row
        super().__init__(params, plant, structure, carry=carry)
        self.preview = int(self.params["Np"]) + 1
        if plant is not None:
            ts_p = float(plant.sample_time())
            ts = self.sample_time(self.params)
            if ts_p > 0 and abs(round(ts / ts_p) * ts_p - ts) > 1e-9 * max(1.0, ts):
                from vcl import ParameterError

                raise ParameterError("Ts", f"the MPC's sample time ({ts:g}) must be a multiple "
                                     f"of the plant's ({ts_p:g})")
            v = self.variant_of(self.params)
            if v.estimator == "none" and not self._state_known(plant):
                if "row" in params and not carry:  # the user's own choice: say why not
                    from vcl import ParameterError

                    raise ParameterError("estimator", f"estimator 'none' needs the plant "
                                         f"state, which {plant.name} neither measures nor "
                                         "outputs: choose the standard or the incremental "
                                         "estimator")
                # The default row (or the row of the plant left behind) on a plant whose
                # state is unknown: the same variant with the standard estimator, said.
                self.params = type(self).convert_params(
                    self.params, {"estimator": ESTIMATORS.index("standard")})[0]
                self._built_notes.append(
                    f"Row {v.row}'s estimator 'none' needs the plant state, which "
                    f"{plant.name} neither measures nor outputs: the MPC runs row "
                    f"{int(self.params['row'])}, the same variant with the standard estimator.")

    def __copy__(self) -> MPC:
        """A copy (a snapshot's, a lecture fork's) gets its own QP at its next sample: daqp's
        workspace is state that two loops sampling at once must not share."""
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        if "_qp" in new.__dict__:
            new._qp = new._qp_key = new._qp_ready = None
            new._seen = None  # refreshed (and a QP built) at the next sample
        return new

    def _state_known(self, plant) -> bool:
        return bool(plant.measurable_state) or self._x_from_y is not None

    def sample_time(self, p):
        return float(p["Ts"])

    def plant_changed(self, plant) -> None:
        self._model_stale = True  # re-linearised at the next sample, where the plant is then

    # ------------------------------------------------------------------ pieces
    def _state(self, sig: Signals) -> np.ndarray | None:
        if sig.x is not None:
            return np.asarray(sig.x, dtype=float)
        if self._x_from_y is not None and sig.outputs is not None:
            return np.asarray(sig.outputs, dtype=float)[self._x_from_y]
        return None

    def _all_inputs(self, u_mv: np.ndarray) -> np.ndarray:
        u = np.asarray(self.plant.u0(), dtype=float).copy()
        u[self.mv_idx] = u_mv
        return u

    def _relinearise(self, sig: Signals, u_mv: np.ndarray) -> None:
        plant = self.plant
        x = self._state(sig)
        if x is None:
            x = np.asarray(plant.x0(), dtype=float)
        nd = len(plant.disturbances)
        d = np.zeros(nd)
        if sig.d is not None and len(sig.d):
            measured = [i for i, v in enumerate(plant.disturbances) if v.measured]
            d[measured] = sig.d
        self._set_model(plant_model(plant, x, self._all_inputs(u_mv), d,
                                    self.sample_time(self.params), self.mv_idx, self.cv_idx))

    def _set_model(self, model) -> None:
        """Adopt the plant's model, with a delay line for the plant's dead time in front."""
        plant = self.plant
        self._nx = model.sizes[0]
        self._nd = delay_samples(float(plant.dead_time(plant.params)),
                                 self.sample_time(self.params))
        self._model = with_input_delay(model, self._nd)
        self._x_zero = np.zeros(self._model.sizes[0])
        self._model_stale = False
        self._law_key = None

    def _augment(self, x: np.ndarray, line: np.ndarray) -> np.ndarray:
        """The plant state and the inputs on their way through the dead time (newest first)."""
        return np.concatenate((x, line)) if self._nd else x

    def _weights(self) -> Weights:
        """The weights of the variables divided by the spans of their declared ranges."""
        p, st = self.params, self.structure
        ys = np.array([self._span(self.plant.outputs, c) for c in st.cvs]) ** -2
        us = np.array([self._span(self.plant.inputs, m) for m in st.mvs]) ** -2
        if not p["scaled"]:
            ys, us = np.ones_like(ys), np.ones_like(us)
        return Weights.of(ys * [p[f"Q_{c}"] for c in st.cvs], us * [p[f"R_{m}"] for m in st.mvs],
                          ys * [p[f"S_{c}"] for c in st.cvs], ys * [p[f"W_{c}"] for c in st.cvs])

    @staticmethod
    def _span(variables, name: str) -> float:
        v = next(v for v in variables if v.name == name)
        span = float(v.range[1] - v.range[0])
        return span if math.isfinite(span) and span > 0 else 1.0

    def law(self) -> Law:
        """The law of the present parameters and model (rebuilt when a weight or a gain
        changed: live, some milliseconds)."""
        p = self.params
        keys = [k for k in p if k[:2] in ("Q_", "R_", "S_", "W_")] + ["lx", "ld", "lp",
                                                                          "scaled"]
        key = tuple(p[k] for k in keys)
        if self._law is None or key != self._law_key:
            C = self._model.C
            Cp = np.linalg.pinv(C)
            self._law = Law(self._model, self.variant_of(p), int(p["Np"]), int(p["Nc"]),
                            self._weights(), Lx=p["lx"] * Cp, Ld=p["ld"] * Cp,
                            Lp=p["lp"] * np.eye(C.shape[0]),
                            estimator_form=("code", "printed")[int(p["estimator_form"])])
            self._law_key = key
            self._qp_key = None
        return self._law

    def bounds(self) -> Bounds:
        p, st = self.params, self.structure

        def lim(v: float) -> float:
            return math.copysign(math.inf, v) if abs(v) >= NONE else v

        # The actuator's own range (`vcl.Variable.limits`: the CSTR's valve, its coolant) bounds
        # every planned move too: the engine saturates the MV there whatever the law asks, so a
        # plan beyond it would predict moves the plant never gets. umin/umax can only narrow it.
        act = np.array(self.actuator_limits(), dtype=float).reshape(-1, 2)
        return Bounds(np.maximum([lim(p[f"umin_{m}"]) for m in st.mvs], act[:, 0]),
                      np.minimum([lim(p[f"umax_{m}"]) for m in st.mvs], act[:, 1]),
                      np.array([lim(p[f"dumax_{m}"]) for m in st.mvs]),
                      np.array([lim(p[f"ymin_{c}"]) for c in st.cvs]),
                      np.array([lim(p[f"ymax_{c}"]) for c in st.cvs]), rho=float(p["rho"]))

    def _qp_for(self, law: Law, b: Bounds) -> QP:
        key = (b.kinds, int(self.params["solver"]))
        if self._qp is None or self._qp_key != key:
            self._qp = QP(law, b, SOLVER_NAMES[key[1]], tuple(self.structure.mvs),
                          tuple(self.structure.cvs), fast=self._fast)
            self._qp_key = key
        return self._qp

    # ------------------------------------------------------------------ sampling
    def _refresh(self) -> None:
        """Law, fast step, bounds and QP of the present parameters (after any change: the
        engine gives a changed controller a new params dict, so identity tells)."""
        law = self.law()
        if self._fast is None or self._fast_law is not law:
            self._fast, self._fast_law = fast_step(law), law
        self._bounds = b = self.bounds()
        self._bounded = b.any
        self._packed = QP.pack(b)
        self._qp_ready = self._qp_for(law, b) if b.any else None
        # Bounds on the inputs only (the plant's actuator range, the common case): a sample
        # whose unconstrained moves over the horizon, U = K T v, lie inside them needs no QP.
        # [-U; U] <= [-u_min; u_max] is then one product and one comparison.
        self._box = None
        if b.any and not any(b.kinds):
            KTv = law.K @ self._fast.T
            self._box = (np.vstack([-KTv, KTv]), np.concatenate(
                [-np.tile(b.u_min, law.Nc), np.tile(b.u_max, law.Nc)]), KTv.shape[0])
        self._seen = self.params

    def reset(self, sig: Signals) -> None:
        u = np.asarray(sig.u, dtype=float)
        self._relinearise(sig, u)
        self._refresh()
        x = self._state(sig)
        if x is None:
            x = np.asarray(self.plant.x0(), dtype=float)
        law = self._law
        # The line holds the MVs taken over, as if held for the whole dead time.
        x = self._augment(x, np.tile(u, self._nd))
        self._m = self._fast.pack(law.memory(x, u, np.asarray(sig.y, dtype=float)))
        self._first = True
        self._notes = []
        self._k = 0
        self._last = None

    def step(self, sig: Signals) -> np.ndarray:
        if self._m is None:
            self.reset(sig)
        if self.params is not self._seen or self._model_stale:
            if self._model_stale:
                self._relinearise(sig, np.asarray(sig.u, dtype=float))
            m_old = self._fast.unpack(self._m, self._law.memory(*self._zeros()))
            self._refresh()
            if m_old.x.size != self._model.sizes[0]:
                m_old = self._resized(m_old)  # the dead time moved by whole samples
            self._m = self._fast.pack(m_old)  # the memory is in absolute units: it carries over
        F, law = self._fast, self._law
        Np = law.Np
        preview = np.asarray(sig.preview, dtype=float)
        if preview.shape[0] < Np + 1:  # a shorter preview: hold its last row
            preview = np.vstack([preview, np.tile(preview[-1], (Np + 1 - preview.shape[0], 1))])
        x = sig.x if sig.x is not None else (
            np.asarray(sig.outputs)[self._x_from_y] if self._x_from_y is not None else None)
        if x is None:
            x = self._x_zero
        elif self._nd:
            # The line: the MVs sent in the last nd samples, newest first (the memory's u(k-1),
            # then its line moved down by one).
            nx, nu = self._nx, len(self.mv_idx)
            x = np.concatenate((x, self._m[F.u1], self._m[nx:nx + (self._nd - 1) * nu]))
        v = np.concatenate((self._m, sig.y, preview[:Np + 1].ravel(), x, _ONE))
        self._k += 1
        if self._first:
            # Take-over: hold the MVs for one sample and record it (the incremental forms need
            # the previous sample), so the first output is the one taken over from.
            u = np.asarray(sig.u, dtype=float)
            self._first = False
            self._notes = []
            U = None
        elif not self._bounded:
            u = F.KT @ v
            U = None
            if self._notes:
                self._notes = []
        elif self._box is not None and bool(
                ((s := self._box[0] @ v) <= self._box[1]).all()):  # a NaN is not inside
            U = s[self._box[2]:]
            u = U[:len(self.mv_idx)]
            if self._notes:
                self._notes = []
        else:
            sol = self._qp_ready.solve_v(v, self._bounds, self._packed)
            if sol.ok:
                U = sol.U
                if sol.active:
                    self._notes = [f"t = {sig.t:.4g}: " + "; ".join(sol.active) + "."]
                elif self._notes:
                    self._notes = []
            else:
                U = np.tile(self._m[F.u1], law.Nc)
                self._notes = [f"t = {sig.t:.4g} (sample {self._k}): the QP could not be "
                               f"solved ({sol.status}); the last feasible move is held."]
            u = U[:len(self.mv_idx)]
        self._last = (v, U, u, sig.t, F, law)
        self._m = F.N @ v + F.Nu @ u
        return u

    def _resized(self, mem: Memory) -> Memory:
        """The memory for a model whose delay line changed length: the plant's part kept, the
        line's inputs those held (u(k-1)), its disturbance estimates 0."""
        nx, nu, nd = self._nx, len(self.mv_idx), self._nd
        line = np.tile(mem.u1, nd)
        for f in ("x", "x1"):
            setattr(mem, f, np.concatenate((getattr(mem, f)[:nx], line)))
        mem.d = np.concatenate((mem.d[:nx], np.zeros(nd * nu)))
        return mem

    def _zeros(self):
        n, nu, ny = self._law.model.sizes
        return np.zeros(n), np.zeros(nu), np.zeros(ny)

    # ------------------------------------------------------------------ what it thinks
    @property
    def mem(self) -> Memory | None:
        """The law's memory after the last sample (a copy, for inspection)."""
        if self._m is None:
            return None
        return self._fast.unpack(self._m, self._law.memory(*self._zeros()))

    @property
    def prediction(self) -> np.ndarray | None:
        """Predicted CVs y(k+1..k+Np) of the latest sample, (Np, CVs)."""
        if self._last is None:
            return None
        v, U, _, _, F, law = self._last  # one tuple: a sample in a worker replaces it whole
        th = F.T @ v
        U = law.K @ th if U is None else U
        return (law.Phi @ U + law.Gy @ th).reshape(law.Np, -1)

    def predicted(self) -> Prediction | None:
        """The latest sample's predicted CVs, from the measured y(k) at its time on, and its
        moves, held from one sample to the next up to the horizon (`Controller.predicted`)."""
        last = self._last
        if last is None:
            return None
        v, U, _, t0, F, law = last
        th = F.T @ v
        U = law.K @ th if U is None else U
        nu, Np, Nc = len(self.mv_idx), law.Np, law.Nc
        ts = float(self.sample_time(self.params))
        Y = (law.Phi @ U + law.Gy @ th).reshape(Np, -1)
        y0 = v[F.nm:F.nm + Y.shape[1]]  # y(k) as the sample measured it
        t_cv = [t0 + j * ts for j in range(Np + 1)]
        series = {cv: (t_cv, [float(y0[i]), *Y[:, i].tolist()])
                  for i, cv in enumerate(self.structure.cvs)}
        moves = U.reshape(Nc, nu)
        t_mv = [t0 + (j + h) * ts for j in range(Np) for h in (0, 1)]
        for i, mv in enumerate(self.structure.mvs):
            series[mv] = (t_mv, [float(moves[min(j, Nc - 1), i]) for j in range(Np)
                                 for _ in (0, 1)])
        return Prediction(float(t0), self._k, series)

    @property
    def estimates(self) -> tuple[np.ndarray, np.ndarray] | None:
        """d̂ and p̂ of the latest sample."""
        mem = self.mem
        return None if mem is None else (mem.d, mem.p)

    def recorded_values(self) -> list[float]:
        """d̂ then p̂ of the latest sample, as `recorded` declares them (NaN where the variant
        has none of that size)."""
        est = self.estimates
        nx = len(self.recorded) - len(self.structure.cvs)
        out = [float("nan")] * len(self.recorded)
        if est is not None:
            d, p = (np.asarray(a, dtype=float).ravel() for a in est)
            if d.size >= nx:  # the plant's states (a delay line's entries follow)
                out[:nx] = d[:nx].tolist()
            if p.size == len(self.structure.cvs):
                out[nx:] = p.tolist()
        return out

    def notes(self) -> list[str]:
        out = [*super().notes(), *self._built_notes, *self._notes]
        if self._bounded:
            out.append("The Analysis tab shows the unconstrained law: while a bound is active "
                       "the real loop differs from it.")
        return out

    # ------------------------------------------------------------------ analysis
    def linear_model(self, p, dt):
        """The unconstrained law as a discrete ``control.StateSpace`` (sample time Ts) from
        ``[r (CVs); outputs (all)]`` to the MVs, the set points held over the horizon, in
        deviations from the point the model was made at; None when the law reads a state that
        the outputs do not give."""
        import control

        v = self.variant_of(self.params)
        if v.estimator == "none" and self._x_from_y is None:
            return None
        if self._fast is None or self.params is not self._seen:
            if self._model is None or self._model_stale:
                plant = self.plant
                self._set_model(plant_model(
                    plant, plant.x0(), plant.u0(), np.zeros(len(plant.disturbances)),
                    self.sample_time(self.params), self.mv_idx, self.cv_idx))
            self._refresh()
        if v.estimator == "none" and self._nd:
            return None  # the law reads its own past moves (the delay line): not from outputs
        F, law = self._fast, self._law
        nm, Np = F.nm, law.Np
        ncv, ny = len(self.cv_idx), len(self.plant.outputs)
        n = self._nx
        nw = ncv + ny
        # v = [m; y_cv; r(k); r(k+1..k+Np); x; 1] = Em m + Ew w with w = [r; outputs].
        Ew = np.zeros((F.T.shape[1], nw))
        k = nm
        Ew[k + np.arange(ncv), ncv + np.asarray(self.cv_idx)] = 1.0
        k += ncv
        for _ in range(Np + 1):
            Ew[k + np.arange(ncv), np.arange(ncv)] = 1.0
            k += ncv
        if self._x_from_y is not None:
            Ew[k + np.arange(n), ncv + np.asarray(self._x_from_y)] = 1.0
        Km, Kw = F.KT[:, :nm], F.KT @ Ew
        A = F.N[:, :nm] + F.Nu @ Km
        B = F.N @ Ew + F.Nu @ Kw
        return control.ss(A, B, Km, Kw, self.sample_time(self.params))
