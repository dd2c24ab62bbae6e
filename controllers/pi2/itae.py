"""ITAE of the ramp response of a PI²-controlled FOPDT loop, and its minimisation (seed 3.2, B.1).

The loop is simulated in scaled time sigma = t/tau with the nondimensional parameters of
Table 3-1 (K·Kc, tau/tau_i or tau·K·Ki1, tau²·K·Ki2): the scaled error of a unit ramp depends on
theta/tau only, and ITAE = tau³ · ITAE_scaled. That is what lets one compiled simulation serve
every K and tau, and what makes a tuning take well under a second.

The simulation is a fixed-step RK4 whose step divides the dead time exactly (theta = m·h), so
the delayed input at the stage times is read from a buffer of past controller outputs: the two
step ends exactly, the midpoint by cubic interpolation. The buffer lives in the state of a
CasADi ``mapaccum``, so one evaluation of the ITAE is one call into CasADi's virtual machine.
The 1 ms real-time engine is not used here: a horizon of 15·max(tau, theta) would take it
hundreds of thousands of steps per evaluation.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np
from scipy.optimize import minimize

from .correlations import correlation

__all__ = ["RampITAE", "to_scaled", "from_scaled", "itae", "optimise", "Optimum", "PENALTY"]

#: Added to the ITAE when the ramp is not followed at the end of the horizon (B.1 uses 1e20).
PENALTY = 1e20
#: Cost of a run that blows up (B.1's "Simulation Error" value).
FAILED = 1e100
#: Final-error test of B.1: mean |e|/r over the last 1 % of the horizon must stay below this.
TAIL_TOLERANCE = 0.01

NAMES = {1: ("Kc", "Ki1", "Ki2"), 2: ("Kc", "tau_i1", "tau_i2"), 3: ("Kc", "tau_i1"),
         4: ("Kc", "tau_b1", "tau_b2"), 0: ("Kc", "tau_i1")}


def horizon(ratio: float, span: float = 15.0) -> float:
    """tf/tau = 15·max(1, theta/tau), (3-6)."""
    return span * max(1.0, ratio)


def to_scaled(scheme: int, K: float, tau: float, params: dict[str, float]) -> np.ndarray:
    """Controller parameters (the PI² names) to the nondimensional vector of Table 3-1."""
    Kc = params["Kc"]
    if scheme == 1:
        return np.array([K * Kc, tau * K * params["Ki1"], tau * tau * K * params["Ki2"]])
    if scheme == 3 or scheme == 0:
        return np.array([K * Kc, tau / params["tau_i1"]])
    if scheme == 4:  # Belanger-Luyben: tau/tau'_1 and tau²/tau'_2
        return np.array([K * Kc, tau / params["tau_b1"], tau * tau / params["tau_b2"]])
    return np.array([K * Kc, tau / params["tau_i1"], tau / params["tau_i2"]])


def from_scaled(scheme: int, K: float, tau: float, x: np.ndarray) -> dict[str, float]:
    """Inverse of `to_scaled`; scheme 3 returns tau_i2 = tau_i1 as the controller wants."""
    x = [float(v) for v in x]
    if scheme == 1:
        return {"Kc": x[0] / K, "Ki1": x[1] / (tau * K), "Ki2": x[2] / (tau * tau * K)}
    if scheme in (0, 3):
        out = {"Kc": x[0] / K, "tau_i1": tau / x[1]}
        if scheme == 3:
            out["tau_i2"] = out["tau_i1"]
        return out
    if scheme == 4:
        return {"Kc": x[0] / K, "tau_b1": tau / x[1], "tau_b2": tau * tau / x[2]}
    return {"Kc": x[0] / K, "tau_i1": tau / x[1], "tau_i2": tau / x[2]}


def _law(scheme: int, p: ca.SX, x1: ca.SX, x2: ca.SX, e: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Scaled controller output and state derivatives (scheme 0 is a plain PI)."""
    if scheme in (2, 3):
        a1 = p[1]
        a2 = p[2] if scheme == 2 else p[1]
        v = p[0] * (e + a1 * x1)  # first PI stage
        return v + a2 * x2, e, v  # second PI stage integrates the first one's output
    if scheme == 0:
        return p[0] * (e + p[1] * x1), e, ca.SX(0)
    if scheme == 1:
        return p[0] * e + p[1] * x1 + p[2] * x2, e, x1
    return p[0] * (e + p[1] * x1 + p[2] * x2), e, x1  # Belanger-Luyben


