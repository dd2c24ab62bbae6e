"""A lab's checks: specifications on the run's response to a scenario's step, judged live.

Each check looks at the samples from ``after`` (the scenario's step time) to ``until`` (or the
run's last sample). The response starts from the PV at ``after`` and heads for the set point
after the step: overshoot, offset and the settling band are per cent of that change
(python-control's `step_info` makes the same definitions relative to the final value, which is
the set point once a loop with integral action has settled). A check is

* **met** or **not met** once it can be judged, with the margin (how much to spare, or how far
  off), and "(so far)" in its text while later samples may still change the verdict;
* **pending** while it cannot be yet (the run has not reached the step, or has not settled but
  still may in time).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .model import CheckSpec

if TYPE_CHECKING:
    from ..engine import Simulation

__all__ = ["CheckResult", "Response", "evaluate", "response_of", "check_run", "UNITS"]

#: The unit each metric is stated in.
UNITS = {"overshoot": "%", "settling_time": "s", "rise_time": "s", "offset": "%", "iae": "",
         "itae": "", "mv_limit": ""}
_NAMES = {"overshoot": "Overshoot", "settling_time": "Settling time", "rise_time": "Rise time",
          "offset": "Offset", "iae": "IAE", "itae": "ITAE", "mv_limit": "No MV limit hit"}


@dataclass(frozen=True)
class Response:
    """The samples of one loop from a check's start: time, PV, set point, MV and its limits."""

    t: np.ndarray
    y: np.ndarray
    r: np.ndarray
    u: np.ndarray
    u_min: float = -math.inf
    u_max: float = math.inf
    now: float = 0.0  # the run's time (the last sample may be older when nothing is recorded)


@dataclass(frozen=True)
class CheckResult:
    """One check judged: ``status`` is "met", "not met" or "pending"; ``margin`` is the limit
    minus the value for a maximum (the value minus the limit for a minimum): > 0 to spare."""

    label: str
    metric: str
    status: str
    value: float | None
    limit: float | None
    bound: str  # "max" or "min" ("" for mv_limit)
    margin: float | None
    unit: str
    text: str

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _fmt(v: float) -> str:
    return f"{v:.3g}"


def _settling(t: np.ndarray, dev: np.ndarray, band: float) -> float | None:
    """Time from t[0] after which |dev| stays within ``band`` (None: outside at the end)."""
    outside = np.flatnonzero(np.abs(dev) > band)
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == len(t) - 1:
        return None
    return float(t[last + 1] - t[0])


def _cross(t: np.ndarray, frac: np.ndarray, level: float) -> float | None:
    hit = np.flatnonzero(frac >= level)
    if hit.size == 0:
        return None
    k = int(hit[0])
    if k == 0:
        return float(t[0])
    # Linear interpolation between the samples around the crossing.
    f0, f1 = frac[k - 1], frac[k]
    return float(t[k - 1] + (level - f0) / (f1 - f0) * (t[k] - t[k - 1]))


def _measure(spec: CheckSpec, rs: Response) -> tuple[float | None, bool]:
    """(value, done): the metric (None: not measurable yet), and whether the check's window
    has ended (``until`` reached), so that later samples cannot change it."""
    t, y, r, u = rs.t, rs.y, rs.r, rs.u
    done = spec.until is not None and rs.now >= spec.until
    if spec.metric == "mv_limit":
        hit = False
        for limit, side in ((rs.u_min, -1.0), (rs.u_max, 1.0)):
            if math.isfinite(limit):
                tol = 1e-9 * max(1.0, abs(limit))
                hit = hit or bool(np.any(side * (u - limit) >= -tol))
        return (1.0 if hit else 0.0), done
    r1 = float(r[-1])
    step = r1 - float(y[0])
    if abs(step) < 1e-12:
        return None, done
    dev = (y - r1) / step  # 0 at the set point, -1 at the start
    if spec.metric == "overshoot":
        return 100.0 * max(0.0, float(np.max(dev))), done
    if spec.metric == "offset":
        return 100.0 * abs(float(dev[-1])), done
    if spec.metric == "settling_time":
        ts = _settling(t, dev, spec.band)
        return (ts if ts is not None else None), done
    if spec.metric == "rise_time":
        frac = 1.0 + dev  # 0 at the start, 1 at the set point
        t10, t90 = _cross(t, frac, 0.1), _cross(t, frac, 0.9)
        return (None if t10 is None or t90 is None else t90 - t10), done
    e = np.abs(r - y)
    if spec.metric == "iae":
        return float(np.trapezoid(e, t)), done
    # itae: the error weighted by the time since the step
    return float(np.trapezoid((t - t[0]) * e, t)), done


