"""``vcl replicate swarm``: Table 5-1's scenario in the four avoidance cases and a malfunction
case, measured and reported claim by claim as DESIGN.md section 4 frames it (what the lab shows,
not the thesis's wording).

The scenario: three robots, robot 1 leading on the radius-1, omega-2 circle about (2, 2), robots
2 and 3 at the offsets (-0.5, -0.5) and (-0.5, 0.5) of a formation turned by robot 1's heading,
chi(0) = (2, 1) for all (the take-over not bumpless, as in the thesis), r = 0.3 m, R = 0.5 m,
Table 5-1's gains, avoidance on the leader too; RK4 at 1 ms, every step recorded, 10 s. The
malfunction case is the smooth map's with robot 2 stopped from t = 5 s for 3 s.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["CASES", "CaseResult", "run_case", "run_all", "write_report", "SECONDS"]

SECONDS = 10.0
#: (key, title, avoid, plant parameters beyond Table 5-1's)
CASES: tuple[tuple[str, str, int, dict[str, float]], ...] = (
    ("none", "no avoidance", 0, {}),
    ("nonsmooth", "nonsmooth switch (5-72)", 1, {}),
    ("smooth", "smooth switch (5-74)", 2, {}),
    ("hard", "hard switch at R", 3, {}),
    ("malfunction", "smooth switch, robot 2 stopped for 3 s at t = 5 s", 2,
     {"fault_robot": 2, "fault_kind": 0, "fault_start": 5.0, "fault_for": 3.0}),
)
PAIRS = ((1, 2), (1, 3), (2, 3))
R_IN, R_OUT = 0.3, 0.5


@dataclass
class CaseResult:
    key: str
    title: str
    #: The closest any two robots came, which pair and when.
    d_min: float
    pair: tuple[int, int]
    t_min: float
    below_r: bool
    #: Per robot: peak |v2| (rad/s) and when, peak |dv2/dt| (rad/s², between recorded steps).
    v2_peak: list[float]
    v2_peak_t: list[float]
    dv2_peak: list[float]
    v1_peak: list[float]
    #: The recorded series the figures draw (t, the three pair distances, v1 and v2 per robot).
    series: dict[str, list[float]] = field(default_factory=dict, repr=False)


def run_case(key: str, seconds: float = SECONDS) -> CaseResult:
    """One case of `CASES`, simulated by the lab's own engine."""
    from vcl.engine import EngineSettings, Simulation
    from vcl.registry import default_registry

    _, title, avoid, extra = next(c for c in CASES if c[0] == key)
    reg = default_registry()
    sim = Simulation(reg.plant("swarm")({"N": 3, **extra}),
                     reg.controller("flocking")({"bumpless": 0, "avoid": avoid}),
                     EngineSettings(record_every=1))
    sim.set_mode("auto")
    sim.advance(round(seconds / sim.settings.dt))
    cols, data = sim.history.table()

    def col(name: str) -> np.ndarray:
        return data[:, cols.index(name)]

    t = col("t")
    dist = {f"d{a}{b}": np.hypot(col(f"x1_{a}") - col(f"x1_{b}"), col(f"x2_{a}") - col(f"x2_{b}"))
            for a, b in PAIRS}
    stack = np.vstack(list(dist.values()))
    k_pair, k_t = np.unravel_index(int(np.argmin(stack)), stack.shape)
    v1 = [col(f"v1_{i}") for i in (1, 2, 3)]
    v2 = [col(f"v2_{i}") for i in (1, 2, 3)]
    dv2 = [np.abs(np.diff(v)) / np.diff(t) for v in v2]
    series = {"t": t.tolist(), **{k: v.tolist() for k, v in dist.items()},
              **{f"v1_{i}": v1[i - 1].tolist() for i in (1, 2, 3)},
              **{f"v2_{i}": v2[i - 1].tolist() for i in (1, 2, 3)}}
    return CaseResult(
        key, title, float(stack[k_pair, k_t]), PAIRS[k_pair], float(t[k_t]),
        bool(stack.min() < R_IN),
        [float(np.max(np.abs(v))) for v in v2], [float(t[np.argmax(np.abs(v))]) for v in v2],
        [float(np.max(d)) for d in dv2], [float(np.max(np.abs(v))) for v in v1], series)