@lru_cache(maxsize=256)
def _program(scheme: int, m: int, h: float, n: int) -> ca.Function:
    nb = m + 2  # u_{k-m-1} .. u_k
    npar = len(NAMES[scheme])
    z = ca.SX.sym("z", 4 + nb)
    tk = ca.SX.sym("t")
    p = ca.SX.sym("p", npar)

    def rhs(s: ca.SX, ud: ca.SX, t: ca.SX) -> ca.SX:
        e = t - s[0]
        _, d1, d2 = _law(scheme, p, s[1], s[2], e)
        return ca.vertcat(-s[0] + ud, d1, d2, t * ca.fabs(e))

    buf = z[4:]
    s = z[:4]
    u_mid = (-buf[0] + 9 * buf[1] + 9 * buf[2] - buf[3]) / 16  # cubic at the half step
    k1 = rhs(s, buf[1], tk)
    k2 = rhs(s + h / 2 * k1, u_mid, tk + h / 2)
    k3 = rhs(s + h / 2 * k2, u_mid, tk + h / 2)
    k4 = rhs(s + h * k3, buf[2], tk + h)
    sn = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    e_next = tk + h - sn[0]
    u_next, _, _ = _law(scheme, p, sn[1], sn[2], e_next)
    step = ca.Function("step", [z, tk, p], [ca.vertcat(sn, buf[1:], u_next), e_next])
    run = step.mapaccum("ramp", n, [0], [0])
    # Return only the final ITAE and the errors: copying the whole state trajectory (the buffer
    # included) back to numpy would cost more than the simulation itself.
    Z, T, P = ca.MX.sym("z", 4 + nb), ca.MX.sym("t", 1, n), ca.MX.sym("p", npar)
    zs, es = run(Z, T, P)
    return ca.Function("ramp_itae", [Z, T, P], [zs[3, n - 1], es])


