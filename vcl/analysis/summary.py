"""Figures of merit in words and numbers: stability, poles, time constants, gains, margins."""

from __future__ import annotations

import math
from typing import Any

import control
import numpy as np

__all__ = ["pole_table", "stability", "step_figures", "margins", "frequency_grid", "t_final"]

#: A pole with |Re| (or ||z| - 1|) below this counts as on the stability boundary.
BOUNDARY = 1e-9


def _as_s(p: complex, dt: float) -> complex:
    """Continuous-time equivalent of a discrete pole (s = ln z / Ts), for damping and time."""
    if dt <= 0:
        return complex(p)
    if abs(p) == 0:
        return complex(-math.inf, 0.0)
    return complex(np.log(complex(p)) / dt)


def pole_table(poles: np.ndarray, dt: float = 0.0,
               exact: np.ndarray | None = None) -> list[dict[str, Any]]:
    """Each pole with damping ratio, natural frequency (rad/s) and time constant (s).

    Conjugate pairs are listed once each (both members), sorted by real part, slowest first.
    The time constant of an unstable or integrating pole is None. With a dead time in the loop,
    ``exact`` marks the poles that are roots of the exact characteristic quasi-polynomial; each
    row then says whether it is one (``approximate`` False) or a pole of the Padé model only
    (True). Without a dead time every pole is exact.
    """
    p_all = np.asarray(poles, dtype=complex)
    flags = np.ones(p_all.size, bool) if exact is None else np.asarray(exact, dtype=bool)
    rows = []
    for p, ok in sorted(zip(p_all, flags, strict=True), key=lambda q: (-q[0].real, q[0].imag)):
        s = _as_s(p, dt)
        wn = abs(s)
        zeta = -s.real / wn if wn > 0 and math.isfinite(wn) else (1.0 if wn else None)
        tau = -1.0 / s.real if s.real < -BOUNDARY and math.isfinite(s.real) else None
        rows.append({"re": float(np.real(p)), "im": float(np.imag(p)), "damping": zeta,
                     "wn": wn if math.isfinite(wn) else None, "tau": tau,
                     "approximate": not bool(ok)})
    return rows


def stability(poles: np.ndarray, dt: float = 0.0) -> str:
    """"stable", "marginally stable" (poles on the boundary, e.g. an integrator) or "unstable"."""
    p = np.asarray(poles, dtype=complex)
    if p.size == 0:
        return "stable"
    margin = np.abs(p) - 1.0 if dt > 0 else p.real
    if np.any(margin > BOUNDARY * 1e3):
        return "unstable"
    if np.any(margin > -BOUNDARY * 1e3):
        return "marginally stable"
    return "stable"


def dominant_time_constant(rows: list[dict[str, Any]]) -> float | None:
    """Largest time constant among the stable poles (the slowest mode)."""
    taus = [r["tau"] for r in rows if r["tau"] is not None]
    return max(taus) if taus else None


def t_final(poles: np.ndarray, theta: float, dt: float) -> float:
    """Horizon of the step response: long enough to settle (or to show the growth)."""
    s = np.array([_as_s(p, dt) for p in np.asarray(poles, dtype=complex)]) if len(poles) else \
        np.zeros(0)
    s = s[np.isfinite(s)]
    moving = s[np.abs(s.real) > 1e-6]
    if np.any(moving.real > 0):
        t = 5.0 / float(np.max(moving.real))
    elif moving.size:
        t = 8.0 / float(np.min(np.abs(moving.real)))
    else:
        t = 10.0
    return float(np.clip(t + 2 * theta, max(10 * dt, 1e-3), 1e5))


