"""The swarm plant (plants/swarm.py) against analytic unicycle motion and NumPy's own figures."""

from __future__ import annotations

import numpy as np
import pytest

from vcl.engine import Simulation
from vcl.registry import Registry
from vcl.signals import Signal

REG = Registry.discover()


def manual(params: dict, biases: dict, steps: int) -> tuple[list[str], np.ndarray, Simulation]:
    sim = Simulation(REG.plant("swarm")(params), REG.controller("pid")())
    for mv, value in biases.items():
        sim.set_bias(mv, value)
    sim.advance(steps)
    cols, data = sim.history.table()
    return cols, data, sim


def test_a_robot_at_constant_speed_and_turn_rate_drives_a_circle():
    v, w = 1.5, 0.75
    cols, data, _ = manual({"N": 1}, {"v1_1": v, "v2_1": w}, 4000)
    t = data[:, 0]
    # From (3, 2) heading 0 (Table 5-1's leader): a circle of radius v/w about (3, 2 + v/w).
    x = 3 + v / w * np.sin(w * t)
    y = 2 + v / w * (1 - np.cos(w * t))
    assert np.allclose(data[:, cols.index("x1_1")], x, atol=1e-9)
    assert np.allclose(data[:, cols.index("x2_1")], y, atol=1e-9)
    assert np.allclose(data[:, cols.index("x3_1")], w * t, atol=1e-9)


def test_limits_clip_the_speed_and_count_the_clipped_robots():
    params = {"N": 2, "limits": 1, "v_max": 0.5, "w_max": 10.0}
    cols, data, _ = manual(params, {"v1_1": 2.0, "v1_2": 0.2}, 1000)
    t = data[:, 0]
    assert np.allclose(data[:, cols.index("x1_1")], 3 + 0.5 * t, atol=1e-9)
    assert np.allclose(data[:, cols.index("x1_2")], 2 + 0.2 * t, atol=1e-9)
    assert np.all(data[:, cols.index("n_sat")] == 1)
    assert np.allclose(data[:, cols.index("v1_peak")], 2.0)  # the commanded value


@pytest.mark.parametrize("kind, motion", [(0, "still"), (1, "spin"), (2, "straight"),
                                          (3, "carried")])
def test_a_malfunctioning_robot_disobeys_for_the_set_time(kind, motion):
    params = {"N": 2, "fault_robot": 2, "fault_kind": kind, "fault_start": 1.0,
              "fault_for": 1.0, "fault_w": 3.0, "fault_v": 0.4, "fx": 2.0, "fy": 3.0,
              "carry_rate": 5.0}
    cols, data, _ = manual(params, {"v1_1": 0.1, "v1_2": 0.1, "v2_2": 0.0}, 3000)
    t = data[:, 0]
    x, y, th = (data[:, cols.index(f"x{k}_2")] for k in (1, 2, 3))
    during = (t > 1.0) & (t < 2.0)
    # The fault switches on at a time inside f: the RK stage at t = 1 already sees it, so the
    # step before the start moves by a sixth of a step's worth of the fault (<= 1e-3 here).
    at = np.searchsorted(t, 1.0)
    if motion == "still":
        assert np.allclose(x[during], x[at]) and np.allclose(th[during], 0)
    elif motion == "spin":
        assert np.allclose(x[during], x[at])
        assert np.allclose(th[during], 3.0 * (t[during] - 1), atol=1e-3)
    elif motion == "straight":
        assert np.allclose(x[during], x[at] + 0.4 * (t[during] - 1), atol=1e-3)
    else:  # carried: first-order approach to (2, 3)
        s = t[during] - 1
        assert np.allclose(x[during], 2 + (x[at] - 2) * np.exp(-5 * s), atol=1e-3)
        assert np.allclose(y[during], 3 + (y[at] - 3) * np.exp(-5 * s), atol=1e-3)
    after = t > 2.0
    # Robot 1 never malfunctions; robot 2 obeys again afterwards (0.1 m/s along its heading).
    assert np.allclose(np.diff(data[:, cols.index("x1_1")]), 0.1 * 0.01, atol=1e-9)
    dx = np.diff(x[after]) / 0.01
    dy = np.diff(y[after]) / 0.01
    assert np.allclose(np.hypot(dx, dy), 0.1, atol=1e-6)