@dataclass
class RampITAE:
    """The scaled ITAE of a unit ramp for one scheme and one theta/tau.

    Parameters
    ----------
    scheme
        1, 2, 3 (Table 3-1), 4 (Belanger-Luyben) or 0 (a PI controller, for comparison).
    ratio
        theta/tau (> 0).
    span
        The horizon is span·max(tau, theta) (15 in the seed).
    steps
        RK4 steps over the horizon; the step is adjusted so that theta is a whole number of
        them (at least 2, for the cubic midpoint).
    """

    scheme: int
    ratio: float
    steps: int = 2000
    span: float = 15.0  # tf = span·max(tau, theta); 15 in the seed (3-6)
    h: float = field(init=False)
    m: int = field(init=False)
    n: int = field(init=False)

    def __post_init__(self) -> None:
        if not self.ratio > 0:
            raise ValueError("theta/tau must be positive")
        tf = horizon(self.ratio, self.span)
        self.m = max(2, round(self.ratio / (tf / self.steps)))
        self.h = self.ratio / self.m
        self.n = math.ceil(tf / self.h - 1e-9)
        self._fn = _program(self.scheme, self.m, self.h, self.n)
        self._t = np.arange(self.n) * self.h
        self._z0 = np.zeros(4 + self.m + 2)
        self._tail = max(5, self.n // 100)

    def error(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Scaled times (step ends) and errors of the ramp response."""
        _, e = self._fn(self._z0, self._t, np.asarray(x, dtype=float))
        return self._t + self.h, np.asarray(e).ravel()

    def evaluate(self, x: np.ndarray) -> tuple[float, float]:
        """(scaled ITAE, mean |e|/r over the last 1 % of the horizon)."""
        q, e = self._fn(self._z0, self._t, np.asarray(x, dtype=float))
        q = float(q)
        e = np.asarray(e).ravel()
        r = self._t[-self._tail:] + self.h
        tail = float(np.mean(np.abs(e[-self._tail:]) / r))
        return q, tail

    def cost(self, x: np.ndarray) -> float:
        """ITAE with B.1's penalty when the final error is not small."""
        q, tail = self.evaluate(x)
        if not (math.isfinite(q) and math.isfinite(tail)) or q > 1e30:
            return FAILED
        return q + (PENALTY if tail > TAIL_TOLERANCE else 0.0)


def itae(scheme: int, K: float, tau: float, theta: float, params: dict[str, float],
         steps: int = 2000) -> float:
    """ITAE of the unit-ramp response in real units (s³ per unit of slope), with the penalty."""
    model = RampITAE(scheme, theta / tau, steps)
    return tau**3 * model.cost(to_scaled(scheme, K, tau, params))


@dataclass
class Optimum:
    """Result of `optimise`, in real units and under the controller's parameter names."""

    scheme: int
    K: float
    tau: float
    theta: float
    params: dict[str, float]
    itae: float
    start_params: dict[str, float]
    start_itae: float
    scaled: np.ndarray
    nfev: int
    seconds: float
    converged: bool

    @property
    def ratio(self) -> float:
        return self.theta / self.tau


def optimise(scheme: int, K: float, tau: float, theta: float,
             start: dict[str, float] | None = None,
             progress: Callable[[float, str], None] | None = None,
             steps: int = 2000, max_evals: int = 800) -> Optimum:
    """Minimise the ramp ITAE by Nelder-Mead from the correlation (or ``start``), (B.1).

    The search runs on the logarithms of the nondimensional parameters, which keeps them positive
    (a negative integral gain is never ITAE-optimal) and makes the simplex steps relative.
    """
    if scheme not in (1, 2, 3):
        raise ValueError(f"scheme: the optimiser tunes schemes 1, 2 and 3, not {scheme}")
    t0 = time.perf_counter()
    start = dict(start) if start else correlation(scheme, K, tau, theta)
    model = RampITAE(scheme, theta / tau, steps)
    x0 = to_scaled(scheme, K, tau, start)
    if np.any(x0 <= 0):
        raise ValueError("the start point must have K·Kc > 0 and positive integral actions")
    f0 = model.cost(x0)
    scale = f0 if f0 < PENALTY else 1.0
    count = [0]

    def objective(logx: np.ndarray) -> float:
        count[0] += 1
        if progress is not None and count[0] % 20 == 0:
            progress(min(0.95, count[0] / max_evals), f"{count[0]} simulations")
        return model.cost(np.exp(logx)) / scale

    res = minimize(objective, np.log(x0), method="Nelder-Mead",
                   options={"xatol": 1e-4, "fatol": 1e-6, "maxfev": max_evals,
                            "initial_simplex": _simplex(np.log(x0))})
    x = np.exp(res.x)
    best = model.cost(x)
    if best > f0:  # never worse than the start
        x, best = x0, f0
    if progress is not None:
        progress(1.0, "done")
    return Optimum(scheme, K, tau, theta, from_scaled(scheme, K, tau, x), tau**3 * best,
                   start, tau**3 * f0, x, int(res.nfev), time.perf_counter() - t0,
                   bool(res.success))


def _simplex(x0: np.ndarray, step: float = 0.15) -> np.ndarray:
    """Start simplex: +-15 % on each parameter (log steps), like fminsearch's 5 % but wider."""
    pts = [x0]
    for i in range(x0.size):
        p = x0.copy()
        p[i] += step
        pts.append(p)
    return np.array(pts)
