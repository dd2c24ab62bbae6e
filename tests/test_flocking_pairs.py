"""The flocking law's culled pair sums (controllers/flocking/pairs.py): only the pairs on a
chunk's neighbour lists are summed, and the result must be that of every pair. Checked against
an independent NumPy closed loop (every pair, tests/_swarm_reference.py) stepped by a NumPy RK4,
and, on random configurations, against the same function's sum over every pair, to the bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _swarm_reference import rhs

from controllers.flocking import default_offsets, pairs
from vcl.engine import Simulation
from vcl.registry import Registry

REG = Registry.discover()


def rk4(z: np.ndarray, seconds: float, dt: float, **kw) -> np.ndarray:
    """NumPy's RK4 of the reference closed loop; the poses after every step."""
    out = []
    for k in range(round(seconds / dt)):
        t = k * dt
        k1 = rhs(t, z, **kw)
        k2 = rhs(t + dt / 2, z + dt / 2 * k1, **kw)
        k3 = rhs(t + dt / 2, z + dt / 2 * k2, **kw)
        k4 = rhs(t + dt, z + dt * k3, **kw)
        z = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(z.copy())
    return np.array(out)


@pytest.mark.parametrize("kind, avoid", [("smooth", 2), ("nonsmooth", 1)])
def test_eight_robots_from_a_random_start_match_every_pair_summed_in_numpy(kind, avoid):
    """Eight robots strewn at random close into a V: pairs come within R and leave it again,
    the lists change from chunk to chunk, and the run is that of every pair to 1e-9 m."""
    n, seconds = 8, 2.0
    sim = Simulation(REG.plant("swarm")({"N": n, "start": 2, "seed": 4}),
                     REG.controller("flocking")({"bumpless": 0, "avoid": avoid}))
    poses = sim.x.reshape(n, 3).copy()
    sim.set_mode("auto")
    prog = sim.wiring().program
    levels, culled = [], 0
    for _ in range(round(seconds / 0.05)):
        q = prog.chunk(sim._z(), sim._params(), 0.05)
        levels.append(q[-1])
        nb = q[: n * pairs.capacities(n)[-1]].reshape(-1, n).T
        culled += sum(n - 1 - len(set(row) - {i}) for i, row in enumerate(nb)) if q[-1] else 0
        sim.advance(50)
    cols, data = sim.history.table()
    ref = rk4(np.concatenate([poses.ravel(), np.tile([2.0, 1.0], n)]), seconds, 1e-3,
              kind=kind, offsets=default_offsets(n, 0, 0.5))
    # The history's row at t = k dt is the state after k steps.
    t = data[:, 0]
    steps = np.round(t / 1e-3).astype(int)
    keep = steps >= 1
    err = max(np.abs(data[keep, cols.index(f"x{c}_{i + 1}")]
                     - ref[steps[keep] - 1, 3 * i + c - 1]).max()
              for i in range(n) for c in (1, 2))
    assert err < 1e-9
    # The lists were used (most chunks), and they left pairs out.
    assert np.mean(np.array(levels) > 0) > 0.5 and culled > 0
    # Pairs entered R and left it during the run.
    xy = np.stack([ref[:, 3 * i : 3 * i + 2] for i in range(n)], axis=1)
    d = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
    inside = d < 0.5
    iu = np.triu_indices(n, 1)
    entered = (~inside[:-1] & inside[1:])[:, iu[0], iu[1]].any()
    left = (inside[:-1] & ~inside[1:])[:, iu[0], iu[1]].any()
    assert entered and left


@pytest.mark.parametrize("kind", [1, 2, 3])
def test_each_switch_is_exactly_zero_from_its_reach(kind):
    import casadi as ca

    for r, R in ((0.3, 0.5), (0.1, 2.0), (1.0, 1.01), (0.0, 0.5)):
        rho = pairs.reach(kind, r, R)
        d = np.array([rho, rho * (1 + 1e-9), rho + 1.0, 10 * rho])
        s, _ = pairs.scaled_sigma(kind, ca.DM(d), r, R)
        assert np.all(np.asarray(ca.evalf(s)).ravel() == 0.0)
        # ... and not before it (the reach is not needlessly far).
        s_in, _ = pairs.scaled_sigma(kind, ca.DM([min(r + 0.9 * (R - r), 0.99 * rho)]), r, R)
        assert float(ca.evalf(s_in)) > 0
    assert pairs.reach(2, 0.3, 0.5) == pytest.approx(0.4 + 10 * 0.2 / math.pi)


