"""The control structure (issue 7): MIMO controllers, build-then-update, the engine's wiring.

References are independent of the code under test: a hand-written RK4 of the two tanks under
two PI loops, numpy's eigenvalues of the LQR loop, python-control's response of the DC motor,
and a naive filter of the recorded rows.
"""

from __future__ import annotations

import numpy as np
import pytest

from vcl.analysis import analyse
from vcl.compile import PACKED_MAX, chunk_shapes
from vcl.controller import ControlStructure
from vcl.engine import ConfigError, EngineSettings, Simulation, chunk_length
from vcl.history import History
from vcl.registry import Registry
from vcl.signals import Signal

REG = Registry.discover([], entry_points=False)
TANKS, MOTOR, PID, LQR = (REG.plant("two_tanks"), REG.plant("dc_motor"), REG.controller("pid"),
                          REG.controller("lqr"))


# ---------------------------------------------------------------------------- decentralised
def _two_pi_loops_by_hand(steps: int, dt: float, kc: float, tau_i: float) -> np.ndarray:
    """RK4 of dh/dt = A h + B u with u_j = Kc (e_j + I_j / tau_i), dI_j/dt = e_j; the rows
    (t, h1, h2, q1, q2, d, r1, e1, r2, e2) at the start of every tenth step."""
    A = np.array([[-3.0, 2.0], [4.0, -5.0]])  # the two tanks' defaults
    B = np.diag([1.0, 2.0])

    def r(t: float, left: bool = False) -> np.ndarray:
        # A step is on from 0.5; the last stage of the step that ends at 0.5 sees the value
        # just before it (its left limit), the first stage of the next the value after.
        r1 = 0.5 if (t > 0.5 + 1e-12 if left else t >= 0.5 - 1e-12) else 0.0
        r2 = -0.1 * (t - 1.0) if t >= 1.0 - 1e-12 else 0.0
        return np.array([r1, r2])

    def law(z: np.ndarray, t: float, left: bool = False) -> tuple[np.ndarray, np.ndarray]:
        e = r(t, left) - z[:2]
        return kc * (e + z[2:] / tau_i), e

    def f(z: np.ndarray, t: float, left: bool = False) -> np.ndarray:
        u, e = law(z, t, left)
        return np.concatenate([A @ z[:2] + B @ u, e])

    z = np.zeros(4)
    rows = []
    for k in range(steps):
        t = k * dt
        if k % 10 == 0:
            u, e = law(z, t)
            rows.append([t, z[0], z[1], u[0], u[1], 0.0, *r(t)[[0]], e[0], *r(t)[[1]], e[1]])
        k1 = f(z, t)
        k2 = f(z + dt / 2 * k1, t + dt / 2)
        k3 = f(z + dt / 2 * k2, t + dt / 2)
        k4 = f(z + dt * k3, t + dt, left=True)
        z = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(rows)


def test_multiloop_pid_on_the_two_tanks_is_the_rk4_of_two_pi_loops():
    """The decentralised case is unchanged by the redesign: to 1e-12 of a loop written by hand
    (the integral and filter states of the PID, the signals at the RK stage times)."""
    kc, tau_i = 2.0, 0.8
    sim = Simulation(TANKS(), PID({"Kc": kc, "tau_i": tau_i, "derivative": 0}))
    sim.set_signal("setpoint:h1", Signal(kind="step", amplitude=0.5, start=0.5))
    sim.set_signal("setpoint:h2", Signal(kind="ramp", amplitude=-0.1, start=1.0))
    sim.set_mode("auto")
    sim.advance(1237)
    sim.advance(1763)  # two calls: the chunking must not show
    cols, data = sim.history.table()
    assert cols == ["t", "h1", "h2", "q1", "q2", "d", "r_h1", "e_h1", "r_h2", "e_h2"]
    ref = _two_pi_loops_by_hand(3000, 1e-3, kc, tau_i)
    assert data.shape == ref.shape
    assert np.max(np.abs(data - ref)) < 1e-12
    # A step "at 0.5" is in the exported row at t = 0.5 exactly.
    row = data[np.argmin(np.abs(data[:, 0] - 0.5))]
    assert row[0] == 0.5 and row[cols.index("r_h1")] == 0.5


