"""The PI² forms of the seed and the conversions between them (Appendix A).

Scheme 1 (3-1):  Kc + Ki1/s + Ki2/s²
Scheme 2 (3-2):  Kc (1 + 1/(tau_i1 s)) (1 + 1/(tau_i2 s))      two PI stages in series
Scheme 3 (3-3):  Kc (1 + 1/(tau_i s))²                           scheme 2 with tau_i1 = tau_i2
Belanger-Luyben (A-1): Kc (1 + 1/(tau'_1 s) + 1/(tau'_2 s²))

(A-2) is misprinted in the seed: its second factor reads 1 + 1/(tau_i2 s²); the expansion on the
same line (and (A-13)) shows it is 1 + 1/(tau_i2 s), which is what is used here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "Gains",
    "scheme1_from_series",
    "series_from_scheme1",
    "bl_from_series",
    "series_from_bl",
    "scheme1_gains",
    "SCHEMES",
]

#: Scheme numbers as used by the controller's ``scheme`` parameter; 4 is Belanger-Luyben.
SCHEMES = {1: "scheme 1 (Kc + Ki1/s + Ki2/s²)", 2: "scheme 2 (two PI in series)",
           3: "scheme 3 (two equal PI in series)", 4: "Belanger-Luyben (A-1)"}


@dataclass(frozen=True)
class Gains:
    """Scheme-1 gains: u = Kc e + Ki1 ∫e + Ki2 ∫∫e."""

    Kc: float
    Ki1: float
    Ki2: float


def scheme1_from_series(Kc: float, tau_i1: float, tau_i2: float) -> Gains:
    """Scheme 2 (or 3) to scheme 1, (A-14)-(A-16)."""
    return Gains(Kc, Kc * (1.0 / tau_i1 + 1.0 / tau_i2), Kc / (tau_i1 * tau_i2))


def series_from_scheme1(Kc: float, Ki1: float, Ki2: float) -> tuple[float, float, float] | None:
    """Scheme 1 to scheme 2, (A-17)-(A-21); None when ``Ki1² < 4 Kc Ki2`` (no real form).

    Returns ``(Kc, tau_i1, tau_i2)`` with ``tau_i1 <= tau_i2``.
    """
    if Kc == 0 or Ki2 == 0:
        return None
    disc = Ki1 * Ki1 - 4.0 * Kc * Ki2
    if disc < 0:
        return None
    root = math.sqrt(disc)
    tau_a = (Ki1 + root) / (2.0 * Ki2)
    tau_b = (Ki1 - root) / (2.0 * Ki2)  # the other root of
    if tau_a <= 0 or tau_b <= 0:
        return None  # real but not two positive integral times
    # The two roots are tau_i2 and Kc/(Ki2 tau_i2) = tau_i1: their product is Kc/Ki2.
    return Kc, min(tau_a, tau_b), max(tau_a, tau_b)


def bl_from_series(tau_i1: float, tau_i2: float) -> tuple[float, float]:
    """Scheme 2 integral times to Belanger-Luyben's (tau'_1, tau'_2), (A-4), (A-5)."""
    return tau_i1 * tau_i2 / (tau_i1 + tau_i2), tau_i1 * tau_i2


def series_from_bl(tau_b1: float, tau_b2: float) -> tuple[float, float] | None:
    """Belanger-Luyben (tau'_1, tau'_2) to scheme 2's (tau_i1, tau_i2); None when not real.

    tau_i1 + tau_i2 = tau'_2/tau'_1 and tau_i1 tau_i2 = tau'_2: real when tau'_2 >= 4 tau'_1²,
    with equality (Luyben's choice (A-6)) giving scheme 3, tau_i = 2 tau'_1 (A-10).
    """
    total, product = tau_b2 / tau_b1, tau_b2
    disc = total * total - 4.0 * product
    if disc < -1e-12 * total * total:
        return None
    root = math.sqrt(max(disc, 0.0))
    return (total - root) / 2.0, (total + root) / 2.0


def scheme1_gains(scheme: int, params) -> Gains:
    """Any scheme's controller (PI² parameter names) written as scheme 1, (A-14)-(A-16), (A-1)."""
    Kc = params["Kc"]
    if scheme == 1:
        return Gains(Kc, params["Ki1"], params["Ki2"])
    if scheme in (2, 3):
        t1 = params["tau_i1"]
        return scheme1_from_series(Kc, t1, params["tau_i2"] if scheme == 2 else t1)
    return Gains(Kc, Kc / params["tau_b1"], Kc / params["tau_b2"])
