"""PID against analytic closed-loop responses, bumpless transfer and anti-windup.

Plant G = K / (tau s + 1), PI controller C = Kc (1 + 1 / (tau_i s)). The closed loop from the set
point is N(s) / D(s) with

    D(s) = tau_i tau s^2 + tau_i (1 + K Kc) s + K Kc,   N_y(s) = K Kc (tau_i s + 1),
    N_u(s) = Kc (tau_i s + 1)(tau s + 1)

and the unit-step response is the sum of the residues of N / (s D): at s = 0 it gives N(0)/D(0),
at each root p of D it gives N(p) / (p D'(p)) e^{p t}. With P only the loop is first order:
y = K Kc / (1 + K Kc) (1 - exp(-(1 + K Kc) t / tau)), leaving the offset 1 / (1 + K Kc).
"""

from __future__ import annotations

import numpy as np
import pytest

from tests._helpers import test_registry
from vcl.engine import EngineSettings, Simulation
from vcl.signals import Signal

K, TAU = 2.0, 1.0


def closed_loop_pi(t: np.ndarray, Kc: float, tau_i: float) -> tuple[np.ndarray, np.ndarray]:
    """Analytic y(t) and u(t) for a unit set-point step at t = 0."""
    D = np.array([tau_i * TAU, tau_i * (1 + K * Kc), K * Kc])
    dD = np.polyder(D)
    Ny = K * Kc * np.array([tau_i, 1.0])
    Nu = Kc * np.polymul([tau_i, 1.0], [TAU, 1.0])
    roots = np.roots(D).astype(complex)
    y = np.full(t.shape, np.polyval(Ny, 0) / np.polyval(D, 0), dtype=complex)
    u = np.full(t.shape, np.polyval(Nu, 0) / np.polyval(D, 0), dtype=complex)
    for p in roots:
        y += np.polyval(Ny, p) / (p * np.polyval(dD, p)) * np.exp(p * t)
        u += np.polyval(Nu, p) / (p * np.polyval(dD, p)) * np.exp(p * t)
    return y.real, u.real


def first_order_loop(ctrl: dict[str, float], duration: float, amplitude: float = 1.0):
    reg = test_registry()
    sim = Simulation(reg.plant("first_order")({"K": K, "tau": TAU}),
                     reg.controller("pid")(dict({"derivative": 0}, **ctrl)),
                     EngineSettings(record_every=1))
    sim.set_mode("auto")  # at rest with r = 0: the loop closes with zero integral
    sim.set_signal("setpoint:y", Signal("step", amplitude=amplitude))
    sim.advance(round(duration / sim.settings.dt) + 1)
    cols, data = sim.history.table()
    return sim, data[:, 0], data[:, cols.index("y")], data[:, cols.index("u")]


@pytest.mark.parametrize(("Kc", "tau_i"), [(1.5, 0.8), (5.0, 0.2)], ids=["real", "complex"])
def test_pi_on_a_first_order_plant_matches_the_analytic_closed_loop(Kc, tau_i):
    _, t, y, u = first_order_loop({"Kc": Kc, "tau_i": tau_i}, duration=5.0)
    y_ref, u_ref = closed_loop_pi(t, Kc, tau_i)
    np.testing.assert_allclose(y, y_ref, atol=1e-7)
    np.testing.assert_allclose(u, u_ref, atol=1e-6 * Kc)
    assert y[-1] == pytest.approx(1.0, abs=1e-3)  # integral action: no offset


@pytest.mark.parametrize("Kc", [0.5, 4.0])
def test_p_only_leaves_the_offset_one_over_one_plus_k_kc(Kc):
    _, t, y, _ = first_order_loop({"Kc": Kc, "integral": 0}, duration=10.0)
    final = K * Kc / (1 + K * Kc)
    np.testing.assert_allclose(y, final * (1 - np.exp(-(1 + K * Kc) * t / TAU)), atol=1e-8)
    assert 1.0 - y[-1] == pytest.approx(1 / (1 + K * Kc), rel=1e-6)