# ---------------------------------------------------------------------------- multivariable
def _lqr_sim(**params: float) -> Simulation:
    sim = Simulation(TANKS(), LQR())
    if params:  # weights per CV and MV exist once the LQR is built for the plant
        sim.set_controller_params(params)
    sim.set_mode("auto")
    return sim


def test_lqr_parameters_follow_the_structure():
    sim = _lqr_sim()
    names = [p.name for p in sim.controller.parameters]
    assert {"q_h1", "q_h2", "r_q1", "r_q2"} <= set(names)
    sim.set_structure(ControlStructure(("q1", "q2"), ("h1",)))
    names = [p.name for p in sim.controller.parameters]
    assert "q_h1" in names and "q_h2" not in names
    assert sim.columns()[-2:] == ["r", "e"]


def test_lqr_closed_loop_poles_are_numpys_eigenvalues():
    """The Analysis tab closes the full gain matrix: its poles are those of
    [[A - B Kx, -B Kz], [-C, 0]] computed here from the gains."""
    sim = _lqr_sim(q_h1=30.0, r_q2=0.5)
    Kx, Kz = sim.controller.gains()
    lm = sim.plant.linear_model(sim.plant.params)
    A, B = np.asarray(lm.A), np.asarray(lm.B)[:, :2]
    Acl = np.block([[A - B @ Kx, -B @ Kz], [-np.eye(2), np.zeros((2, 2))]])
    want = np.sort_complex(np.linalg.eigvals(Acl))
    for pv in ("h1", "h2"):
        res = analyse(sim, pv)
        got = np.sort_complex(np.array([complex(p["re"], p["im"]) for p in res["poles"]]))
        assert np.allclose(got, want, rtol=1e-8, atol=1e-10), (got, want)
        assert res["closed"] and res["summary"]["stability"] == "stable"


def test_lqr_tracks_every_cv_without_offset_and_a_non_square_structure_too():
    sim = _lqr_sim()
    sim.set_signal("setpoint:h1", Signal(kind="constant", offset=0.5))
    sim.set_signal("setpoint:h2", Signal(kind="constant", offset=-0.3))
    sim.advance(30000)  # 20 of the slowest time constant (1.5 s at the default weights)
    cols, data = sim.history.table()
    assert abs(data[-1, cols.index("e_h1")]) < 1e-5
    assert abs(data[-1, cols.index("e_h2")]) < 1e-5
    # Two MVs, one CV: h1 still follows its set point (the second MV is free to help).
    sim.set_structure(ControlStructure(("q1", "q2"), ("h1",)))
    sim.set_signal("setpoint:h1", Signal(kind="constant", offset=0.2))
    sim.advance(15000)
    cols, data = sim.history.table()
    assert abs(data[-1, cols.index("e")]) < 1e-5


def test_a_controller_that_cannot_be_built_leaves_the_simulation_as_it_was():
    sim = Simulation(MOTOR(), PID())
    sim.set_mode("auto")
    sim.advance(500)
    before = (sim.controller, sim.structure, sim.history.rows, sim.t)
    with pytest.raises(ConfigError, match="needs the plant state"):
        sim.set_controller(LQR)
    assert (sim.controller, sim.structure, sim.history.rows, sim.t) == before
    sim.advance(100)  # and it runs on


def test_a_decentralised_controller_taking_over_a_non_square_structure_is_bumpless():
    sim = _lqr_sim()
    sim.set_signal("setpoint:h1", Signal(kind="constant", offset=0.5))
    sim.set_structure(ControlStructure(("q1", "q2"), ("h1",)))
    sim.advance(3000)
    u_before = sim.probe()[0]
    sim.set_controller(PID)
    assert sim.structure == ControlStructure.from_pairs(TANKS().default_pairing())
    assert np.allclose(sim.probe()[0], u_before, atol=1e-12)