def run_all(seconds: float = SECONDS) -> list[CaseResult]:
    return [run_case(key, seconds) for key, *_ in CASES]


def summary(res: CaseResult) -> dict[str, Any]:
    """What ``--json`` prints for a case (no series)."""
    out = asdict(res)
    out.pop("series")
    out["pair"] = list(res.pair)
    return out


def _figure(res: CaseResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = res.series
    t = np.array(s["t"])
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 7.2), sharex=True)
    for name in ("d12", "d13", "d23"):
        axes[0].plot(t, s[name], label=name)
    axes[0].axhline(R_IN, color="#d62728", lw=1.4, label="r")
    axes[0].axhline(R_OUT, color="#e08a00", lw=1.4, ls="--", label="R")
    axes[0].set_ylabel("distance (m)")
    axes[0].legend(ncol=5, fontsize=8, loc="upper right")
    for i in (1, 2, 3):
        axes[1].plot(t, s[f"v1_{i}"], label=f"robot {i}")
        axes[2].plot(t, s[f"v2_{i}"], label=f"robot {i}")
    axes[1].set_ylabel("v1 (m/s)")
    axes[2].set_ylabel("v2 (rad/s)")
    axes[1].legend(ncol=3, fontsize=8, loc="upper right")
    axes[2].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"Table 5-1, {res.title}", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _row(res: CaseResult) -> str:
    peaks = ", ".join(f"{v:.1f}" for v in res.v2_peak)
    rates = ", ".join(f"{v:.3g}" for v in res.dv2_peak)
    return (f"| {res.title} | {res.d_min:.3f} m, robots {res.pair[0]} and {res.pair[1]}, "
            f"t = {res.t_min:.3f} s | {'yes' if res.below_r else 'no'} | {peaks} | {rates} |")


def _at(res: CaseResult, name: str, t: float) -> float:
    """The recorded ``name`` at the recorded time nearest ``t``."""
    ts = np.asarray(res.series["t"])
    return float(np.asarray(res.series[name])[int(np.argmin(np.abs(ts - t)))])


def _peak_t(res: CaseResult, name: str) -> float:
    """When abs(``name``) is largest."""
    return float(res.series["t"][int(np.argmax(np.abs(np.asarray(res.series[name]))))])


def _late(res: CaseResult, t0: float = 5.0) -> tuple[float, tuple[int, int]]:
    """The closest approach from ``t0`` on, and its pair."""
    ts = np.asarray(res.series["t"])
    on = ts >= t0
    best = min(PAIRS, key=lambda p: np.min(np.asarray(res.series[f"d{p[0]}{p[1]}"])[on]))
    return float(np.min(np.asarray(res.series[f"d{best[0]}{best[1]}"])[on])), best


