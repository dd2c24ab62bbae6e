"""Regenerate Table 3-1: optimise every scheme over a sweep of theta/tau and fit the correlations.

The seed (3.2, B.1) optimised the ramp ITAE on a grid of K, tau and theta and fitted, for each
scheme, ``log(value) = log(a) + b log(theta/tau)`` by least squares, the gain in two pieces split
at theta/tau = 1. Because the scaled loop depends on theta/tau only (see `itae`), one
optimisation per ratio (K = tau = 1) gives the same points as the seed's whole grid.

`run_sweep` spreads the optimisations over all cores and shows a progress bar; `fit` does the
least squares; `write_report` writes the Markdown table, the raw CSV and the figures.
"""

from __future__ import annotations

import csv
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .correlations import SEED, Power, TuningRule
from .itae import RampITAE, from_scaled, optimise, to_scaled

__all__ = ["Point", "run_sweep", "fit", "write_report", "ratios", "SWAPPED_SCHEME1"]

#: Our reading of the garbled scheme-1 rows: the Ki1 and Ki2 coefficients interchanged.
SWAPPED_SCHEME1 = TuningRule(1, SEED[1].gain_low, SEED[1].gain_high, SEED[1].second,
                             SEED[1].first, source="seed Table 3-1, Ki rows interchanged")

LABELS = {1: ("K·Kc", "τ·K·Ki1", "τ²·K·Ki2"), 2: ("K·Kc", "τ/τi1", "τ/τi2"),
          3: ("K·Kc", "τ/τi", None)}


@dataclass(frozen=True)
class Point:
    """One optimal tuning of the sweep, nondimensional (K = tau = 1)."""

    scheme: int
    ratio: float
    KKc: float
    first: float
    second: float
    itae: float
    start_itae: float
    nfev: int
    seconds: float
    tail: float
    real_scheme2: bool


def ratios(n: int = 30, low: float = 0.1, high: float = 50.0) -> np.ndarray:
    """``n`` log-spaced values of theta/tau in [low, high]."""
    return np.logspace(math.log10(low), math.log10(high), n)


def seed_start(scheme: int, ratio: float) -> dict[str, float]:
    """Start point from the printed table (scheme 1: scheme 2's row written as scheme 1).

    The printed scheme-1 rows are not used as a start: read literally they ring (theta/tau below
    0.384) or lose the loop (above it), so scheme 1 starts from scheme 2's row, (A-15), (A-16).
    """
    r2 = SEED[2]
    if scheme == 1:
        Kc, a1, a2 = r2.gain(ratio), r2.first(ratio), r2.second(ratio)
        return {"Kc": Kc, "Ki1": Kc * (a1 + a2), "Ki2": Kc * a1 * a2}
    rule = SEED[scheme]
    out = {"Kc": rule.gain(ratio), "tau_i1": 1.0 / rule.first(ratio)}
    out["tau_i2"] = 1.0 / rule.second(ratio) if rule.second is not None else out["tau_i1"]
    return out


def optimise_point(scheme: int, ratio: float) -> Point:
    """Best of two Nelder-Mead runs: from the seed's row, and from it detuned by 30 %."""
    start = seed_start(scheme, ratio)
    t0 = time.perf_counter()
    best = optimise(scheme, 1.0, 1.0, ratio, start=start)
    detuned = {k: (v * 0.7 if k.startswith(("Kc", "Ki")) else v / 0.7) for k, v in start.items()}
    other = optimise(scheme, 1.0, 1.0, ratio, start=detuned)
    nfev = best.nfev + other.nfev
    if other.itae < best.itae:
        best = other
    x = np.array(best.scaled, dtype=float)
    _, tail = RampITAE(scheme, ratio).evaluate(x)
    if scheme == 2 and x[1] < x[2]:
        x[1], x[2] = x[2], x[1]  # name the faster stage the first: tau_i1 <= tau_i2
    second = float(x[2]) if x.size > 2 else float("nan")
    real = True
    if scheme == 1:
        real = x[1] ** 2 >= 4.0 * x[0] * x[2]
    return Point(scheme, float(ratio), float(x[0]), float(x[1]), second, best.itae,
                 best.start_itae, nfev, time.perf_counter() - t0, float(tail), bool(real))


def _task(args: tuple[int, float]) -> Point:
    return optimise_point(*args)


def run_sweep(schemes: tuple[int, ...] = (1, 2, 3), n: int = 30, workers: int | None = None,
              progress: bool = True) -> list[Point]:
    """Optimise every (scheme, ratio) on ``workers`` processes (all cores by default)."""
    from tqdm import tqdm

    tasks = [(s, float(r)) for s in schemes for r in ratios(n)]
    workers = workers or os.cpu_count() or 1
    out: list[Point] = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_task, t) for t in tasks]
        bar = tqdm(as_completed(futures), total=len(futures), desc="optimal tunings",
                   unit="tuning", disable=not progress)
        for fut in bar:
            out.append(fut.result())
    return sorted(out, key=lambda p: (p.scheme, p.ratio))


def _fit(r: np.ndarray, v: np.ndarray) -> Power:
    b, loga = np.polyfit(np.log(r), np.log(v), 1)
    return Power(float(math.exp(loga)), float(b))


def fit(points: list[Point], scheme: int) -> TuningRule:
    """Least squares on the logarithms, the gain split at theta/tau = 1 (seed 3.3)."""
    pts = [p for p in points if p.scheme == scheme and p.tail < 0.01]
    r = np.array([p.ratio for p in pts])
    kc = np.array([p.KKc for p in pts])
    low, high = r <= 1.0, r > 1.0
    first = _fit(r, np.array([p.first for p in pts]))
    second = _fit(r, np.array([p.second for p in pts])) if scheme != 3 else None
    return TuningRule(scheme, _fit(r[low], kc[low]), _fit(r[high], kc[high]), first, second,
                      source="vcl replicate pi2")


