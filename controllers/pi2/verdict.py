"""Does a PI² tuning make the ramp response of an FOPDT loop settle, and if not, why?

Two questions with two tools. Whether the loop is stable is read from the closed-loop poles
(python-control on the Padé model, each pole then refined by Newton's method to the exact root
of the quasi-polynomial it converges to, as the Analysis tab does), so the tuning message and the
Analysis tab agree. Whether the error has died out is read from a simulation of the unit
ramp over ``span``·max(tau, theta): a stable loop can be too slow for any horizon, and that is
then said as such, not as instability.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import control
import numpy as np

from vcl.analysis.loop import pade_ss

from .itae import RampITAE, to_scaled
from .schemes import scheme1_gains

__all__ = ["Verdict", "ramp_verdict", "closed_loop_poles", "SPAN", "TAIL"]

#: The settling check's horizon in units of max(tau, theta).
SPAN = 40.0
#: Mean |e|/r over the last 1 % of that horizon below which the ramp counts as followed.
TAIL = 0.02


@dataclass(frozen=True)
class Verdict:
    """How the unit-ramp response of the loop ends.

    Attributes
    ----------
    kind
        "settled" (the error has died out within the horizon), "slow" (stable, but not yet) or
        "unstable" (a closed-loop pole in the right half plane, or a diverging simulation).
    horizon
        The horizon of the settling check, s.
    slowest
        Time constant of the slowest closed-loop mode, s (None when unstable).
    """

    kind: Literal["settled", "slow", "unstable"]
    horizon: float
    slowest: float | None

    @property
    def stable(self) -> bool:
        return self.kind != "unstable"

    def text(self) -> str:
        """One clause for the tuning message (empty when settled)."""
        if self.kind == "unstable":
            return "the closed loop is unstable (a closed-loop pole in the right half plane)"
        if self.kind == "slow":
            return (f"the closed loop is stable but slow: its slowest mode has a time constant "
                    f"of {self.slowest:.4g} s, so the ramp error has not died out within "
                    f"{self.horizon:.4g} s ({SPAN:g}·max(τ, θ))")
        return ""


def closed_loop_poles(scheme: int, K: float, tau: float, theta: float,
                      values: dict[str, float]) -> np.ndarray:
    """Poles of C G/(1 + C G) with G = K e^(-theta s)/(tau s + 1): those of the Padé model,
    each refined by Newton's method to the root of the exact quasi-polynomial
    s²(tau s + 1) + K e^(-theta s)(Kc s² + Ki1 s + Ki2) it converges to when that root is near
    it (as the Analysis tab does), so the slowest mode is the exact one."""
    g = scheme1_gains(scheme, values)
    C = control.ss(control.tf([g.Kc, g.Ki1, g.Ki2], [1.0, 0.0, 0.0]))
    G = control.ss(control.tf([K], [tau, 1.0]))
    if theta > 0:
        G = G * pade_ss(theta)
    T = control.feedback(C * G, 1)
    poles = np.linalg.eigvals(np.asarray(T.A)).astype(complex)
    if theta <= 0:
        return poles
    for k, s0 in enumerate(poles):
        s = complex(s0)
        for _ in range(60):
            ex = K * np.exp(-theta * s)
            n, dn = g.Kc * s * s + g.Ki1 * s + g.Ki2, 2 * g.Kc * s + g.Ki1
            df = 3 * tau * s * s + 2 * s + ex * (dn - theta * n)
            if df == 0 or not np.isfinite(df):
                break
            step = (s * s * (tau * s + 1) + ex * n) / df
            s -= step
            if abs(step) < 1e-12 * max(1.0, abs(s)):
                if abs(s - s0) <= 0.25 * abs(s0) + 1e-12:
                    poles[k] = s
                break
    return poles


def ramp_verdict(scheme: int, K: float, tau: float, theta: float,
                 values: dict[str, float]) -> Verdict:
    """Settled, slow or unstable: see `Verdict`."""
    horizon = SPAN * max(tau, theta)
    poles = closed_loop_poles(scheme, K, tau, theta, values)
    size = float(np.max(np.abs(poles))) if poles.size else 1.0
    if poles.size and float(np.max(poles.real)) > -1e-12 * size:
        return Verdict("unstable", horizon, None)  # or marginally stable: no settling either
    slowest = -1.0 / float(np.max(poles.real)) if poles.size else 0.0
    model = RampITAE(scheme, theta / tau, 2000, span=SPAN)
    q, tail = model.evaluate(to_scaled(scheme, K, tau, values))
    if not (math.isfinite(q) and math.isfinite(tail)):
        return Verdict("unstable", horizon, None)  # the Padé model missed what the delay does
    return Verdict("settled" if tail < TAIL else "slow", horizon, slowest)