def test_a_plant_parameter_change_rebuilds_a_controller_that_follows_the_plant():
    sim = _lqr_sim()
    gains = sim.controller.gains()[0].copy()
    sim.advance(1000)
    u_before = sim.probe()[0]
    sim.set_plant_params({"a11": -1.5})
    assert not np.allclose(sim.controller.gains()[0], gains)
    assert np.allclose(sim.probe()[0], u_before, atol=1e-12)


# ---------------------------------------------------------------------------- engine wiring
def test_programs_compiled_for_one_dt_never_serve_another():
    """The issue's case: a 2 s step of V on the DC motor, at dt = 1 ms and then 10 ms in one
    process, each against python-control's response of the motor's linear model."""
    import control

    plant = MOTOR()
    lm = plant.linear_model(plant.params)
    T = np.linspace(0.0, 2.0, 2001)
    ref = control.forced_response(lm[1, 0], T, np.ones_like(T)).outputs[-1]  # V -> omega
    for dt in (1e-3, 1e-2):
        sim = Simulation(MOTOR(), PID(), EngineSettings(dt=dt, period_steps=50, record_every=1))
        sim.set_bias("V", 1.0)
        sim.advance(round(2.0 / dt))
        assert sim.probe()[1][1] == pytest.approx(ref, rel=1e-5)
    with pytest.raises(AttributeError):
        sim.settings = EngineSettings()  # type: ignore[misc]


def test_compiled_shapes_stay_few_whatever_the_chunk_lengths():
    """Issue 13: a chunk length taken from the wall clock made hundreds of compiled functions."""
    rng = np.random.default_rng(3)
    sim = Simulation(MOTOR(), PID())
    sim.set_mode("auto")
    sim.set_signal("setpoint:omega", Signal(kind="sine", amplitude=0.5, period=2.0))
    # The program is shared with every other test on this structure (the compile cache):
    # count only the variants this run needs.
    sim.wiring().program._packed.clear()
    for _ in range(400):
        sim.advance(int(rng.integers(1, 120)))
    st = sim.settings
    shapes = chunk_shapes(st.period_steps, st.record_every)
    assert len(sim.wiring().program._packed) <= min(2 * len(shapes), PACKED_MAX)
    for k in range(0, 60):
        for n_max in range(1, 60):
            n = chunk_length(k, n_max, st.record_every)
            assert 1 <= n <= n_max
            first = min((-k) % st.record_every, n)
            assert (n, (first, st.record_every)) in shapes


