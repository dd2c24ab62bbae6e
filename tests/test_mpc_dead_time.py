"""The MPC and a plant's dead time (issue 8): the model carries a delay line of
round(theta / Ts) samples, so that the MPC predicts the delay. Checked against python-control:
the augmented model against the ZOH of the FOPDT times z^-d, and the engine's closed loop
(RK4 and its dead-time buffer) against a discrete closed loop of python-control's systems."""

from __future__ import annotations

import control
import numpy as np
import pytest
from vcl.controllers.mpc.core import Model
from vcl.controllers.mpc.plant_model import delay_samples, with_input_delay

from vcl.engine import EngineSettings, Simulation
from vcl.registry import Registry
from vcl.signals import Signal

REG = Registry.discover(entry_points=False)
K, TAU, THETA, TS = 1.5, 10.0, 4.0, 1.0
D = 4  # theta / Ts


def _zoh():
    return control.c2d(control.tf([K], [TAU, 1.0]), TS, "zoh")


def test_the_delay_line_is_the_zoh_times_z_to_the_minus_d():
    g = control.ss(_zoh())
    a, b, c = (float(np.asarray(m).item()) for m in (g.A, g.B, g.C))
    model = with_input_delay(Model([[a]], [[b]], [[c]]), D)
    assert model.sizes == (1 + D, 1, 1)
    u = np.random.default_rng(3).normal(size=40)
    x = np.zeros(1 + D)
    y = []
    for uk in u:
        y.append((model.C @ x)[0])
        x = model.A @ x + model.B @ [uk] + model.c
    delayed = _zoh() * control.tf([1.0], [1.0] + [0.0] * D, TS)
    ref = control.forced_response(delayed, T=np.arange(40) * TS, U=u).outputs
    np.testing.assert_allclose(y, ref, atol=1e-12)
    assert delay_samples(THETA, TS) == D and delay_samples(0.0, TS) == 0
    assert delay_samples(4.4, 1.0) == 4 and delay_samples(4.6, 1.0) == 5  # rounded


def _loop(theta: float = THETA, dt: float = 1e-3):
    plant = REG.plant("fopdt")({"K": K, "tau": TAU, "theta": theta})
    mpc = REG.controller("mpc")({"row": 2, "Np": 15, "Nc": 3, "Ts": TS})
    sim = Simulation(plant, mpc, EngineSettings(dt=dt))
    sim.set_controller_params({"Q_y": 1.0, "S_y": 0.2, "R_u": 0.05})
    sim.set_signal("setpoint:y", Signal("constant", offset=0.0))
    sim.set_mode("auto")
    return sim


def test_the_mpc_predicts_the_dead_time():
    """The predicted output does not move for the first d samples whatever the moves: they
    reach the plant only then (the prediction's first d rows of Phi are zero, the next not)."""
    sim = _loop()
    sim.set_signal("disturbance:d", Signal("step", offset=0.0, amplitude=0.5, start=3.0))
    sim.advance(10_000)
    law = sim.controller._law
    assert law.model.sizes[0] == 1 + D
    assert np.all(law.Phi[:D] == 0) and np.any(law.Phi[D] != 0)
    t, y = sim.controller.predicted().series["y"]
    assert len(t) == 16


def _closed_loop(dt: float, n: int = 40):
    """The engine's loop sampled at the MPC's instants, and python-control's of the same."""
    sim = _loop(dt=dt)
    sim.set_signal("disturbance:d", Signal("step", offset=0.0, amplitude=0.5, start=3.0))
    sim.advance(int(round(n * TS / dt)))
    cols, data = sim.history.table()
    t = data[:, 0]
    idx = [int(np.argmin(np.abs(t - k * TS))) for k in range(n)]
    y_eng = data[idx, cols.index("y")]
    u_eng = data[idx, cols.index("u")]
    ctrl = control.ss(sim.controller.linear_model(sim.controller.params, dt))
    assert ctrl.dt == TS and ctrl.ninputs == 2  # [r; y] -> u
    g = control.ss(_zoh())
    a, b, c = (float(np.asarray(m).item()) for m in (g.A, g.B, g.C))
    Ac, Bc, Cc, Dc = (np.asarray(m) for m in (ctrl.A, ctrl.B, ctrl.C, ctrl.D))
    x, xc, line = 0.0, np.zeros(Ac.shape[0]), [0.0] * D
    y_ref, u_ref = [], []
    for k in range(n):
        y = c * x
        w = np.array([0.0, y])  # r = 0, the measured output
        u = float((Cc @ xc + Dc @ w)[0])
        y_ref.append(y)
        u_ref.append(u)
        xc = Ac @ xc + Bc @ w
        dk = 0.5 if k >= 3 else 0.0
        x = a * x + b * (line.pop(0) + dk)  # u delayed by D samples, d not
        line.append(u)
    return y_eng, u_eng, np.array(y_ref), np.array(u_ref)


def test_the_closed_loop_is_python_controls():
    """An input disturbance step (not delayed) at t = 3 with the set point at 0: the engine's
    FOPDT with theta = 4 s under the MPC (row 2, Ts = 1 s), sampled at the MPC's instants,
    against the same loop of discrete systems in python-control: the plant's ZOH (u delayed by
    z^-4, d not) and the MPC's own unconstrained law (`linear_model`, a discrete ss).

    They differ by what the engine's dead-time buffer does with a held MV: it interpolates the
    MV between its RK steps, so each move reaches the plant ramped over one step dt instead of
    at once. The difference shrinks with dt (tenfold for a tenth of the step)."""
    y_eng, u_eng, y_ref, u_ref = _closed_loop(1e-3)
    assert y_eng[:8] == pytest.approx(y_ref[:8], abs=1e-12)  # before the first move arrives
    err = np.max(np.abs(y_eng - y_ref))
    assert err < 1e-3 * np.max(np.abs(y_ref))
    assert np.max(np.abs(u_eng[1:] - u_ref[1:])) < 1e-2 * np.max(np.abs(u_ref))
    fine = _closed_loop(1e-4, n=20)
    assert np.max(np.abs(fine[0] - fine[2])) < 0.2 * np.max(np.abs(y_eng[:20] - y_ref[:20]))


def test_a_dead_time_change_resizes_the_line_and_goes_on():
    sim = _loop()
    sim.advance(5000)
    sim.set_plant_params({"theta": 6.0})
    sim.advance(5000)
    assert sim.controller._law.model.sizes[0] == 1 + 6
    sim.set_plant_params({"theta": 0.0})
    sim.advance(5000)
    assert sim.controller._law.model.sizes[0] == 1
    assert np.all(np.isfinite(sim.history.table()[1][:, 1:3]))


@pytest.mark.parametrize("estimator", [0, 1])  # none (the state measured), standard
def test_the_disturbance_is_rejected_through_the_delay(estimator):
    sim = _loop()
    sim.set_controller_params({"estimator": estimator})
    sim.set_signal("disturbance:d", Signal("step", offset=0.0, amplitude=0.5, start=3.0))
    sim.advance(80_000)
    cols, data = sim.history.table()
    y = data[:, cols.index("y")]
    assert abs(y[-1]) < 1e-3 and np.max(np.abs(y)) > 0.1
