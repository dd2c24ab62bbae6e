"""The flocking law's per-robot arithmetic as vector operations (controllers/flocking/robots.py)
and the swarm's vector motion and derived outputs (plants/swarm.py), against the independent
NumPy closed loop of tests/_swarm_reference.py and NumPy's own figures, at many robots."""

from __future__ import annotations

import numpy as np
import pytest
from _swarm_reference import rhs

from vcl.registry import Registry

REG = Registry.discover()


@pytest.mark.parametrize("kind, avoid", [("none", 0), ("nonsmooth", 1), ("smooth", 2),
                                         ("hard", 3)])
@pytest.mark.parametrize("rotating, frame", [(True, "leader"), (True, "path"), (False, "path")])
def test_the_law_of_many_robots_is_the_reference_law_robot_by_robot(kind, avoid, rotating,
                                                                    frame):
    """Fourteen robots crowded on 3 x 3 m (many pairs within R) with their own offsets, chi and
    clock: every robot's v1, v2 and d(chi)/dt are the reference's."""
    n = 14
    rng = np.random.default_rng(avoid + 10 * rotating + (frame == "leader"))
    plant = REG.plant("swarm")({"N": n})
    cls = REG.controller("flocking")
    offsets = np.vstack([[0.0, 0.0], rng.uniform(-2, 2, (n - 1, 2))])
    params = {"avoid": avoid, "formation": int(rotating), "frame": int(frame == "leader"),
              **{f"d{k}_{i + 1}": float(offsets[i, k - 1]) for i in range(n) for k in (1, 2)}}
    ctrl = cls(params, plant, cls.structure_for(plant))
    for _ in range(3):
        t = float(rng.uniform(0, 10))
        poses = np.column_stack([rng.uniform(1, 4, (n, 2)), rng.uniform(-4, 4, n)])
        chi = rng.normal(0, 2, (n, 2))
        xc = np.concatenate([[t], np.column_stack([chi, np.zeros((n, 2))]).ravel()])
        u, _, dchi = (np.asarray(v).ravel() for v in ctrl.numeric()(
            xc, poses.ravel(), np.zeros(2), np.zeros(9), ctrl.param_vector()))
        want = rhs(t, np.concatenate([poses.ravel(), chi.ravel()]), kind=kind,
                   offsets=offsets, rotating=rotating, frame=frame)
        v1, v2 = u[0::2], u[1::2]
        got = np.column_stack([v1 * np.cos(poses[:, 2]), v1 * np.sin(poses[:, 2]), v2]).ravel()
        scale = 1 + np.abs(want).max()
        assert np.abs(got - want[: 3 * n]).max() < 1e-10 * scale
        assert np.abs(dchi - want[3 * n :]).max() < 1e-10 * scale