def frequency_grid(
    poles: np.ndarray, zeros: np.ndarray, theta: float, dt: float, points: int = 300
) -> np.ndarray:
    """Log-spaced frequencies (rad/s) a decade either side of the poles and zeros."""
    s = [abs(_as_s(x, dt)) for x in (*np.asarray(poles), *np.asarray(zeros))]
    s = [v for v in s if 1e-8 < v < 1e12 and math.isfinite(v)]
    if theta > 0:
        s.append(1.0 / theta)
    lo, hi = (min(s), max(s)) if s else (1.0, 1.0)
    w_lo = 10 ** (math.floor(math.log10(lo)) - 1)
    w_hi = 10 ** (math.ceil(math.log10(hi)) + 1)
    if theta > 0:
        w_hi = min(w_hi, 30.0 / theta)  # beyond ~5 turns of delay phase nothing new appears
    if dt > 0:
        w_hi = math.pi / dt * (1 - 1e-9)  # at the Nyquist frequency, not above it
    w_lo = min(w_lo, w_hi / 1e3)
    return np.logspace(math.log10(w_lo), math.log10(w_hi), points)


def _first_crossing(t: np.ndarray, v: np.ndarray, level: float) -> tuple[float, int]:
    """First time ``v`` (rising through the samples) reaches ``level``, linearly interpolated
    between the samples either side, and the index of the first sample at or above it."""
    k = int(np.argmax(v >= level))
    if k == 0:
        return float(t[0]), 0
    a = (level - v[k - 1]) / (v[k] - v[k - 1])
    return float(t[k - 1] + a * (t[k] - t[k - 1])), k


def step_figures(t: np.ndarray, y: np.ndarray, final: float | None) -> dict[str, float | None]:
    """Rise time (10-90 %), 2 % settling time, overshoot (%), peak and steady-state value.

    The times are those of the response itself, not of its samples: each crossing (10 % and 90 %
    of the final value, the last exit from the 2 % band) is interpolated linearly between the
    samples either side, and the peak by the parabola through the largest sample and its
    neighbours. The definitions are python-control's ``step_info``.
    """
    empty = dict.fromkeys(("rise_time", "settling_time", "overshoot", "peak", "peak_time",
                           "steady_state"))
    if final is None or not math.isfinite(final) or abs(final) < 1e-14:
        return empty
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if not np.any(np.sign(final) * (y - 0.9 * final) >= 0):
        # Never reaches 90 % within the horizon: no rise time.
        return empty
    if not np.all(np.isfinite(y)) or abs(y[-1] - final) > 0.02 * abs(final):
        # Not settled at the end of the horizon (a diverging or undamped response): figures
        # measured on it would describe the horizon, not the system.
        return empty
    v = y / final  # the response as a fraction of its final value (rising to 1)
    t10, k10 = _first_crossing(t, v, 0.1)
    t90, k90 = _first_crossing(t, v, 0.9)
    rise: float | None = t90 - t10
    if k10 == k90 and k10 > 0:
        rise = None  # from under 10 % to over 90 % within one sample: not resolved
    dev = np.abs(v - 1.0)
    outside = np.nonzero(dev > 0.02)[0]
    if outside.size == 0:
        settling = float(t[0])
    else:
        k = int(outside[-1])  # the last sample outside the band; k + 1 is inside (checked above)
        a = (dev[k] - 0.02) / (dev[k] - dev[k + 1])
        settling = float(t[k] + a * (t[k + 1] - t[k]))
    k = int(np.argmax(v))
    peak_v, peak_t = float(v[k]), float(t[k])
    if 0 < k < len(v) - 1:
        # The vertex of the parabola through the three samples around the largest one.
        (t0, t1, t2), (v0, v1, v2) = t[k - 1:k + 2], v[k - 1:k + 2]
        d = (t1 - t0) * (t2 - t0) * (t2 - t1)
        c2 = ((v2 - v1) * (t1 - t0) - (v1 - v0) * (t2 - t1)) / d
        if c2 < 0:
            c1 = (v1 - v0) / (t1 - t0) - c2 * (t0 + t1)
            tv = -c1 / (2 * c2)
            if t0 <= tv <= t2:
                peak_t = float(tv)
                peak_v = float(v1 + c1 * (tv - t1) + c2 * (tv * tv - t1 * t1))
    return {
        "rise_time": rise,
        "settling_time": settling,
        "overshoot": max(0.0, 100.0 * (peak_v - 1.0)),
        "peak": abs(peak_v * final),
        "peak_time": peak_t,
        "steady_state": float(final),
    }


