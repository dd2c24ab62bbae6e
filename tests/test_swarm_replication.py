"""docs/replications/swarm (``vcl replicate swarm``) states only what an independent closed loop
shows: tests/_swarm_reference.py (plain NumPy, sharing no code with the lab) under scipy's DOP853,
sampled on the report's 1 ms grid; the stopped follower is that model with robot 2's pose held
from 5 s to 8 s."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from _swarm_reference import rhs, z0
from scipy.integrate import solve_ivp

REPORT = Path(__file__).resolve().parent.parent / "docs" / "replications" / "swarm"
KIND = {"none": "none", "nonsmooth": "nonsmooth", "smooth": "smooth", "hard": "hard",
        "malfunction": "smooth"}
T = np.round(np.arange(0, 10001) * 1e-3, 9)


def _results() -> dict[str, dict]:
    return {r["key"]: r for r in json.loads((REPORT / "results.json").read_text("utf-8"))}


@cache
def reference(key: str) -> dict[str, np.ndarray]:
    """Distances, v1 and v2 per robot on the 1 ms grid from DOP853 (in pieces at the fault's
    start and end, where the stopped robot's equations change)."""
    kind = KIND[key]
    stop = (5.0, 8.0) if key == "malfunction" else None

    def f(t, z):
        dz = rhs(t, z, kind)
        if stop and stop[0] <= t < stop[1]:
            dz[3:6] = 0.0  # robot 2 stands; its law (chi) runs on
        return dz

    edges = [0.0, *(stop or ()), 10.0]
    z, zs = z0(), []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        on = (T >= a) & ((T < b) if b < 10.0 else (T <= b))
        sol = solve_ivp(f, (a, b), z, method="DOP853", rtol=1e-11, atol=1e-12,
                        dense_output=True, max_step=1e-3 if kind == "hard" else np.inf)
        zs.append(sol.sol(T[on]))
        z = sol.y[:, -1]
    Z = np.hstack(zs)
    out = {}
    for a, b in ((1, 2), (1, 3), (2, 3)):
        out[f"d{a}{b}"] = np.hypot(Z[3 * a - 3] - Z[3 * b - 3], Z[3 * a - 2] - Z[3 * b - 2])
    v2 = np.array([rhs(t, Z[:, k], kind)[[2, 5, 8]] for k, t in enumerate(T)]).T
    for i in (1, 2, 3):
        out[f"v1_{i}"] = np.hypot(Z[9 + 2 * (i - 1)], Z[10 + 2 * (i - 1)])
        out[f"v2_{i}"] = v2[i - 1]
    return out


@pytest.mark.parametrize("key", list(KIND))
def test_each_case_against_dop853(key):
    got, ref = _results()[key], reference(key)
    d = np.vstack([ref["d12"], ref["d13"], ref["d23"]])
    k_pair, k_t = np.unravel_index(int(np.argmin(d)), d.shape)
    tol = 2e-3 if key == "hard" else 1e-5  # RK4 across the hard switch's jumps is first order
    assert got["d_min"] == pytest.approx(d.min(), abs=tol)
    assert tuple(got["pair"]) == ((1, 2), (1, 3), (2, 3))[k_pair]
    assert got["t_min"] == pytest.approx(T[k_t], abs=2e-3)
    assert got["below_r"] == bool(d.min() < 0.3)
    # The hard switch makes v2 jump within a step: its peaks depend on where the jump falls,
    # so the two integrators agree only to some per cent there.
    rel = {"v2": 0.05, "v1": 0.02, "dv2": 0.25} if key == "hard" else \
        {"v2": 1e-3, "v1": 1e-3, "dv2": 0.02}
    for i in (1, 2, 3):
        v2 = ref[f"v2_{i}"]
        dv2 = np.abs(np.diff(v2)) / 1e-3
        assert got["v2_peak"][i - 1] == pytest.approx(np.abs(v2).max(), rel=rel["v2"])
        assert got["v1_peak"][i - 1] == pytest.approx(ref[f"v1_{i}"].max(), rel=rel["v1"])
        assert got["dv2_peak"][i - 1] == pytest.approx(dv2.max(), rel=rel["dv2"])


def test_the_report_states_the_measured_figures():
    text = (REPORT / "README.md").read_text("utf-8")
    res = _results()
    for r in res.values():
        assert f"{r['d_min']:.3f} m, robots {r['pair'][0]} and {r['pair'][1]}, " \
               f"t = {r['t_min']:.3f} s | {'yes' if r['below_r'] else 'no'} |" in text
        assert " | " + ", ".join(f"{v:.1f}" for v in r["v2_peak"]) + " | " in text
    none, non, smo, hard, mal = (res[k] for k in KIND)
    assert none["below_r"] and not non["below_r"] and not smo["below_r"] and not hard["below_r"]
    # claim 4: the chi(0) spike, the comparison of the maps and the hard switch's factor
    spike = reference("none")["v2_3"][14]
    assert f"{spike:.1f} rad/s in every case at t = 0.014 s" in text
    assert abs(spike - 149.6) < 0.05 and all(
        abs(reference(k)["v2_3"][14] - spike) < 0.05 for k in ("nonsmooth", "smooth", "hard"))
    assert max(smo["v2_peak"]) < max(non["v2_peak"]) and max(smo["dv2_peak"]) < max(
        non["dv2_peak"])
    assert smo["v2_peak"][2] > non["v2_peak"][2]
    factor = max(hard["dv2_peak"]) / max(smo["dv2_peak"])
    assert f"{factor:.0f} times the smooth map's" in text and factor > 5
    # claim 5: the stopped follower's closest approach after 5 s and its wind-up
    late = T >= 5.0
    near = min(reference("malfunction")[k][late].min() for k in ("d12", "d13", "d23"))
    assert f"from t = 5 s on the closest approach is {near:.3f} m" in text
    assert 0.3 < near < 0.5
    v1 = reference("malfunction")["v1_2"]
    assert f"commanded up to {v1.max():.1f} m/s (at t = {T[np.argmax(v1)]:.2f} s" in text
    assert f"{v1[7999]:.1f} m/s when it is released at 8 s" in text
    for key in KIND:
        assert (REPORT / f"{key}.png").stat().st_size > 10_000
