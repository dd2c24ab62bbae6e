"""The flocking law (controllers/flocking.py) on the swarm, against independent references:
the analytic circle, numpy's roots, an independent NumPy closed loop under scipy's DOP853,
and DESIGN.md section 4's reading of Table 5-1."""

from __future__ import annotations

import numpy as np
import pytest
from _swarm_reference import rhs, z0
from scipy.integrate import solve_ivp

from vcl.engine import EngineSettings, Simulation
from vcl.registry import Registry

REG = Registry.discover()
TABLE = {"bumpless": 0}  # Table 5-1: chi(0) = (2, 1), the defaults are its gains and radii


def run(n: int, params: dict, seconds: float, settings: EngineSettings | None = None,
        plant: dict | None = None, state: np.ndarray | None = None):
    sim = Simulation(REG.plant("swarm")({"N": n, **(plant or {})}),
                     REG.controller("flocking")(params), settings or EngineSettings())
    if state is not None:
        sim.set_state(state)
    sim.set_mode("auto")
    sim.advance(round(seconds / sim.settings.dt))
    cols, data = sim.history.table()
    return cols, data, sim


def col(cols, data, name):
    return data[:, cols.index(name)]


def test_one_robot_tracks_table_5_1_circle_to_1e_4_within_4_s():
    """DESIGN.md section 3: from (3, 2, 0) with chi = (2, 1), below 1e-4 within 4 s."""
    cols, data, _ = run(1, TABLE, 4.0)
    t = data[:, 0]
    err = np.hypot(col(cols, data, "x1_1") - (2 + np.cos(2 * t)),
                   col(cols, data, "x2_1") - (2 + np.sin(2 * t)))
    assert err[-1] < 1e-4 and err.max() > 0.05  # it starts on the circle, heading wrong


def test_closing_the_loop_with_setpoint_tracking_keeps_table_5_1_circle():
    """The page closes the loop with "set point tracks the PV" on: the centroid's set points,
    which shift the path, stay 0 (tracked, they moved the circle's centre by the centroid)."""
    sim = Simulation(REG.plant("swarm")({"N": 1}), REG.controller("flocking")(TABLE))
    sim.set_mode("auto", track=True)
    sim.advance(4000)
    cols, data = sim.history.table()
    t = data[:, 0]
    assert np.abs(col(cols, data, "r_cx")).max() == 0 and np.abs(col(cols, data, "r_cy")).max() == 0
    err = np.hypot(col(cols, data, "x1_1") - (2 + np.cos(2 * t)),
                   col(cols, data, "x2_1") - (2 + np.sin(2 * t)))
    assert err[-1] < 1e-4


def test_the_error_poles_are_the_analytic_roots_and_a_bad_gain_is_noted():
    ctrl = REG.controller("flocking")
    p1, p2 = ctrl.error_poles({"k1": -100, "k2": -20, "k3": -30, "k4": -4})
    assert np.allclose(sorted(p1.real), [-10, -10], atol=1e-6)  # (s + 10)^2
    # s^2 + 4 s + 30: -2 -+ j sqrt(26)
    assert np.allclose(sorted(p2, key=lambda z: z.imag), [-2 - 26**0.5 * 1j, -2 + 26**0.5 * 1j])
    sim = Simulation(REG.plant("swarm")({"N": 2}), ctrl())
    assert sim.controller.notes() == []
    sim.set_controller_params({"k2": 5.0})
    assert any("x1 error dynamics are unstable" in n for n in sim.controller.notes())


