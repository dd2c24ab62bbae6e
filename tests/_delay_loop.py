"""An independent simulator of a linear loop with a dead time, for reference values in tests.

The method of steps: on each interval [k theta, (k+1) theta] the delayed input is known from the
previous interval's dense solution, so the delay-differential loop becomes an ordinary ODE,
integrated by scipy's DOP853 at tight tolerances. Nothing of the lab's code is used (the lab
integrates with its own fixed-step RK4 and a buffer of past outputs, or a sampled model).

The loop is written as

    z' = A z + Bw w(t) + Br r(t),   u = Cu z + Du r(t),   w(t) = u(t - theta) (0 for t < theta),

with ``Cy z`` the process variable. `fopdt_pi2` builds these matrices for the FOPDT plant
K e^(-theta s)/(tau s + 1) under a scheme-1 controller Kc + Ki1/s + Ki2/s².
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp


@dataclass(frozen=True)
class DelayLoop:
    A: np.ndarray
    Bw: np.ndarray
    Br: np.ndarray
    Cu: np.ndarray
    Du: float
    Cy: np.ndarray
    theta: float

    def simulate(self, r: Callable[[float], float], t: np.ndarray,
                 rtol: float = 1e-10, atol: float = 1e-12) -> np.ndarray:
        """Process variable at the times ``t`` (ascending, from 0), the loop at rest at 0."""
        t = np.asarray(t, dtype=float)
        z0 = np.zeros(self.A.shape[0])
        out = np.empty_like(t)
        prev = None  # dense solution on the previous interval
        k = 0
        while k * self.theta <= t[-1]:
            a, b = k * self.theta, (k + 1) * self.theta
            past = prev

            def w(s: float, past=past) -> float:
                if past is None:
                    return 0.0
                return float(self.Cu @ past(s - self.theta) + self.Du * r(s - self.theta))

            def f(s: float, z: np.ndarray, w=w) -> np.ndarray:
                return self.A @ z + self.Bw * w(s) + self.Br * r(s)

            sol = solve_ivp(f, (a, b), z0, method="DOP853", rtol=rtol, atol=atol,
                            dense_output=True)
            inside = (t >= a) & (t <= b)
            if inside.any():
                out[inside] = self.Cy @ sol.sol(t[inside])
            z0 = sol.y[:, -1]
            prev = sol.sol
            k += 1
        return out


def fopdt_pi2(K: float, tau: float, theta: float, Kc: float, Ki1: float, Ki2: float
              ) -> DelayLoop:
    """FOPDT plant under u = Kc e + Ki1 ∫e + Ki2 ∫∫e; state (y, ∫e, ∫∫e), e = r - y."""
    A = np.array([[-1.0 / tau, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return DelayLoop(A, np.array([K / tau, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]),
                     np.array([-Kc, Ki1, Ki2]), Kc, np.array([1.0, 0.0, 0.0]), theta)


def series_to_parallel(Kc: float, tau_i1: float, tau_i2: float) -> tuple[float, float, float]:
    """Kc (1 + 1/(tau_i1 s))(1 + 1/(tau_i2 s)) expanded: Kc + Ki1/s + Ki2/s² (by hand)."""
    return Kc, Kc * (1.0 / tau_i1 + 1.0 / tau_i2), Kc / (tau_i1 * tau_i2)


def ramp_error(loop: DelayLoop, t: np.ndarray) -> np.ndarray:
    """Error of the unit-slope ramp r = t."""
    return np.asarray(t) - loop.simulate(lambda s: max(s, 0.0), t)


def itae(t: np.ndarray, e: np.ndarray) -> float:
    """Trapezoidal ∫ t |e| dt on the samples."""
    g = np.asarray(t) * np.abs(e)
    return float(np.sum((g[1:] + g[:-1]) * np.diff(t)) / 2.0)


def printed_row(scheme: int, r: float) -> tuple[float, float, float]:
    """Table 3-1 as printed (gain rows split at theta/tau = 1), K = tau = 1, as Kc, Ki1, Ki2."""
    if scheme == 1:
        kc = 1.1616 * r**-0.6880 if r <= 1 else 0.8133 * r**-0.1894
        return kc, 0.2892 * r**-1.7942, 1.2358 * r**-1.0495
    if scheme == 2:
        kc = 1.0083 * r**-0.7854 if r <= 1 else 0.8480 * r**-0.1600
        return series_to_parallel(kc, 1.0 / (0.4880 * r**-0.5501), 1.0 / (0.3805 * r**-0.8150))
    kc = 1.0760 * r**-0.7868 if r <= 1 else 0.8318 * r**-0.0964
    ti = 1.0 / (0.4317 * r**-0.6820)
    return series_to_parallel(kc, ti, ti)


def exact_phase_margin(kc: float, k1: float, k2: float, r: float) -> tuple[float, float]:
    """(phase margin in degrees, gain crossover) of e^(-r s)(kc s² + k1 s + k2)/(s²(s + 1)),
    the exact delay; asserts there is a single gain crossover (so the margin decides)."""
    from scipy.optimize import brentq

    def mag(w: float) -> float:
        s = 1j * w
        return abs((kc * s * s + k1 * s + k2) / (s * s * (s + 1)))

    w = np.logspace(-5, 3, 40001)
    m = np.array([mag(x) for x in w])
    cross = np.nonzero(np.diff(np.sign(m - 1)))[0]
    assert cross.size == 1
    wc = brentq(lambda x: mag(x) - 1, w[cross[0]], w[cross[0] + 1], xtol=1e-14)
    s = 1j * wc
    phase = np.angle(kc * s * s + k1 * s + k2) - np.pi - np.arctan(wc) - r * wc
    return float(np.degrees(phase) + 180.0), float(wc)


def exact_root(K: float, tau: float, theta: float, kc: float, k1: float, k2: float,
               s0: complex) -> complex:
    """Root of s²(tau s + 1) + K e^(-theta s)(kc s² + k1 s + k2) by Newton from s0."""
    s = complex(s0)
    for _ in range(200):
        n, dn = kc * s * s + k1 * s + k2, 2 * kc * s + k1
        ex = K * np.exp(-theta * s)
        step = (s * s * (tau * s + 1) + ex * n) / (3 * tau * s * s + 2 * s + ex * (dn - theta * n))
        s -= step
        if abs(step) < 1e-15 * max(1.0, abs(s)):
            break
    assert abs(s * s * (tau * s + 1) + K * np.exp(-theta * s) * (kc * s * s + k1 * s + k2)) < 1e-9
    return s


def settled_after(t: np.ndarray, e: np.ndarray, band: float) -> float:
    """First time from which |e| stays below ``band`` (linear interpolation of the crossing)."""
    out = np.nonzero(np.abs(e) >= band)[0]
    if out.size == 0:
        return float(t[0])
    k = out[-1]
    assert k + 1 < len(t), "not settled within the samples"
    a, b = abs(e[k]), abs(e[k + 1])
    return float(t[k] + (a - band) / (a - b) * (t[k + 1] - t[k]))