def _judge(spec: CheckSpec, rs: Response | None) -> CheckResult:
    label = spec.label or _NAMES[spec.metric]
    unit = UNITS[spec.metric]
    bound = "max" if spec.max is not None else "min" if spec.min is not None else ""
    limit = spec.max if spec.max is not None else spec.min
    u = f" {unit}" if unit and unit != "%" else unit

    def result(status: str, value: float | None, text: str) -> CheckResult:
        margin = None
        if value is not None and limit is not None:
            margin = (limit - value) if bound == "max" else (value - limit)
        return CheckResult(label, spec.metric, status, value, limit, bound, margin, unit, text)

    if rs is None or rs.t.size < 2:
        return result("pending", None, f"waits for the run to pass t = {_fmt(spec.after)} s")
    value, done = _measure(spec, rs)
    if spec.metric == "mv_limit":
        hit = value == 1.0
        if hit:
            return result("not met", value, "an MV limit was hit")
        return result("met" if done else "pending", value,
                      "no MV limit hit" + ("" if done else " so far"))
    want = f"{'≤' if bound == 'max' else '≥'} {_fmt(limit)}{u}"  # type: ignore[arg-type]
    elapsed = rs.now - float(rs.t[0])
    if value is None:
        if spec.metric == "settling_time" and bound == "max" and elapsed > limit:  # type: ignore[operator]
            return result("not met", None, f"not settled within {_fmt(limit)}{u} "  # type: ignore[arg-type]
                          f"({_fmt(elapsed)} s so far); wanted {want}")
        return result("pending", None, "not measurable yet" if spec.metric != "settling_time"
                      else "not settled yet")
    ok = value <= limit if bound == "max" else value >= limit  # type: ignore[operator]
    # Final: later samples cannot change the verdict. A measure that only grows (overshoot,
    # IAE, ITAE, the settling time: the last exit from the band) over its maximum stays over
    # it; a rise time once measured stays; anything else is judged so far until ``until``.
    growing = spec.metric in ("overshoot", "iae", "itae", "settling_time") and bound == "max"
    final = done or (growing and not ok) or spec.metric == "rise_time"
    text = f"{_fmt(value)}{u}, wanted {want}" + ("" if final else " (so far)")
    return result("met" if ok else "not met", value, text)


def evaluate(specs: Sequence[CheckSpec], responses: Sequence[Response | None]) -> list[CheckResult]:
    """Judge each spec on its response (None: the run has not reached the spec's start)."""
    return [_judge(s, r) for s, r in zip(specs, responses, strict=True)]


def response_of(sim: Simulation, spec: CheckSpec) -> Response | None:
    """The samples a check judges, from a simulation (a snapshot: this reads its history)."""
    from ..engine import loop_names

    cvs = list(sim.structure.cvs)
    pv = spec.pv if spec.pv in cvs else cvs[0]
    k = cvs.index(pv)
    r_col = loop_names(sim.structure)[k][0]
    mv = next((m for m, c in sim.loops if c == pv), sim.structure.mvs[0])
    t1 = spec.until if spec.until is not None else math.inf
    cols, data = sim.history.snapshot().window(spec.after, t1, 1 << 40)
    if data.shape[0] < 2 or any(c not in cols for c in ("t", pv, r_col, mv)):
        return None
    col = {c: j for j, c in enumerate(cols)}
    t, y, r, u = (data[:, col[c]] for c in ("t", pv, r_col, mv))
    keep = np.isfinite(y) & np.isfinite(r)  # r is empty in Manual: only the closed loop counts
    if keep.sum() < 2:
        return None
    params = sim.controller.params
    return Response(t[keep], y[keep], r[keep], u[keep],
                    float(params.get("u_min", -math.inf)), float(params.get("u_max", math.inf)),
                    now=min(sim.t, t1))


def check_run(sim: Simulation, specs: Sequence[CheckSpec]) -> list[CheckResult]:
    """Every check of a lab on a simulation's run (a snapshot: called from a worker)."""
    return evaluate(specs, [response_of(sim, s) for s in specs])