def test_the_derived_outputs_match_numpy_on_the_recorded_poses():
    params = {"N": 6, "start": 2, "seed": 4, "d_col": 1.0}
    rng = np.random.default_rng(0)
    biases = {f"v{k}_{i}": rng.uniform(-1, 1) for i in range(1, 7) for k in (1, 2)}
    cols, data, sim = manual(params, biases, 2000)
    sim.set_signal("disturbance:o1_x", Signal("constant", offset=3.0))
    sim.set_signal("disturbance:o1_y", Signal("constant", offset=2.0))
    sim.set_signal("disturbance:o1_r", Signal("constant", offset=1.5))
    sim.advance(500)
    cols, data = sim.history.table()
    xy = np.stack([data[:, [cols.index(f"x1_{i}") for i in range(1, 7)]],
                   data[:, [cols.index(f"x2_{i}") for i in range(1, 7)]]], axis=-1)
    d = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
    iu = np.triu_indices(6, 1)
    pair = d[:, iu[0], iu[1]]
    k = pair.argmin(axis=1)
    assert np.allclose(data[:, cols.index("d_min")], pair.min(axis=1), atol=1e-12)
    assert np.array_equal(data[:, cols.index("i_min")], iu[0][k] + 1)
    assert np.array_equal(data[:, cols.index("j_min")], iu[1][k] + 1)
    assert np.array_equal(data[:, cols.index("n_col")], (pair < 1.0).sum(axis=1))
    c = xy.mean(axis=1)
    assert np.allclose(data[:, cols.index("cx")], c[:, 0])
    spread = np.sqrt(((xy - c[:, None, :]) ** 2).sum(-1).mean(1))
    assert np.allclose(data[:, cols.index("spread")], spread)
    hit = (np.linalg.norm(xy - [3.0, 2.0], axis=-1) < 1.5).sum(axis=1)
    late = data[:, 0] >= 2.0
    assert np.array_equal(data[late, cols.index("n_hit")], hit[late])
    assert np.all(data[~late, cols.index("n_hit")] == 0)  # the radius was 0 before


def test_a_large_swarm_records_every_pose_but_only_the_first_inputs():
    plant = REG.plant("swarm")({"N": 20})
    recorded = {v.name for g in (plant.states, plant.inputs) for v in g if v.recorded}
    assert {f"x1_{i}" for i in range(1, 21)} <= recorded
    assert "v1_10" in recorded and "v1_11" not in recorded
    small = REG.plant("swarm")({"N": 20, "record": 0})
    assert not any(v.recorded for v in small.states[30:])
    everything = REG.plant("swarm")({"N": 20, "record": 2})
    assert all(v.recorded for v in (*everything.states, *everything.inputs))


def test_table_5_1_start_and_one_robot_has_no_pair_outputs():
    plant = REG.plant("swarm")({"N": 3})
    assert np.allclose(plant.x0(), [3, 2, 0, 2, 2, 0, 3.5, 2.5, 0])
    one = REG.plant("swarm")({"N": 1})
    assert "d_min" not in [v.name for v in one.derived]


def test_all_as_robot_1_drives_every_robot_with_one_pair_of_inputs():
    cols, data, _ = manual({"N": 3, "same": 1}, {"v1_1": 0.5, "v2_1": 0.0, "v1_3": 9.0}, 1000)
    t = data[:, 0]
    for i, x0 in ((1, 3.0), (2, 2.0), (3, 3.5)):  # Table 5-1's start, all heading along x
        assert np.allclose(data[:, cols.index(f"x1_{i}")], x0 + 0.5 * t, atol=1e-9)
    assert np.allclose(data[:, cols.index("v1_3")], 9.0)  # its own input is recorded, unused
