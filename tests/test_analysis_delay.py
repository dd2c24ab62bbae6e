"""The Analysis tab's step response with a dead time, and the figures read from it, against
references computed here: a method-of-steps integration of the delay-differential loop
(tests/_delay_loop.py, scipy DOP853 at rtol 1e-10) and closed forms of first-order responses.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _helpers import test_registry

from tests._delay_loop import DelayLoop, fopdt_pi2
from vcl.analysis import analyse
from vcl.analysis.summary import step_figures
from vcl.engine import Simulation

REG = test_registry()


def _fopdt_pid(K: float, tau: float, theta: float, **ctrl: float) -> dict:
    sim = Simulation(REG.plant("fopdt")(), REG.controller("pid")({"derivative": 0.0, **ctrl}))
    sim.set_plant_params({"K": K, "tau": tau, "theta": theta})
    sim.set_mode("auto")
    return json.loads(json.dumps(analyse(sim), allow_nan=False))


def _reference_figures(loop: DelayLoop, t_end: float) -> dict:
    """Overshoot, 10-90 % rise and 2 % settling time of the reference, on a 0.5 ms grid where
    linear interpolation of the crossings is exact to 1e-7 s."""
    t = np.linspace(0.0, t_end, int(t_end / 5e-4) + 1)
    y = loop.simulate(lambda s: 1.0 if s >= 0 else 0.0, t)
    t10 = float(np.interp(0.1, y[: np.argmax(y >= 0.1) + 1], t[: np.argmax(y >= 0.1) + 1]))
    t90 = float(np.interp(0.9, y[: np.argmax(y >= 0.9) + 1], t[: np.argmax(y >= 0.9) + 1]))
    out = np.nonzero(np.abs(y - 1.0) > 0.02)[0][-1]
    return {"t": t, "y": y, "overshoot": 100 * (float(np.max(y)) - 1.0), "rise": t90 - t10,
            "settling": float(np.interp(0.02, np.abs(y[out:out + 2][::-1] - 1),
                                        t[out:out + 2][::-1]))}


@pytest.mark.parametrize(("K", "tau", "theta", "Kc", "tau_i", "overshoot"),
                         [(1.5, 8.0, 3.0, 1.5, 6.0, 49.66), (1.0, 10.0, 2.5, 3.0, 10.0, None)])
def test_closed_loop_step_with_dead_time_is_that_of_the_delay_differential_loop(
        K, tau, theta, Kc, tau_i, overshoot):
    """The first case is the issue's `vcl analyse` example (the sampled model gave 50.46 %)."""
    res = _fopdt_pid(K, tau, theta, Kc=Kc, tau_i=tau_i)
    t, y = np.array(res["step"]["t"]), np.array(res["step"]["y"])
    ref = _reference_figures(fopdt_pi2(K, tau, theta, Kc, Kc / tau_i, 0.0), float(t[-1]))
    if overshoot is not None:
        assert ref["overshoot"] == pytest.approx(overshoot, abs=0.005)
    assert np.max(np.abs(y - np.interp(t, ref["t"], ref["y"]))) < 2e-5
    s = res["summary"]
    assert s["overshoot"] == pytest.approx(ref["overshoot"], abs=2e-3)
    assert s["rise_time"] == pytest.approx(ref["rise"], abs=2e-3)
    assert s["settling_time"] == pytest.approx(ref["settling"], abs=2e-3)
    note = next(n for n in res["notes"] if "closed-loop step response" in n)
    assert "interpolated linearly" in note and "exact dead time" not in note


def test_delayed_step_of_a_double_integral_controller():
    """A PI² loop (Kc + Ki1/s + Ki2/s², as a PID cannot be): the same solver, another structure."""
    import control

    from vcl.analysis.loop import _delay_loop_step

    K, tau, theta, kc, k1, k2 = 1.0, 10.0, 2.5, 3.0, 0.35, 0.053
    C = control.ss(control.tf([kc, k1, k2], [1.0, 0.0, 0.0]))
    G = control.ss(control.tf([K], [tau, 1.0]))
    n, h = 100, theta / 100
    steps = int(200.0 / h)
    y = _delay_loop_step(C, G, n, h, steps, 0)
    t = np.arange(steps + 1) * h
    ref = fopdt_pi2(K, tau, theta, kc, k1, k2).simulate(lambda s: 1.0 if s >= 0 else 0.0, t)
    assert np.max(np.abs(y - ref)) < 5e-5
    # Halving the samples multiplies the error by about 4: an O(h²) method, as the note says.
    y2 = _delay_loop_step(C, G, n // 2, 2 * h, steps // 2, 0)
    e1, e2 = np.max(np.abs(y - ref)), np.max(np.abs(y2 - ref[::2]))
    assert 3.0 < e2 / e1 < 5.0


def test_first_order_figures_are_the_closed_forms():
    """1/(tau s + 1): rise time tau ln 9, settling time tau ln 50, no overshoot; the 600-point
    grid of the step is 0.13 s wide, which the interpolated crossings do not show."""
    tau = 10.0
    sim = Simulation(REG.plant("fopdt")(), REG.controller("pid")())
    sim.set_plant_params({"K": 1.0, "tau": tau, "theta": 0.0})
    s = analyse(sim)["summary"]
    assert s["rise_time"] == pytest.approx(tau * math.log(9.0), abs=1e-3)
    assert s["settling_time"] == pytest.approx(tau * math.log(50.0), abs=1e-3)
    assert s["overshoot"] == pytest.approx(0.0, abs=1e-9)


def test_step_figures_interpolate_between_samples():
    # A damped oscillation sampled coarsely: peak, crossings and band exit between the samples.
    wn, zeta = 1.0, 0.3
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)

    def y(t: np.ndarray) -> np.ndarray:
        return 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)

    t = np.linspace(0.0, 40.0, 401)
    f = step_figures(t, y(t), 1.0)
    fine = np.linspace(0.0, 40.0, 4_000_001)
    yf = y(fine)
    assert f["peak_time"] == pytest.approx(math.pi / wd, abs=2e-3)
    assert f["overshoot"] == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)),
                                           abs=5e-3)
    t10 = fine[np.argmax(yf >= 0.1)]
    t90 = fine[np.argmax(yf >= 0.9)]
    assert f["rise_time"] == pytest.approx(t90 - t10, abs=2e-3)
    last_out = fine[np.nonzero(np.abs(yf - 1) > 0.02)[0][-1]]
    assert f["settling_time"] == pytest.approx(last_out, abs=5e-3)