def test_the_closest_pair_is_the_first_of_equal_distances_as_numpy_argmin():
    """Robots on a square lattice (many pairs at the same closest distance) and strewn at
    random: d_min, its pair (the first in the order (1, 2), (1, 3), ..., (2, 3), ...) and the
    pairs below d_col are NumPy's."""
    rng = np.random.default_rng(5)
    for n, lattice in ((9, True), (9, False), (40, False), (2, False)):
        plant = REG.plant("swarm")({"N": n, "d_col": 0.7})
        if lattice:
            xy = np.array([(0.5 * (k % 3), 0.5 * (k // 3)) for k in range(n)])
        else:
            xy = rng.uniform(0, 4, (n, 2))
        x = np.column_stack([xy, rng.uniform(-3, 3, n)]).ravel()
        u = rng.normal(0, 1, 2 * n)
        g = np.asarray(plant.derive(0.0, x, u, np.zeros(9), plant.params), dtype=float).ravel()
        d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)
        i, j = np.triu_indices(n, 1)
        k = int(np.argmin(d[i, j]))
        names = [v.name for v in plant.derived]
        assert g[names.index("d_min")] == d[i, j].min()
        assert (g[names.index("i_min")], g[names.index("j_min")]) == (i[k] + 1, j[k] + 1)
        assert g[names.index("n_col")] == (d[i, j] < 0.7).sum()
        assert g[names.index("v1_peak")] == np.abs(u[0::2]).max()


def test_the_default_v_is_table_5_1_arms_up_to_9_robots_then_filled_in():
    """Up to 9 robots the V's arms (Table 5-1's (-0.5, -0.5), (-0.5, 0.5), a row each further
    pair); from 10 robots the V filled row by row: every place on the lattice of rows k with
    k + 1 places two spacings apart, the rows before the last full. The doc's distances: the
    arms would put robot 100 35 m from the leader (70 m/s at 2 rad/s), filled in 9 m (18 m/s),
    robot 200's farthest 13 m."""
    import math

    from controllers.flocking import DOC, default_offsets

    s = 0.5
    for n in range(1, 10):
        want = [(0.0, 0.0)] + [(-s * ((i + 1) // 2), s * ((i + 1) // 2) * (-1 if i % 2 else 1))
                               for i in range(1, n)]
        assert np.allclose(default_offsets(n, 0, s), want)
    for n in (10, 37, 100, 200):
        got = default_offsets(n, 0, s)
        rows = math.ceil((math.sqrt(8 * n + 1) - 3) / 2)  # (rows + 1) (rows + 2) / 2 >= n
        lattice = {(-s * k, s * (2 * j - k)) for k in range(rows + 1) for j in range(k + 1)}
        full = {p for p in lattice if p[0] > -s * rows}
        places = {(float(a), float(b)) for a, b in got}
        assert len(places) == n and places <= lattice and full <= places
        d = np.linalg.norm(got[:, None] - got[None], axis=-1) + 9 * np.eye(n)
        assert d.min() == pytest.approx(s * math.sqrt(2))
    arms_100 = math.hypot(s * 50, s * 50)
    far = {n: np.hypot(*default_offsets(n, 0, s).T).max() for n in (100, 200)}
    text = " ".join(DOC.split())
    assert (f"the last of 100 robots {arms_100:.0f} m from the leader" in text
            and f"at {2 * arms_100:.0f} m/s" in text)
    assert f"100 robots is {far[100]:.0f} m away ({2 * far[100]:.0f} m/s)" in text
    assert f"of 200 robots {far[200]:.0f} m" in text


def test_the_neighbours_within_reach_that_architecture_md_states():
    """Within the smooth switch's reach at Table 5-1's r and R (1.04 m): up to 8 others of a
    robot in the default V of 100 robots, 12 in a grid at 0.5 m; the lists' 45 N numbers
    (docs/architecture.md, docs/figures.md)."""
    from pathlib import Path

    from controllers.flocking import default_offsets, pairs

    reach = pairs.reach(2, 0.3, 0.5)
    most = {}
    for name, shape in (("V", 0), ("grid", 2)):
        o = default_offsets(100, shape, 0.5)
        d = np.linalg.norm(o[:, None] - o[None], axis=-1)
        most[name] = int(((d < reach).sum(axis=1) - 1).max())
    assert most == {"V": 8, "grid": 12}
    docs = Path(__file__).resolve().parents[1] / "docs"
    text = " ".join((docs / "architecture.md").read_text(encoding="utf-8").split())
    assert (f"up to {most['V']} a robot in the default V filled in, {most['grid']} in a grid "
            "at 0.5 m") in text
    per = (pairs.chunk_size(200) - 3) // 200
    assert pairs.chunk_size(100) == per * 100 + 3 and f"the lists, {per} N numbers" in text
    figures = " ".join((docs / "figures.md").read_text(encoding="utf-8").split())
    assert f"has up to {most['V']} others within the smooth switch's reach" in figures
    assert f"a grid at 0.5 m has {most['grid']} within it" in figures
    assert f"(the neighbour lists: {per} N numbers)" in figures
    assert f"{reach:.2f} m at Table 5-1's r and R" in figures
