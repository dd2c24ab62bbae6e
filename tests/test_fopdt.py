"""FOPDT plant through the real engine, against the analytic step response; the dead time."""

from __future__ import annotations

import numpy as np
import pytest
from vcl.controllers.pi2.correlations import correlation
from vcl.controllers.pi2.itae import RampITAE, to_scaled

from tests._helpers import test_registry
from vcl.engine import Simulation
from vcl.signals import Signal

REG = test_registry()
FOPDT, PID, PI2 = REG.plant("fopdt"), REG.controller("pid"), REG.controller("pi2")


def _col(sim: Simulation, rows: np.ndarray, name: str) -> np.ndarray:
    return rows[:, sim.history.columns.index(name)]


@pytest.mark.parametrize("K,tau,theta", [(2.0, 3.0, 1.234), (-0.5, 0.4, 2.0), (1.0, 5.0, 0.0)])
def test_step_response_matches_analytic(K, tau, theta):
    sim = Simulation(FOPDT({"K": K, "tau": tau, "theta": theta}), PID())
    start, du = 0.5, 1.5
    sim.set_signal("mv:u", Signal(kind="step", amplitude=du, start=start))
    rows = sim.advance(int((start + theta + 5 * tau) / sim.settings.dt))
    t, y = rows[:, 0], _col(sim, rows, "y")
    lag = np.clip(t - start - theta, 0.0, None)
    ref = K * du * (1 - np.exp(-lag / tau))
    # The engine interpolates u linearly between 1 ms samples, so a step is a 1 ms ramp:
    # an error of at most K du dt / (2 tau) right after the dead time.
    tol = abs(K) * du * sim.settings.dt / tau + 1e-9
    assert np.max(np.abs(y - ref)) < tol
    assert np.all(y[t < start + theta] == 0.0)


def test_theta_changes_mid_run_without_jump_or_crash():
    sim = Simulation(FOPDT({"K": 1.0, "tau": 2.0, "theta": 1.0}), PID())
    sim.set_signal("mv:u", Signal(kind="sine", amplitude=1.0, period=3.0))
    parts = [sim.advance(3000)]
    for theta in (3.0, 0.0, 0.0004, 0.5):  # longer, none, shorter than one step, back
        sim.set_plant_params({"theta": theta})
        parts.append(sim.advance(2000))
    rows = np.concatenate(parts)
    y = _col(sim, rows, "y")
    assert np.all(np.isfinite(y))
    # |dy/dt| <= K max|u| / tau + |y|/tau: a recorded step of 10 ms moves y by at most that.
    bound = (1.0 + np.max(np.abs(y))) / 2.0 * 0.010 * 1.05
    assert np.max(np.abs(np.diff(y))) <= bound
    assert np.allclose(np.diff(rows[:, 0]), 0.010)


def test_linear_model_is_the_lag():
    plant = FOPDT({"K": 3.0, "tau": 4.0, "theta": 1.0})
    lm = plant.linear_model(plant.params)
    assert np.allclose(np.linalg.eigvals(lm.A), [-0.25])
    assert np.allclose(np.asarray(lm.dcgain()).ravel(), [3.0, 3.0])
    assert plant.dead_time(plant.params) == 1.0


def test_itae_integrator_matches_engine():
    """The tuning's scaled simulator and the 1 ms engine give the same ramp error."""
    K, tau, theta = 2.0, 1.0, 0.5
    params = correlation(3, K, tau, theta)
    sim = Simulation(FOPDT({"K": K, "tau": tau, "theta": theta}), PI2(dict(scheme=3, **params)))
    sim.set_mode("auto")
    sim.set_signal("setpoint:y", Signal(kind="ramp", amplitude=1.0))
    rows = sim.advance(8000)
    t, e = rows[:, 0], _col(sim, rows, "e")
    model = RampITAE(3, theta / tau, steps=4000)
    ts, es = model.error(to_scaled(3, K, tau, params))
    ref = np.interp(t, np.r_[0.0, ts] * tau, np.r_[0.0, es] * tau)  # e(0) = 0
    assert np.max(np.abs(e - ref)) < 2e-3 * np.max(np.abs(e))


def test_itae_integrator_pi_ramp_error_is_analytic():
    """PI on the scaled loop: the ramp error tends to (tau_i/tau)/(K Kc), in scaled units."""
    kappa, a = 2.0, 1.0  # K Kc and tau/tau_i
    model = RampITAE(0, 0.3, steps=3000)
    _, e = model.error(np.array([kappa, a]))
    assert e[-1] == pytest.approx(1.0 / (kappa * a), rel=1e-4)


def test_itae_converges_with_the_step():
    x = to_scaled(2, 1.0, 1.0, correlation(2, 1.0, 1.0, 2.0))
    coarse = RampITAE(2, 2.0, steps=2000).evaluate(x)[0]
    fine = RampITAE(2, 2.0, steps=8000).evaluate(x)[0]
    assert coarse == pytest.approx(fine, rel=2e-3)
