"""The MPC's model of a plant: a discrete affine model at the MPC's sample time.

A plant that is itself discrete (``Plant.sample_time`` > 0, `plants/linear.py` with ``Ts``)
gives its matrices, resampled to a multiple of its sample time. Any other plant is linearised
at the present operating point (its own ``linear_model`` or CasADi's exact Jacobians, through
`vcl.analysis.linearise`) and discretised by zero-order hold with the affine term, so that the
model is exact at that point in absolute units, not only in deviations:

    dx/dt ≈ f(x0, u0, d0) + Ac (x - x0) + Bc (u - u0)
    x(k+1) = Ad x(k) + Bd u(k) + c,    y = C x + e

A plant with an input dead time θ (`Plant.dead_time`, every MV delayed) gets a delay line of
``round(θ / Ts)`` samples in front of it (`with_input_delay`), so that the MPC predicts the
delay instead of ignoring it.
"""

from __future__ import annotations

from collections import OrderedDict

import casadi as ca
import numpy as np
from scipy.linalg import expm

from vcl.analysis.linearise import linearise

from .core import Model

__all__ = ["plant_model", "with_input_delay", "delay_samples"]

_FH: OrderedDict[tuple, ca.Function] = OrderedDict()


def _fh(plant) -> ca.Function:
    """``(t, x, u, d, p) -> (f, h)`` of ``plant``, compiled once per plant structure."""
    key = (type(plant), plant.structure_key())
    fn = _FH.get(key)
    if fn is None:
        nx, nu, nd = len(plant.states), len(plant.inputs), len(plant.disturbances)
        t = ca.SX.sym("t")
        x, u, d = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("d", nd)
        p = plant.symbols()
        f, h = plant.f(t, x, u, d, p), plant.h(t, x, u, d, p)
        f = ca.vertcat(*f) if isinstance(f, list | tuple) else f
        h = ca.vertcat(*h) if isinstance(h, list | tuple) else h
        pv = ca.vertcat(*p.values()) if p else ca.SX(0, 1)
        fn = _FH[key] = ca.Function("fh", [t, x, u, d, pv], [f, h])
        if len(_FH) > 32:
            _FH.popitem(last=False)
    return fn


def plant_model(plant, x: np.ndarray, u: np.ndarray, d: np.ndarray, Ts: float,
                mv_idx: list[int], cv_idx: list[int]) -> Model:
    """The discrete model from the structure's MVs to its CVs at ``(x, u, d)`` (all the plant's
    inputs in ``u``; the other MVs and the disturbances are held at their present values)."""
    x, u, d = (np.asarray(v, dtype=float).ravel() for v in (x, u, d))
    mv_idx, cv_idx = list(mv_idx), list(cv_idx)
    discrete = getattr(plant, "discrete_model", None)
    if discrete is not None and discrete() is not None:
        return _from_discrete(plant, discrete(), x, u, d, Ts, mv_idx, cv_idx)
    sys, _ = linearise(plant, x, u, d)
    nu = len(plant.inputs)
    Ac = np.asarray(sys.A, dtype=float)
    Bc = np.asarray(sys.B, dtype=float)[:, :nu]
    C = np.asarray(sys.C, dtype=float)
    D = np.asarray(sys.D, dtype=float)[:, :nu]
    if np.any(np.abs(D[np.ix_(cv_idx, mv_idx)]) > 1e-12):
        raise ValueError("the MPC needs CVs that the MVs move only through the state (D = 0)")
    f0, h0 = (np.asarray(v, dtype=float).ravel()
              for v in _fh(plant)(0.0, x, u, d, plant.param_vector()))
    n, m = Ac.shape[0], len(mv_idx)
    Bm = Bc[:, mv_idx]
    um = u[mv_idx]
    g = f0 - Ac @ x - Bm @ um  # dx/dt = Ac x + Bm u_mv + g near the point
    M = np.zeros((n + m + 1, n + m + 1))
    M[:n, :n] = Ac
    M[:n, n:n + m] = Bm
    M[:n, -1] = g
    E = expm(M * Ts)
    Cm = C[cv_idx]
    return Model(E[:n, :n], E[:n, n:n + m], Cm, c=E[:n, -1], e=h0[cv_idx] - Cm @ x, u_ref=um)


def _from_discrete(plant, mats, x, u, d, Ts, mv_idx, cv_idx) -> Model:
    """``x(k+1) = A x + B u + Bd d``, ``y = C x + D u + p`` sampled at ``plant.sample_time``,
    taken ``Ts / Ts_plant`` samples at a time (inputs held)."""
    A, B, C, D, Bd, p = mats
    ts_p = float(plant.sample_time())
    k = int(round(Ts / ts_p))
    if k < 1 or abs(k * ts_p - Ts) > 1e-9 * max(1.0, Ts):
        raise ValueError(f"the MPC's sample time ({Ts:g}) must be a multiple of the plant's "
                         f"({ts_p:g})")
    if np.any(np.abs(np.asarray(D)[np.ix_(cv_idx, mv_idx)]) > 1e-12):
        raise ValueError("the MPC needs CVs that the MVs move only through the state (D = 0)")
    n = A.shape[0]
    others = [i for i in range(B.shape[1]) if i not in mv_idx]
    Bd = np.asarray(Bd, dtype=float).reshape(n, -1)
    # Held inputs, and the disturbances the model knows (Bd's columns: the first ones).
    g = B[:, others] @ u[others] + Bd @ d[:Bd.shape[1]]
    Ak, Bk, ck = np.eye(n), np.zeros((n, len(mv_idx))), np.zeros(n)
    for _ in range(k):
        Ak, Bk, ck = A @ Ak, A @ Bk + B[:, mv_idx], A @ ck + g
    Cm = C[cv_idx]
    e = (D[cv_idx][:, others] @ u[others] if others else 0) + np.asarray(p)[cv_idx]
    return Model(Ak, Bk, Cm, c=ck, e=e, u_ref=u[mv_idx])


def delay_samples(theta: float, Ts: float) -> int:
    """The dead time ``theta`` in whole samples of ``Ts`` (rounded; 0: none)."""
    return int(round(theta / Ts)) if theta > 0 and Ts > 0 else 0


def with_input_delay(model: Model, d: int) -> Model:
    """``model`` with its inputs delayed by ``d`` samples: the state ``[x; u(k-1); ...;
    u(k-d)]``, and

        x(k+1) = A x(k) + B u(k-d) + c,    u(k-i+1) moves down the line,    y = C x + e

    (``d = 0``: the model itself)."""
    if d <= 0:
        return model
    n, m, _ = model.sizes
    N = n + d * m
    A = np.zeros((N, N))
    A[:n, :n] = model.A
    A[:n, n + (d - 1) * m:] = model.B  # the oldest input, u(k-d), acts on the plant
    for i in range(1, d):
        A[n + i * m:n + (i + 1) * m, n + (i - 1) * m:n + i * m] = np.eye(m)
    B = np.zeros((N, m))
    B[n:n + m] = np.eye(m)
    C = np.hstack([model.C, np.zeros((model.C.shape[0], d * m))])
    return Model(A, B, C, c=np.concatenate([model.c, np.zeros(d * m)]), e=model.e,
                 u_ref=model.u_ref)