#: A phase crossover where |L| is below this fraction of the loop's scale is round-off.
NEGLIGIBLE_GAIN = 1e-9


def margins(
    loop: Any | None, L: np.ndarray | None, omega: np.ndarray, exact_rational: bool,
    scale: float | None = None,
) -> dict[str, float | None] | None:
    """Gain margin (ratio and dB), phase margin (deg), their crossover frequencies, and the
    stability margin (least distance of the Nyquist curve from -1).

    With a rational loop (no dead time) python-control solves for the crossovers exactly;
    with a dead time they are interpolated on the exact frequency response ``L``. A phase
    crossover where ``|L|`` is below `NEGLIGIBLE_GAIN` times ``scale`` (default: the largest
    ``|L|`` on ``omega``) is the phase of round-off, not of the loop, and is ignored; with
    none left the gain margin is infinite (None).
    """
    if loop is None and L is None:
        return None
    if exact_rational and loop is not None:
        data: Any = loop
    else:
        data = (np.abs(L), np.degrees(np.unwrap(np.angle(L))), omega)
    gm_all, pm_all, sm_all, wcg_all, wcp_all, wms_all = (
        np.atleast_1d(np.asarray(v, dtype=float))
        for v in control.stability_margins(data, returnall=True))
    # python-control's choices: the phase margin nearest 0, the least stability margin.
    pm, wcp = (pm_all[np.argmin(np.abs(pm_all))], wcp_all[np.argmin(np.abs(pm_all))]) \
        if pm_all.size else (math.inf, math.nan)
    sm, wms = (sm_all[np.argmin(sm_all)], wms_all[np.argmin(sm_all)]) \
        if sm_all.size else (math.inf, math.nan)
    if scale is None:
        mag = np.abs(L) if L is not None else np.abs(np.asarray(loop(1j * omega)))
        scale = float(np.max(mag)) if mag.size else 0.0
    with np.errstate(divide="ignore"):
        real = np.isfinite(gm_all) & (1.0 / gm_all >= NEGLIGIBLE_GAIN * scale)
    if real.any():
        # python-control's choice among the crossovers: the margin closest to 1 (0 dB).
        k = int(np.argmin(np.abs(np.log(gm_all[real]))))
        gm, wcg = gm_all[real][k], wcg_all[real][k]
    else:
        gm, wcg = math.inf, math.nan

    def num(v: Any) -> float | None:
        v = float(v)
        return v if math.isfinite(v) else None

    gm_v = num(gm)
    return {
        "gain_margin": gm_v,
        "gain_margin_db": 20 * math.log10(gm_v) if gm_v and gm_v > 0 else None,
        "phase_margin": num(pm),
        "phase_crossover": num(wcg) if gm_v is not None else None,
        "gain_crossover": num(wcp),
        "stability_margin": num(sm),
        "stability_margin_frequency": num(wms),
    }


def bandwidth(H: Any, Hjw: np.ndarray, omega: np.ndarray, dc: float | None,
              exact_rational: bool) -> float | None:
    """First frequency where the gain falls 3 dB below the DC gain (None if it never does)."""
    if dc is None or not math.isfinite(dc) or dc == 0:
        return None
    if exact_rational:
        try:
            bw = float(control.bandwidth(H))
            return bw if math.isfinite(bw) else None
        except Exception:  # python-control refuses some systems (e.g. discrete); use the data
            pass
    mag = np.abs(Hjw)
    below = np.nonzero(mag < abs(dc) / math.sqrt(2))[0]
    if below.size == 0 or below[0] == 0:
        return None
    k = below[0]
    # Interpolate in log-frequency between the last point above and the first below.
    m0, m1 = mag[k - 1], mag[k]
    a = (m0 - abs(dc) / math.sqrt(2)) / (m0 - m1)
    return float(10 ** (math.log10(omega[k - 1]) + a * (math.log10(omega[k]) -
                                                        math.log10(omega[k - 1]))))
