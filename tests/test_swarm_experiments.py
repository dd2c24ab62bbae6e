"""The figures quoted in the chapter 5 experiments (templates/experiments/3x_swarm_*.md), each
measured on the engine with the page's settings and read from the record as a student would."""

from __future__ import annotations

import numpy as np
import pytest

from vcl.docs_render import experiments_dir
from vcl.engine import Simulation
from vcl.registry import Registry

REG = Registry.discover()


def _text(stem: str) -> str:
    return (experiments_dir() / f"{stem}.md").read_text(encoding="utf-8")


def _table_run(seconds: float, plant: dict | None = None, **ctrl) -> Simulation:
    sim = Simulation(REG.plant("swarm")({"N": 3, **(plant or {})}),
                     REG.controller("flocking")({"bumpless": 0, **ctrl}))
    sim.set_mode("auto")
    sim.advance(round(seconds * 1000))
    return sim


def _closest(sim: Simulation, after: float = 0.0) -> tuple[float, float, set[float]]:
    cols, data = sim.history.table()
    t, d = data[:, 0], data[:, cols.index("d_min")]
    d = np.where(t >= after, d, np.inf)
    k = int(np.argmin(d))
    return float(d[k]), float(t[k]), {data[k, cols.index("i_min")], data[k, cols.index("j_min")]}


def _slot_error(sim: Simulation, i: int, offset: tuple[float, float], rotating: bool):
    """Distance of robot i from its place: the circle about (2, 2), the offset turned by robot
    1's heading (5-51) when rotating."""
    cols, data = sim.history.table()
    t = data[:, 0]
    P = np.column_stack([2 + np.cos(2 * t), 2 + np.sin(2 * t)])
    th = data[:, cols.index("x3_1")] if rotating else np.zeros_like(t)
    d1, d2 = offset
    D = np.column_stack([d1 * np.cos(th) - d2 * np.sin(th), d2 * np.cos(th) + d1 * np.sin(th)])
    x = np.column_stack([data[:, cols.index(f"x1_{i}")], data[:, cols.index(f"x2_{i}")]])
    return t, np.linalg.norm(x - P - D, axis=1), cols, data


def test_collisions_and_the_switches():
    text = _text("30_swarm_collisions")
    d, t, pair = _closest(_table_run(3.0, avoid=0))
    assert d == pytest.approx(0.22, abs=0.01) and pair == {1.0, 3.0} and t == pytest.approx(
        0.2, abs=0.05)
    assert "about 0.22 m, between robots 1 and 3, some 0.2 s after the start" in text
    for avoid, want, words in ((1, 0.34, "about 0.34 m (robots 1 and 2)"),
                               (2, 0.36, "(about 0.36 m)"), (3, 0.44, "(about 0.44 m)")):
        d, _, pair = _closest(_table_run(3.0, avoid=avoid))
        assert d == pytest.approx(want, abs=0.01) and d > 0.3, avoid
        assert words in text
    assert "some 150 rad/s 14 ms after the start" in text  # tests/test_flocking.py measures it


def test_a_follower_that_stops():
    text = _text("31_swarm_malfunction")
    sim = _table_run(14.0, {"fault_robot": 2, "fault_kind": 0, "fault_start": 5.0,
                            "fault_for": 3.0}, avoid=2)
    t, err, cols, data = _slot_error(sim, 2, (-0.5, -0.5), rotating=True)
    stopped = (t >= 5.0) & (t < 8.0)
    assert np.ptp(data[stopped, cols.index("x1_2")]) < 1e-9  # it does stand still
    assert data[stopped, cols.index("v1_peak")].max() == pytest.approx(16, abs=1)
    back = t[(t > 8.0) & (err < 0.01)][0]
    assert back == pytest.approx(10.3, abs=0.1)
    d, _, _ = _closest(sim, after=8.0)
    assert d == pytest.approx(0.44, abs=0.01) and 0.3 < d < 0.5
    assert "reaches about 16 m/s by t = 8 s" in text
    assert "within 1 cm of\nits place by about t = 10.3 s" in text
    assert "stays near 0.44 m" in text


def test_changing_the_formation_under_way():
    text = _text("32_swarm_formation_change")
    sim = _table_run(5.0, avoid=2)
    sim.set_controller_params({"formation": 0})
    sim.advance(3000)
    for i, off in ((2, (-0.5, -0.5)), (3, (-0.5, 0.5))):
        t, err, _, _ = _slot_error(sim, i, off, rotating=False)
        assert err[np.searchsorted(t, 5.0)] == pytest.approx(0.68, abs=0.01)
        settled = t[(t > 5.0) & (err >= 0.01)].max()
        assert settled == pytest.approx(5.6, abs=0.05)
    d, _, _ = _closest(sim, after=5.0)
    assert d == pytest.approx(0.64, abs=0.01)
    assert "about\n0.68 m from its new place" in text
    assert "about 0.6 s later (by\nt = 5.6 s)" in text
    assert "about 0.64 m" in text