def test_the_analysis_shows_the_error_dynamics_and_a_robot_follows_their_step_response():
    """The Analysis tab's dynamics of the gains: poles numpy's roots of s^2 - k2 s - k1 and
    s^2 - k4 s - k3, the unit-step response the closed form 1 - (1 + 10 t) e^(-10 t) of
    (s + 10)^2 at Table 5-1's gains, which one robot follows when its reference position steps
    by 1 m (a step of the centroid's set point moves the path and is not differentiated); a
    positive k2 is flagged unstable with what to change."""
    from vcl.analysis import analyse_input, analysis_input
    from vcl.signals import Signal

    sim = Simulation(REG.plant("swarm")({"N": 1}),
                     REG.controller("flocking")({"bumpless": 0, "chi1_0": 0.0, "chi2_0": 0.0,
                                                 "path": 2, "v_line": 0.0, "c1": 3.0,
                                                 "c2": 2.0, "k3": -30.0, "k4": -4.0}))
    sim.set_signal("setpoint:cx", Signal("step", amplitude=1.0, start=0.5))
    sim.set_signal("setpoint:cy", Signal("constant", offset=0.0))
    sim.set_mode("auto")
    sim.advance(1500)
    cols, data = sim.history.table()
    t = data[:, 0]
    tau = np.clip(t - 0.5, 0.0, None)
    closed = 1 - (1 + 10 * tau) * np.exp(-10 * tau)
    assert np.abs(col(cols, data, "x1_1") - (3 + closed)).max() < 1e-6
    assert np.abs(col(cols, data, "x2_1") - 2).max() < 1e-12

    designs = analyse_input(analysis_input(sim))["designs"]
    assert [d["title"] for d in designs] == ["Position error in x1 (s² - k2 s - k1)",
                                             "Position error in x2 (s² - k4 s - k3)"]
    for d, (kv, kp_) in zip(designs, ((-20.0, -100.0), (-4.0, -30.0)), strict=True):
        got = np.sort_complex([complex(p["re"], p["im"]) for p in d["poles"]])
        assert np.allclose(got, np.sort_complex(np.roots([1, -kv, -kp_])), atol=1e-9)
        assert d["stable"] and d["warning"] is None
    # The settling time docs/analysis.md states: scipy's root of 1 - (1 + 10 t) e^(-10 t) = 0.98.
    from pathlib import Path

    from scipy.optimize import brentq

    settle = brentq(lambda t: 1 - (1 + 10 * t) * np.exp(-10 * t) - 0.98, 0.1, 2.0)
    assert designs[0]["settling_time"] == pytest.approx(settle, abs=1e-4)
    doc = (Path(__file__).resolve().parents[1] / "docs" / "analysis.md").read_text("utf-8")
    assert f"settling (2 %) in {settle:.4f} s" in doc
    step = designs[0]["step"]
    ts = np.array(step["t"])
    assert np.abs(np.array(step["y"]) - (1 - (1 + 10 * ts) * np.exp(-10 * ts))).max() < 1e-9
    assert step["final"] == pytest.approx(1.0)

    sim.set_controller_params({"k2": 5.0})
    bad = analyse_input(analysis_input(sim))["designs"][0]
    assert not bad["stable"] and bad["stability"] == "unstable"
    assert "Re s = 2.5" in bad["warning"] and "make both k1 and k2 negative" in bad["warning"]


@pytest.mark.parametrize("kind, avoid", [("none", 0), ("nonsmooth", 1), ("smooth", 2)])
def test_rk4_at_1_ms_matches_dop853_on_the_three_robot_scenario(kind, avoid):
    T = 3.0
    sol = solve_ivp(rhs, (0, T), z0(), method="DOP853", rtol=1e-11, atol=1e-12,
                    dense_output=True, args=(kind,))
    cols, data, _ = run(3, {**TABLE, "avoid": avoid}, T)
    ref = sol.sol(data[:, 0])
    err = max(np.abs(col(cols, data, f"x{k}_{i}") - ref[3 * (i - 1) + k - 1]).max()
              for i in (1, 2, 3) for k in (1, 2))
    assert err < 1e-5


