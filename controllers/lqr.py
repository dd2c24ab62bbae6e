"""LQR state feedback with integral action: one multivariable law for every MV and CV."""

from __future__ import annotations

import casadi as ca
import control
import numpy as np

from vcl import Controller, Parameter, Signals, register_controller
from vcl.model import require_ordered

DOC = r"""
## LQR with integral action

A multivariable controller: every manipulated variable is computed from the whole plant state
and the integrals of every controlled variable's error,

$$u = \bar u - K_x (x - x_0) - K_z z, \qquad \dot z = r - y_{cv},$$

where $x_0$ is the state at the moment the loop was closed and $\bar u$ (the **bias**) the MVs
applied then, so closing the loop is bumpless. The gain $[K_x\ K_z]$ minimises

$$J = \int_0^\infty \left(q_x\,\lVert x - x_0 \rVert^2 + \sum_i q_i z_i^2
+ \sum_j r_j (u_j - \bar u_j)^2\right) dt$$

for the plant's linear model (its own, or its linearisation at the initial state with the MVs
at 0) augmented with
the integrators, by the continuous algebraic Riccati equation (python-control's `lqr`). The
integrators remove any steady-state error of the CVs (as many CVs as MVs at most).

- **q_x** weights the state, **q_⟨cv⟩** the integral of each CV's error (fast tracking),
  **r_⟨mv⟩** each MV's effort (gentle action). There is one of each per CV and per MV of the
  present structure: they follow the plant.
- A weight change rebuilds the controller (the Riccati equation is solved again, off the event
  loop, in some milliseconds); the loop stays closed and the MV continuous.
- The state comes from the plant's outputs when every state is one of them (the two tanks), or
  from the plant directly when it declares its state measurable.

The outputs are clipped to [u_min, u_max] within the actuators' limits; while any output is
clipped the integrators hold (conditional integration), so the loop recovers without first
unwinding.
"""