def _rows(rule: TuningRule) -> list[tuple[str, Power]]:
    lab = LABELS[rule.scheme]
    rows = [(f"{lab[0]}, θ/τ ≤ 1", rule.gain_low), (f"{lab[0]}, θ/τ > 1", rule.gain_high),
            (lab[1], rule.first)]
    if rule.second is not None and lab[2]:
        rows.append((lab[2], rule.second))
    return rows


def _scaled_itae(scheme: int, ratio: float, rule: TuningRule) -> float:
    x = rule.dimensionless(ratio)
    params = from_scaled(scheme, 1.0, 1.0, np.array(list(x.values())))
    return RampITAE(scheme, ratio).cost(to_scaled(scheme, 1.0, 1.0, params))


def write_report(points: list[Point], out: Path, seconds: float) -> dict[int, TuningRule]:
    """coefficients.md, optimal.csv and figures (PNG and SVG) in ``out``; returns our fits."""
    out.mkdir(parents=True, exist_ok=True)
    fits = {s: fit(points, s) for s in sorted({p.scheme for p in points})}
    with open(out / "optimal.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(asdict(points[0])))
        w.writeheader()
        for p in points:
            w.writerow(asdict(p))
    lines = ["# Table 3-1 regenerated", "",
             f"{len({p.ratio for p in points})} log-spaced θ/τ in [0.1, 50] per scheme, "
             f"Nelder-Mead on the ramp ITAE (tf = 15·max(τ, θ)), {len(points)} optimal tunings "
             f"in {seconds:.1f} s. Each row is `value = a·(θ/τ)^b`.", "",
             "| scheme | quantity | ours a | ours b | Table 3-1 a | Table 3-1 b |",
             "|---|---|---|---|---|---|"]
    for s, rule in fits.items():
        for (name, ours), (_, seed) in zip(_rows(rule), _rows(SEED[s]), strict=True):
            lines.append(f"| {s} | {name} | {ours.a:.4f} | {ours.b:.4f} | {seed.a:.4f} | "
                         f"{seed.b:.4f} |")
    lines += ["", "ITAE (scaled, K = τ = 1) of the optimum, of our fit and of Table 3-1 at "
              "selected ratios (`penalised` = the ramp is not followed at tf):", "",
              "| scheme | θ/τ | optimum | our fit | Table 3-1 | Table 3-1, scheme-1 Ki rows "
              "interchanged |", "|---|---|---|---|---|---|"]
    for s, rule in fits.items():
        pts = [p for p in points if p.scheme == s]
        for p in pts[:: max(1, len(pts) // 6)]:
            vals = [_scaled_itae(s, p.ratio, rule), _scaled_itae(s, p.ratio, SEED[s])]
            vals.append(_scaled_itae(1, p.ratio, SWAPPED_SCHEME1) if s == 1 else float("nan"))
            cells = ["penalised" if v >= 1e19 else ("–" if math.isnan(v) else f"{v:.4g}")
                     for v in vals]
            lines.append(f"| {s} | {p.ratio:.3g} | {p.itae:.4g} | " + " | ".join(cells) + " |")
    s1 = [p for p in points if p.scheme == 1]
    if s1:
        n_complex = sum(not p.real_scheme2 for p in s1)
        lines += ["", f"Scheme 1 optima without a real scheme-2 form (Ki1² < 4·Kc·Ki2): "
                  f"{n_complex} of {len(s1)}."]
    (out / "coefficients.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    _figures(points, fits, out)
    return fits


def _figures(points: list[Point], fits: dict[int, TuningRule], out: Path) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # the optional group "report"
        (out / "FIGURES-MISSING.txt").write_text("pip install 'vcl[report]' for the figures\n")
        return
    grid = ratios(200)
    for s, rule in fits.items():
        pts = [p for p in points if p.scheme == s]
        r = np.array([p.ratio for p in pts])
        series = [("KKc", np.array([p.KKc for p in pts]))]
        series.append(("first", np.array([p.first for p in pts])))
        if s != 3:
            series.append(("second", np.array([p.second for p in pts])))
        fig, axes = plt.subplots(1, len(series), figsize=(4.2 * len(series), 3.8))
        axes = np.atleast_1d(axes)
        for ax, (key, values), label in zip(axes, series, LABELS[s], strict=False):
            ax.loglog(r, values, "o", ms=4, label="optimal (ours)")
            for tr, style, name in ((rule, "-", "our fit"), (SEED[s], "--", "Table 3-1")) + (
                    ((SWAPPED_SCHEME1, ":", "Table 3-1, Ki rows swapped"),) if s == 1 else ()):
                curve = [tr.dimensionless(g) for g in grid]
                ys = [list(c.values())[["KKc", "first", "second"].index(key)] for c in curve]
                ax.loglog(grid, ys, style, label=name)
            ax.set_xlabel("θ/τ")
            ax.set_ylabel(label)
            ax.grid(True, which="both", alpha=0.3)
        axes[0].legend(fontsize=8)
        fig.suptitle(f"Scheme {s}: ITAE-optimal ramp tuning (cf. seed Figure 3-{s + 1})")
        fig.tight_layout()
        for ext in ("png", "svg"):
            fig.savefig(out / f"scheme{s}.{ext}", dpi=110)
        plt.close(fig)