@pytest.mark.parametrize("kind", [1, 2, 3])
def test_culled_sums_equal_every_pair_to_the_bit_on_random_configurations(kind):
    """Random crowds, speeds and stages within the chunk, robots within their margins or
    some strayed beyond (then every pair is summed): the push is the full sum's, bit for bit."""
    rng = np.random.default_rng(7)
    r, R = 0.3, 0.5
    seen = set()
    for trial in range(60):
        n = int(rng.choice([2, 5, 13, 60]))
        f = pairs.push_function(n, kind, 1)
        side = float(rng.choice([1.0, 4.0, 15.0]))
        pos = rng.uniform(0, side, (n, 2))
        vel = rng.normal(0, 3, (n, 2))
        margin = rng.uniform(0.005, 0.1, n)
        seconds = 0.05
        chunk = pairs.neighbours(pos, vel, margin, pairs.reach(kind, r, R), 1.0, seconds)
        tau = rng.uniform(0, seconds)
        off = rng.normal(size=(n, 2))
        off *= (rng.uniform(0, 1, n) * margin / np.linalg.norm(off, axis=1))[:, None]
        if trial % 5 == 4:
            off[rng.integers(n)] *= 3 / rng.uniform(0.3, 1)  # one robot strays
        at = pos + vel * tau + off
        obs = [2.0, 2.0, 0.5 if trial % 2 else 0.0, 1.0]
        q = chunk.vector()
        out = f(at[:, 0], at[:, 1], 1.0 + tau, q, r, R, obs)
        q_every = q.copy()
        q_every[-1] = 0
        full = f(at[:, 0], at[:, 1], 1.0 + tau, q_every, r, R, obs)
        for a, b in zip(out, full, strict=True):
            assert np.array_equal(np.asarray(a), np.asarray(b))
        seen.add(chunk.level)
    assert {0, 1}.issubset(seen) and len(seen) >= 3


def test_the_sum_over_every_pair_is_the_textbook_sum():
    """Level 0 against a plain double loop of (5-70)'s push, smooth switch."""
    rng = np.random.default_rng(3)
    n, r, R = 9, 0.3, 0.5
    pos = rng.uniform(0, 2, (n, 2))
    f = pairs.push_function(n, 2, 1)
    p1, p2 = f(pos[:, 0], pos[:, 1], 0.0, np.zeros(pairs.chunk_size(n)), r, R, [0, 0, 0, 1])
    want = np.zeros((n, 2))
    for i in range(n):
        for j in range(n):
            if i != j:
                dv = pos[i] - pos[j]
                d = np.hypot(*dv)
                want[i] += (0.5 + 0.5 * np.tanh(np.pi * (R + r - 2 * d) / (R - r))) * dv / d**2
    got = np.column_stack([np.asarray(p1).ravel(), np.asarray(p2).ravel()])
    assert np.abs(got - want).max() < 1e-12 * max(1.0, np.abs(want).max())


def test_the_lists_hold_exactly_the_pairs_whose_straight_paths_come_within_reach():
    """`pairs.neighbours` against a plain double loop: robot j is on i's list when the closest
    approach of their straight paths over the chunk (sampled at 2001 instants) is within reach
    plus both margins, and not when it stays beyond (0.1 % either side: the sampling's
    resolution)."""
    rng = np.random.default_rng(11)
    T, reach = 0.05, 1.04
    ts = np.linspace(0, T, 2001)
    levels = set()
    for _ in range(12):
        n = int(rng.choice([2, 7, 30]))
        pos = rng.uniform(0, 4, (n, 2))
        vel = rng.normal(0, 10, (n, 2))
        margin = rng.uniform(0, 0.2, n)
        chunk = pairs.neighbours(pos, vel, margin, reach, 0.0, T)
        levels.add(chunk.level)
        for i in range(n):
            got = set(chunk.nb[i].tolist()) - {i} if chunk.level else set(range(n)) - {i}
            for j in set(range(n)) - {i}:
                d = np.hypot(*(pos[i] - pos[j] + np.outer(ts, vel[i] - vel[j])).T).min()
                cut = reach + margin[i] + margin[j]
                if d < cut * 0.999:
                    assert j in got, (i, j)
                elif d > cut * 1.001 and chunk.level:
                    assert j not in got, (i, j)
    assert len(levels - {0}) >= 2


def test_a_settled_formation_keeps_every_robot_within_its_margin():
    """30 robots in the default V (filled in), settled: over 1 s every chunk has lists, and every
    recorded pose stays within its robot's margin of the straight path the lists were made for
    (so no RK stage falls back on every pair there)."""
    n = 30
    sim = Simulation(REG.plant("swarm")({"N": n}), REG.controller("flocking")())
    sim.set_mode("auto")
    sim.advance(5000)
    prog = sim.wiring().program
    k = n * pairs.capacities(n)[-1]
    for _ in range(20):
        t0 = sim.t
        q = prog.chunk(sim._z(), sim._params(), 0.05)
        assert q[-1] > 0
        p0, v0 = q[k : k + 2 * n].reshape(2, n).T, q[k + 2 * n : k + 4 * n].reshape(2, n).T
        m2 = q[k + 4 * n : k + 5 * n]
        rows = sim.advance(50)
        cols = sim.history.columns
        for row in rows:
            xy = np.column_stack([row[[cols.index(f"x{c}_{i + 1}") for i in range(n)]]
                                  for c in (1, 2)])
            off = xy - (p0 + (row[0] - t0) * v0)
            assert ((off**2).sum(axis=1) <= m2).all()
        xy = sim.x.reshape(n, 3)[:, :2]
        assert (((xy - (p0 + 0.05 * v0)) ** 2).sum(axis=1) <= m2).all()