def test_a_history_window_is_the_filtered_record():
    rng = np.random.default_rng(7)
    h = History(["t", "a"], 10**6)
    blocks, t = [], 0.0
    for i in range(3000):
        k = int(rng.integers(1, 20))
        ts = t + 0.01 * np.arange(k)
        t = ts[-1] + 0.01
        block = np.column_stack([ts, rng.normal(size=k)])
        if i == 1500:
            h.columns_changed(["t", "b"])
        h.append(block)
        blocks.append(np.column_stack([block, np.full(k, np.nan)]) if i < 1500 else
                      np.column_stack([block[:, 0], np.full(k, np.nan), block[:, 1]]))
    full = np.concatenate(blocks)
    for t0, t1, most in ((0, 1e9, 2000), (33.3, 250.0, 777), (100.0, 100.0, 5), (1e6, 1e7, 5)):
        cols, got = h.window(t0, t1, most)
        want = full[(full[:, 0] >= t0) & (full[:, 0] <= t1)]
        if len(want) > most:
            want = want[:: -(-len(want) // most)]
        assert cols == ["t", "a", "b"]
        np.testing.assert_array_equal(got, want)


def test_a_derived_output_is_recorded_as_the_closed_form_says():
    """The tank cascade records the mean level of every tank (a derived output) though it
    records only two of the four levels: against the closed-form step of n equal lags,
    h_i = K (1 - e^{-t/tau} sum_{k<i} (t/tau)^k / k!)."""
    import math

    tau = 0.5
    sim = Simulation(REG.plant("tank_cascade")({"n": 4, "tau": tau}), PID())
    sim.set_bias("q", 1.0)
    sim.advance(3000)
    cols, data = sim.history.table()
    assert cols == ["t", "h1", "h4", "q", "h_mean", "r", "e"]
    t = data[:, 0]
    levels = [1 - np.exp(-t / tau) * sum((t / tau) ** k / math.factorial(k) for k in range(i))
              for i in range(1, 5)]
    assert np.max(np.abs(data[:, cols.index("h_mean")] - np.mean(levels, axis=0))) < 1e-9
    assert np.max(np.abs(data[:, cols.index("h4")] - levels[3])) < 1e-9


def test_the_ctms_speed_loop_follows_python_controls_closed_loop():
    """Issue 12: a step "at 0.5" acts at 0.5. The DC motor's speed under the CTMS PID
    (Kp = 100, Ki = 200, Kd = 10, the derivative filtered at tau_f = 2 dt) against
    python-control's step of the same closed loop, shifted by 0.5 s: to 1e-4. The tutorial's
    motor has an ideal voltage source: its derivative kick (5000 V for a 1 rad/s step) is far
    beyond the lab motor's 24 V supply, so the test's motor has no actuator limit."""
    from dataclasses import replace

    import control

    class IdealSource(MOTOR):  # type: ignore[misc, valid-type]
        inputs = (replace(MOTOR.inputs[0], limits=None),)

    dt = 1e-3
    kc, tau_i, tau_d, tau_f = 100.0, 0.5, 0.1, 2 * dt
    sim = Simulation(IdealSource(), PID({"Kc": kc, "tau_i": tau_i, "tau_d": tau_d, "N": 1000.0}),
                     EngineSettings(dt=dt, period_steps=50, record_every=1))
    sim.set_pairing((("V", "omega"),))
    sim.set_mode("auto")
    sim.set_signal("setpoint:omega", Signal(kind="step", amplitude=1.0, start=0.5))
    sim.advance(2500)
    cols, data = sim.history.table()
    s = control.tf("s")
    C = kc * (1 + 1 / (tau_i * s) + tau_d * s / (tau_f * s + 1))
    G = sim.plant.linear_model(sim.plant.params)[1, 0]  # V -> omega
    T = control.feedback(C * G, 1)
    t = data[:, 0]
    after = t >= 0.5
    ref = control.step_response(T, t[after] - 0.5).outputs
    assert np.max(np.abs(data[after, cols.index("omega")] - ref)) < 1e-4
    assert np.all(data[~after, cols.index("omega")] == 0.0)


def test_warmed_fallbacks_survive_any_number_of_constant_row_patterns():
    """Review finding: the fully varying variants every chunk falls back on were evicted by the
    patterns of constant rows, and a later chunk then compiled on the event loop."""
    sim = Simulation(TANKS(), PID())
    sim.set_mode("auto")
    sim.prepare()
    prog = sim.wiring().program
    pinned = set(prog._pinned)
    targets = list(sim.signals)
    rng = np.random.default_rng(5)
    for _ in range(200):  # many patterns of which rows vary, over every chunk shape
        for target in targets:
            kind = "sine" if rng.random() < 0.5 else "constant"
            sim.set_signal(target, Signal(kind=kind, amplitude=0.01, offset=0.0, period=0.3))
        sim.advance(int(rng.integers(1, 60)))
    assert pinned <= set(prog._pinned) and len(prog._pinned) == len(pinned)
    assert len(prog._packed) <= PACKED_MAX


def test_an_lqr_that_has_no_gain_is_refused_before_anything_changes():
    """Review finding: the Riccati solution was deferred to the compile, after the swap."""
    sim = _lqr_sim()
    before = (sim.controller, sim.structure)
    with pytest.raises(ConfigError, match="no LQR gain stabilises"):
        sim.set_plant_params({"b1": 0.0, "b2": 0.0, "a11": 1.0})  # unstabilisable
    assert (sim.controller, sim.structure) == before