@register_controller
class LQR(Controller):
    name = "lqr"
    title = "LQR with integral action"
    summary = "Multivariable state feedback and error integrals; weights per CV and MV."
    decentralised = False
    follows_plant = True  # the gain is solved from the plant's model
    parameters = (
        Parameter("q_x", "q_x", "", 1.0, 1e-6, 1e6, "Weight of the state deviation",
                  live=False, log=True),
        Parameter("u_min", "u_min", "", -1e6, -1e6, 1e6, "Lower output limit (every MV)"),
        Parameter("u_max", "u_max", "", 1e6, -1e6, 1e6, "Upper output limit (every MV)"),
    )
    doc = DOC

    def build(self, plant) -> None:
        st = self.structure
        # One weight per CV and per MV: the controller's parameters follow the structure.
        self.parameters = (
            *type(self).parameters,
            *(Parameter(f"q_{cv}", f"q_{cv}", "", 10.0, 1e-6, 1e6,
                        f"Weight of the integral of {cv}'s error", live=False, log=True)
              for cv in st.cvs),
            *(Parameter(f"r_{mv}", f"r_{mv}", "", 1.0, 1e-6, 1e6,
                        f"Weight of {mv}'s effort", live=False, log=True)
              for mv in st.mvs),
        )
        states = [v.name for v in plant.states]
        outputs = [v.name for v in plant.outputs]
        if not plant.measurable_state and not set(states) <= set(outputs):
            raise ValueError(f"LQR needs the plant state: {plant.name} neither measures it "
                             "nor has every state among its outputs")
        self._x_from_y = None if plant.measurable_state else [outputs.index(s) for s in states]
        self.nx = len(st.cvs) + len(states)  # integrals z, then the state x0 at take-over
        self._gains = None

    def __init__(self, params=None, plant=None, structure=None, *, carry=False):
        super().__init__(params, plant, structure, carry=carry)
        if plant is not None:
            self.gains()  # a plant or structure with no LQR gain is refused here, not later

    def _model(self) -> tuple[np.ndarray, ...]:
        """A, B (the structure's MVs), C (its CVs) of the plant's linear model."""
        plant = self.plant
        sys = plant.linear_model(plant.params)
        if sys is None:
            from vcl.analysis.linearise import linearise

            x0 = np.asarray(plant.x0(), dtype=float)
            sys, _ = linearise(plant, x0, np.zeros(len(plant.inputs)),
                               np.zeros(len(plant.disturbances)), 0.0)
        mvs = [v.name for v in plant.inputs]
        outs = [v.name for v in plant.outputs]
        A = np.asarray(sys.A, dtype=float)
        B = np.asarray(sys.B, dtype=float)[:, [mvs.index(m) for m in self.structure.mvs]]
        C = np.asarray(sys.C, dtype=float)[[outs.index(c) for c in self.structure.cvs], :]
        return A, B, C

    def gains(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Kx, Kz)`` of the present weights (solved once per build: a weight change
        rebuilds the controller)."""
        if self._gains is None:
            p = self.params
            A, B, C = self._model()
            n, ncv, nmv = A.shape[0], C.shape[0], B.shape[1]
            Aa = np.block([[A, np.zeros((n, ncv))], [-C, np.zeros((ncv, ncv))]])
            Ba = np.vstack([B, np.zeros((ncv, nmv))])
            Q = np.diag([p["q_x"]] * n + [p[f"q_{cv}"] for cv in self.structure.cvs])
            R = np.diag([p[f"r_{mv}"] for mv in self.structure.mvs])
            try:
                K, _, _ = control.lqr(Aa, Ba, Q, R)
            except Exception as exc:  # noqa: BLE001 - python-control's reasons vary
                raise ValueError(f"no LQR gain for this plant and structure ({exc}); are the "
                                 "CVs controllable from these MVs?") from None
            K = np.asarray(K, dtype=float)
            worst = float(np.max(np.linalg.eigvals(Aa - Ba @ K).real))
            if not np.all(np.isfinite(K)) or worst >= 0:
                # A Riccati solver may return a gain for a system it cannot stabilise (no MV
                # reaches an unstable mode): refuse it rather than run an unstable loop.
                raise ValueError("no LQR gain stabilises this plant with these MVs (a closed-"
                                 f"loop pole at Re s = {worst:.3g}); are the CVs controllable "
                                 "from these MVs?")
            self._gains = (K[:, :n], K[:, n:])
        return self._gains

    @classmethod
    def check_params(cls, params):
        require_ordered(params, "u_min", "u_max")

    # -- the law ---------------------------------------------------------------------------
    def _state(self, sig: Signals):
        if self._x_from_y is None:
            return sig.x
        return [sig.outputs[i] for i in self._x_from_y]

    def _raw(self, xc, sig, p):
        Kx, Kz = self.gains()
        ncv = len(self.structure.cvs)
        x = self._state(sig)
        dx = [x[i] - xc[ncv + i] for i in range(Kx.shape[1])]
        out = []
        for j in range(Kx.shape[0]):
            u = sig.bias[j]
            u -= sum(float(Kx[j, i]) * dx[i] for i in range(Kx.shape[1]))
            u -= sum(float(Kz[j, i]) * xc[i] for i in range(ncv))
            out.append(u)
        return out

    def output(self, xc, sig, p, dt):
        return [ca.fmin(ca.fmax(u, lo), hi) for u, (lo, hi) in
                zip(self._raw(xc, sig, p), self._limits(p), strict=True)]

    def _limits(self, p):
        """u_min/u_max within each MV's actuator limits."""
        return [self.output_limits(p, j) for j in range(self.n_loops)]

    def deriv(self, xc, sig, p, dt):
        raw = self._raw(xc, sig, p)
        out = [ca.logic_or(u > hi, u < lo) for u, (lo, hi) in
               zip(raw, self._limits(p), strict=True)]
        clipped = ca.logic_or(*out) if len(out) > 1 else out[0]
        dz = [ca.if_else(clipped, 0, sig.r[i] - sig.y[i])
              for i in range(len(self.structure.cvs))]
        return dz + [0] * (self.nx - len(dz))  # x0 is held

    def initial_state(self, sig: Signals, p, dt):
        x = np.asarray(self._state(sig), dtype=float)
        xc = np.concatenate([np.zeros(len(self.structure.cvs)), x])
        lims = np.array(self._limits(p), dtype=float).reshape(-1, 2)
        return xc, np.clip(np.asarray(sig.u, dtype=float), lims[:, 0], lims[:, 1])

    def linear_model(self, p, dt):
        """``[r; outputs] -> u`` without the limits, in deviation from the take-over point."""
        if self._x_from_y is None:
            return None  # the law reads the state, which the outputs do not give
        Kx, Kz = self.gains()
        ncv, ny = len(self.structure.cvs), len(self.plant.outputs)
        outs = [v.name for v in self.plant.outputs]
        Sy = np.zeros((ncv, ny))  # y_cv = Sy y
        for i, cv in enumerate(self.structure.cvs):
            Sy[i, outs.index(cv)] = 1.0
        Sx = np.zeros((Kx.shape[1], ny))  # x = Sx y
        for i, j in enumerate(self._x_from_y):
            Sx[i, j] = 1.0
        A = np.zeros((ncv, ncv))
        B = np.hstack([np.eye(ncv), -Sy])
        C = -Kz
        D = np.hstack([np.zeros((Kx.shape[0], ncv)), -Kx @ Sx])
        return control.ss(A, B, C, D)