def test_table_5_1_collides_without_avoidance_and_not_with_a_switch():
    """DESIGN.md section 4: below r without avoidance (the leader and robot 3), not with
    (5-72), (5-74) or the hard switch; robot 3's turn-rate spike from chi(0) = (2, 1) is some
    150 rad/s at t = 0.014 s in every case."""
    fine = EngineSettings(record_every=1)
    for avoid in range(4):
        cols, data, _ = run(3, {**TABLE, "avoid": avoid}, 6.0, fine)
        d = col(cols, data, "d_min")
        k = int(np.argmin(d))
        if avoid == 0:
            assert d[k] < 0.3 and {col(cols, data, "i_min")[k], col(cols, data, "j_min")[k]} \
                == {1.0, 3.0}
        else:
            assert d[k] > 0.3
        first = data[:, 0] < 0.05
        v2 = np.abs(col(cols, data, "v2_3")[first])
        assert 140 < v2.max() < 160 and data[first][np.argmax(v2), 0] == pytest.approx(0.014)


def test_the_hard_switch_gives_the_spikes_and_the_smooth_map_is_not_uniformly_gentler():
    """DESIGN.md section 4: a hard on/off switch at R reproduces the spike claim; (5-72) is
    already a continuous ramp, and (5-74) is not gentler for every robot: it lowers robot 2's
    peak turn rate but raises robot 3's (after the initial spike, t > 0.05 s)."""
    fine = EngineSettings(record_every=1)
    v2, dv2 = {}, {}
    for avoid in (1, 2, 3):
        cols, data, _ = run(3, {**TABLE, "avoid": avoid}, 6.0, fine)
        late = data[:, 0] > 0.05
        w = np.stack([col(cols, data, f"v2_{i}") for i in (1, 2, 3)])
        v2[avoid] = np.abs(w[:, late]).max(axis=1)
        dv2[avoid] = (np.abs(np.diff(w, axis=1))[:, late[1:]] / 1e-3).max()
    assert dv2[3] > 5 * max(dv2[1], dv2[2])
    assert v2[3].max() > 1.5 * max(v2[1].max(), v2[2].max())
    assert v2[2][1] < v2[1][1] and v2[2][2] > v2[1][2]


def _random_start(seed: int, n: int = 4) -> np.ndarray:
    rng = np.random.default_rng(seed)
    while True:
        xy = rng.uniform((0.5, 0.5), (5.5, 3.5), (n, 2))
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + 9 * np.eye(n)
        if d.min() > 0.5:  # every pair starts outside R
            return np.column_stack([xy, rng.uniform(-np.pi, np.pi, n)]).ravel()


def test_on_random_starts_each_switch_collides_less_often_but_none_guarantees_it():
    """A property over 8 seeded random starts of 4 robots (every pair outside R): each switch
    keeps more starts clear of r than no avoidance does, and none keeps every start clear (the
    push on the reference is bounded by 1/d, and robots closing at several m/s overrun it)."""
    below = {}
    for avoid in range(4):
        hits = 0
        for seed in range(8):
            cols, data, _ = run(4, {"avoid": avoid}, 8.0, state=_random_start(seed))
            hits += col(cols, data, "d_min").min() < 0.3
        below[avoid] = hits
    assert all(0 < below[a] < below[0] for a in (1, 2, 3)), below


@pytest.mark.parametrize("formation", [0, 1])
@pytest.mark.parametrize("avoid", [0, 2])
def test_the_formation_converges_to_its_offsets(formation, avoid):
    cols, data, sim = run(3, {**TABLE, "avoid": avoid, "formation": formation, "frame": 0}, 8.0)
    t = data[-1, 0]
    P = np.array([2 + np.cos(2 * t), 2 + np.sin(2 * t)])
    th = 2 * t + np.pi / 2  # the circle's heading
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    for i, d in ((1, (0, 0)), (2, (-0.5, -0.5)), (3, (-0.5, 0.5))):
        want = P + (rot @ d if formation else np.array(d))
        got = np.array([col(cols, data, f"x1_{i}")[-1], col(cols, data, f"x2_{i}")[-1]])
        assert np.linalg.norm(got - want) < 1e-3, (i, got, want)