def write_report(results: list[CaseResult], out: Path) -> None:
    """README.md, one figure per case and results.json in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    by = {r.key: r for r in results}
    for r in results:
        _figure(r, out / f"{r.key}.png")
    (out / "results.json").write_text(json.dumps([summary(r) for r in results], indent=1) + "\n",
                                      encoding="utf-8")
    none, non, smo, hard, mal = (by[k] for k in ("none", "nonsmooth", "smooth", "hard",
                                                 "malfunction"))
    spike = [_at(r, "v2_3", 0.014) for r in results]
    lines = [
        "# Table 5-1 in the lab: collision avoidance of three robots",
        "",
        "Generated by `vcl replicate swarm` (controllers/flocking/replicate.py); every figure here",
        "is checked by tests/test_swarm_replication.py against an independent NumPy closed loop",
        "under scipy's DOP853 (tests/_swarm_reference.py).",
        "",
        "**Scenario** (Table 5-1 as DESIGN.md section 4 reads it): robot 1 leads on the circle of",
        "radius 1 about (2, 2) at 2 rad/s, counter-clockwise from phase 0; robots 2 and 3 start at",
        "(2, 2) and (3.5, 2.5) with the offsets (-0.5, -0.5) and (-0.5, 0.5) of a formation turned",
        "by robot 1's heading; every heading 0, chi(0) = (2, 1), k1 = k3 = -100, k2 = k4 = -20,",
        f"kp = 2, r = {R_IN} m, R = {R_OUT} m, avoidance applied to the leader too; RK4 at 1 ms,",
        f"every step recorded, {SECONDS:g} s. `--json` prints the table's numbers per case.",
        "",
        "| case | closest approach | below r | peak abs(v2) per robot (rad/s) "
        "| peak abs(dv2/dt) per robot (rad/s²) |",
        "|---|---|---|---|---|",
        *(_row(r) for r in results),
        "",
        "## Claim by claim",
        "",
        f"1. **Without avoidance the vehicles come closer than r.** Holds: robots {none.pair[0]} "
        f"and {none.pair[1]} come within {none.d_min:.3f} m at t = {none.t_min:.3f} s.",
        f"2. **With the nonsmooth switch (5-72) they do not.** Holds on this start: the closest "
        f"approach is {non.d_min:.3f} m. It is not a guarantee: on random starts every switch "
        "falls below r somewhere (tests/test_flocking.py, 8 seeded starts).",
        f"3. **The smooth switch (5-74) avoids collisions too.** Holds: {smo.d_min:.3f} m.",
        "4. **The nonsmooth switch pays with control spikes that the smooth one avoids.** Only "
        "in part. Every case starts with the same spike of robot 3, "
        + (f"{spike[0]:.1f} rad/s in every case" if f"{min(spike):.1f}" == f"{max(spike):.1f}"
           else f"{min(spike):.1f} to {max(spike):.1f} rad/s")
        + " at t = 0.014 s: it comes from chi(0) = (2, 1), as "
        "v2 scales with 1/|chi|² and chi passes near zero there, not from avoidance. Over the "
        f"run the smooth map's largest abs(v2) is {max(smo.v2_peak):.1f} rad/s against "
        f"{max(non.v2_peak):.1f} for (5-72), and its largest abs(dv2/dt) {max(smo.dv2_peak):.3g} "
        f"against {max(non.dv2_peak):.3g} rad/s²: lower, but of the same order, and it raises "
        f"robot 3's peak ({smo.v2_peak[2]:.1f} against {non.v2_peak[2]:.1f} rad/s). (5-72) is "
        "already a continuous ramp from r to R and (5-74) is steeper in mid-zone, so neither is "
        "free of spikes. The spikes the thesis describes are a hard on/off switch's: at R it "
        f"reaches abs(v2) = {max(hard.v2_peak):.1f} rad/s and abs(dv2/dt) = "
        f"{max(hard.dv2_peak):.3g} rad/s², {max(hard.dv2_peak) / max(smo.dv2_peak):.0f} times "
        "the smooth map's (v2 jumps there within a step: that figure is the jump over the 1 ms "
        "step, and it moves by some 15 % with where the jump falls).",
        f"5. **A malfunctioning follower** (robot 2 stopped from 5 s to 8 s, smooth switch): from "
        f"t = 5 s on the closest approach is {_late(mal)[0]:.3f} m (robots {_late(mal)[1][0]} and "
        f"{_late(mal)[1][1]}), against {_late(smo)[0]:.3f} m without the fault: inside R, above "
        "r. While it stands its law winds up: the reference runs away from it and it is "
        f"commanded up to {mal.v1_peak[1]:.1f} m/s (at t = {_peak_t(mal, 'v1_2'):.2f} s; at most "
        f"{smo.v1_peak[1]:.1f} m/s without the fault), {_at(mal, 'v1_2', 7.999):.1f} m/s when it "
        "is released at 8 s, as the circling formation comes round to it again.",
        "",
        "## Figures",
        "",
        "Each figure: the three pair distances with the r and R lines (as the seed's Figures 5-6",
        "to 5-8), then v1 and v2 per robot.",
        "",
        *(f"- {r.title}: ![{r.title}]({r.key}.png)" for r in results),
        "",
    ]
    (out / "README.md").write_text("\n".join(lines), encoding="utf-8")