def test_output_limits_clip_and_the_integral_stops_while_saturated():
    Kc, tau_i, u_max = 5.0, 0.5, 0.8
    sim, t, y, u = first_order_loop({"Kc": Kc, "tau_i": tau_i, "u_max": u_max}, duration=0.5)
    # Saturated all along: the plant sees u_max and answers as an open-loop step of u_max.
    np.testing.assert_allclose(u, u_max)
    np.testing.assert_allclose(y, K * u_max * (1 - np.exp(-t / TAU)), atol=1e-8)
    wound = np.trapezoid(1.0 - y, t)  # what a plain integrator would have accumulated
    assert wound > 0.3
    assert sim.xc[0] == pytest.approx(0.0, abs=1e-12)
    sim.advance(5500)
    cols, data = sim.history.table()
    y_all = data[:, cols.index("y")]
    assert y_all[-1] == pytest.approx(1.0, abs=1e-3)


def windup_reference(Kc, tau_i, u_max, duration, dt=1e-4):
    """The same loop with clipping but no anti-windup (forward Euler, fine step)."""
    y = integ = 0.0
    ys = []
    for _ in range(round(duration / dt)):
        e = 1.0 - y
        u = min(Kc * (e + integ / tau_i), u_max)
        integ += e * dt
        y += dt * (-y + K * u) / TAU
        ys.append(y)
    return np.array(ys)


def test_anti_windup_recovers_faster_than_a_wound_up_integral():
    Kc, tau_i, u_max = 5.0, 0.5, 0.8
    _, t, y, _ = first_order_loop({"Kc": Kc, "tau_i": tau_i, "u_max": u_max}, duration=8.0)
    y_w = windup_reference(Kc, tau_i, u_max, 8.0)
    overshoot, overshoot_w = y.max() - 1.0, y_w.max() - 1.0
    assert overshoot_w > 0.05  # the wound-up loop overshoots visibly
    assert overshoot < 0.5 * overshoot_w

    def settle(sig, times):
        out = np.nonzero(np.abs(sig - 1.0) > 0.02)[0]
        return times[out[-1]] if out.size else 0.0

    assert settle(y, t) < settle(y_w, np.arange(1, len(y_w) + 1) * 1e-4)


# ------------------------------------------------------------------------ bumpless transfer
TOL = 0.02  # V between consecutive 1 ms samples; a bump would be Kc * e ~ 1.6 V


def dc_motor_sim():
    reg = test_registry()
    sim = Simulation(reg.plant("dc_motor")(), reg.controller("pid")({"Kc": 2.0, "tau_i": 0.5}),
                     EngineSettings(record_every=1))
    sim.set_bias("V", 2.0)
    sim.set_signal("setpoint:omega", Signal("constant", offset=1.0))
    return sim, reg


def jump_at(sim: Simulation, t_switch: float) -> float:
    cols, data = sim.history.table()
    k = int(np.searchsorted(data[:, 0], t_switch - 1e-9))
    v = data[:, cols.index("V")]
    return float(abs(v[k] - v[k - 1]))


def test_manual_to_auto_and_back_leave_no_jump_in_the_mv():
    sim, _ = dc_motor_sim()
    sim.advance(1000)
    e_before = 1.0 - sim.controller_signals().y[0]
    assert 2.0 * e_before > 1.0  # a non-bumpless switch would jump by more than 1 V
    t1 = sim.t
    sim.set_mode("auto")
    sim.advance(1500)
    t2 = sim.t
    sim.set_mode("manual")
    sim.advance(500)
    assert jump_at(sim, t1) < TOL
    assert jump_at(sim, t2) < TOL
    cols, data = sim.history.table()
    v = data[:, cols.index("V")]
    assert np.ptp(v[(data[:, 0] > t1) & (data[:, 0] < t2)]) > 1.0  # Auto really acted
    np.testing.assert_allclose(v[data[:, 0] >= t2], v[data[:, 0] >= t2][0])  # Manual holds


@pytest.mark.parametrize(("name", "params"), [
    ("pid", {"Kc": 6.0, "tau_i": 0.2}),
    ("p_only", {"Kc": 3.0}),
    ("pid", {"Kc": 1.0, "integral": 0}),
])
def test_swapping_the_controller_mid_run_leaves_no_jump(name, params):
    sim, reg = dc_motor_sim()
    sim.advance(1000)
    sim.set_mode("auto")
    sim.advance(700)
    t1 = sim.t
    sim.set_controller(reg.controller(name), params)
    sim.advance(700)
    assert sim.controller.name == name
    assert jump_at(sim, t1) < TOL