def test_finite_differences_track_nearly_as_well_as_analytic_derivatives():
    errs = {}
    for derivs in (0, 1):
        cols, data, _ = run(1, {**TABLE, "derivs": derivs, "tau": 1e-3, "path": 1}, 6.0)
        t = data[:, 0]
        err = np.hypot(col(cols, data, "x1_1") - (2 + np.sin(2 * t)),
                       col(cols, data, "x2_1") - (2 + np.sin(2 * t) * np.cos(2 * t)))
        errs[derivs] = err[t > 4].max()
    # (5-65)-(5-68) are first-order: an error of order tau times the path's derivatives.
    assert errs[0] < 1e-4 and 1e-4 < errs[1] < 2e-2


def test_closing_the_loop_is_bumpless():
    sim = Simulation(REG.plant("swarm")({"N": 3}), REG.controller("flocking")())
    for i, (v, w) in enumerate(((0.3, 0.1), (0.5, -0.2), (0.1, 0.0)), start=1):
        sim.set_bias(f"v1_{i}", v)
        sim.set_bias(f"v2_{i}", w)
    sim.advance(500)
    u_before, _ = sim.probe()
    sim.set_mode("auto")
    u_after, _ = sim.probe()
    assert np.allclose(u_before, u_after, atol=1e-9)
    sim.advance(6000)  # and the take-over difference decays: the loop tracks
    cols, data = sim.history.table()
    assert np.isfinite(data).all(axis=0)[cols.index("x1_3")]


def test_robots_steer_round_an_obstacle_on_their_path():
    from vcl.signals import Signal

    clear = {}
    for avoid in (0, 1):
        sim = Simulation(REG.plant("swarm")({"N": 1}),
                         REG.controller("flocking")({**TABLE, "avoid": avoid}))
        at = (2 + np.cos(5.0), 2 + np.sin(5.0))  # on the circle, reached at t = 2.5 s
        for name, v in (("o1_x", at[0]), ("o1_y", at[1]), ("o1_r", 0.2)):
            sim.set_signal(f"disturbance:{name}", Signal("constant", offset=v))
        sim.set_mode("auto")
        sim.advance(4000)
        cols, data = sim.history.table()
        dist = np.hypot(col(cols, data, "x1_1") - at[0], col(cols, data, "x2_1") - at[1])
        clear[avoid] = dist.min() - 0.2
    assert clear[0] < 0 < clear[1]


def test_a_drawn_path_passes_its_waypoints_with_consistent_derivatives():
    from vcl.controllers.flocking import WAYPOINTS, path_point

    ctrl = REG.controller("flocking")
    rng = np.random.default_rng(3)
    p = {q.name: q.default for q in ctrl.parameters}
    pts = rng.uniform(0, 5, (WAYPOINTS, 2))
    p.update({f"w{a}_{j + 1}": float(pts[j, m]) for j in range(WAYPOINTS)
              for m, a in enumerate("xy")})
    p.update({"path": 3, "omega": 0.7, "phase": 0.0})

    def at(t):
        return [np.array([float(v) for v in pair]) for pair in path_point(p, t)]

    for j in range(WAYPOINTS):
        P, _, _, _ = at(2 * np.pi * j / WAYPOINTS / 0.7)
        assert np.allclose(P, pts[j], atol=1e-9)
    h, t0 = 1e-5, 1.234
    P, V, A, J = at(t0)
    assert np.allclose(V, (at(t0 + h)[0] - at(t0 - h)[0]) / (2 * h), atol=1e-6)
    assert np.allclose(A, (at(t0 + h)[1] - at(t0 - h)[1]) / (2 * h), atol=1e-5)
    assert np.allclose(J, (at(t0 + h)[2] - at(t0 - h)[2]) / (2 * h), atol=1e-4)


def test_the_default_drawn_path_is_table_5_1_circle():
    runs = {}
    for path in (0, 3):
        cols, data, _ = run(3, {**TABLE, "path": path}, 2.0)
        runs[path] = data[:, [cols.index(f"x{k}_{i}") for i in (1, 2, 3) for k in (1, 2)]]
    # The same loop: the default waypoints are the circle's points rounded to 1e-6 m.
    assert np.abs(runs[0] - runs[3]).max() < 1e-5
