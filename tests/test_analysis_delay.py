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
    from vcl.controller import error_feedback

    K, tau, theta, kc, k1, k2 = 1.0, 10.0, 2.5, 3.0, 0.35, 0.053
    C = error_feedback(control.tf([kc, k1, k2], [1.0, 0.0, 0.0]), [0], 1)
    G = control.ss(control.tf([K], [tau, 1.0]))
    n, h = 100, theta / 100
    steps = int(200.0 / h)
    y = _delay_loop_step(C, G, n, h, steps, 0, [0])
    t = np.arange(steps + 1) * h
    ref = fopdt_pi2(K, tau, theta, kc, k1, k2).simulate(lambda s: 1.0 if s >= 0 else 0.0, t)
    assert np.max(np.abs(y - ref)) < 5e-5
    # Halving the samples multiplies the error by about 4: an O(h²) method, as the note says.
    y2 = _delay_loop_step(C, G, n // 2, 2 * h, steps // 2, 0, [0])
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


# -- poles and zeros reported for what they are (issue 12) ---------------------------------------
def _pi_quasi_root(K: float, tau: float, theta: float, Kc: float, ti: float,
                   s0: complex) -> complex:
    """Newton on s (tau s + 1) ti + K Kc (ti s + 1) e^(-theta s) = 0, by hand."""
    s = complex(s0)
    for _ in range(100):
        ex = K * Kc * np.exp(-theta * s)
        f = s * (tau * s + 1) * ti + ex * (ti * s + 1)
        df = (2 * tau * s + 1) * ti + ex * (ti - theta * (ti * s + 1))
        s -= f / df
    return s


def test_open_loop_fopdt_is_one_pole_and_a_dead_time():
    sim = Simulation(REG.plant("fopdt")(), REG.controller("pid")())
    sim.set_plant_params({"K": 1.5, "tau": 8.0, "theta": 3.0})
    res = json.loads(json.dumps(analyse(sim), allow_nan=False))
    assert [(p["re"], p["im"]) for p in res["poles"]] == [(pytest.approx(-1 / 8.0), 0.0)]
    assert res["zeros"] == []
    text = res["summary"]["text"]
    assert text[0] == "The plant is stable (1 pole and a dead time of 3 s)."
    assert sum(line.startswith("Pole ") for line in text) == 1


def test_closed_loop_poles_with_dead_time_are_exact_roots_or_marked_pade():
    K, tau, theta, Kc, ti = 1.5, 8.0, 3.0, 1.5, 6.0
    res = _fopdt_pid(K, tau, theta, Kc=Kc, tau_i=ti)
    rows = res["summary"]["poles"]
    import control

    # An independent set of starting points: python-control's Padé of order 10.
    pn, pd = control.pade(theta, 10)
    char = np.polyadd(np.polymul(np.polymul([ti, 0.0], [tau, 1.0]), pd),
                      K * Kc * np.polymul([ti, 1.0], pn))
    starts = np.roots(char)
    dominant = sorted({complex(round(z.real, 9), round(z.imag, 9)) for z in
                       (_pi_quasi_root(K, tau, theta, Kc, ti, s0) for s0 in starts
                        if s0.real > -1.0)}, key=lambda z: -z.real)[:3]
    exact = [complex(p["re"], p["im"]) for p in rows if not p["approximate"]]
    for z in dominant:  # the slowest exact roots are all reported, as exact
        assert min(abs(np.array(exact) - z)) < 1e-8
    for z in exact:
        f = z * (tau * z + 1) * ti + K * Kc * (ti * z + 1) * np.exp(-theta * z)
        assert abs(f) < 1e-9
    text = res["summary"]["text"]
    n_approx = sum(p["approximate"] for p in rows)
    assert n_approx >= 1 and sum("(Padé approximation)" in t for t in text) == n_approx
    assert f"{len(exact)} exact roots of the characteristic equation" in text[0]
    assert not any(t.startswith("Steady-state error") and "e-" in t for t in text)
    assert "Steady-state error to a unit step: 0 %." in text


def test_an_unstable_loop_has_no_dc_gain_or_bandwidth():
    K, tau, theta, Kc, ti = 1.0, 10.0, 2.5, 8.0, 10.0
    # Unstable: the exact quasi-polynomial has a root in the right half plane (Newton from the
    # crossover region), independently of the lab.
    s = _pi_quasi_root(K, tau, theta, Kc, ti, complex(0.1, 0.8))
    assert s.real > 0
    res = _fopdt_pid(K, tau, theta, Kc=Kc, tau_i=ti)
    summ = res["summary"]
    assert summ["stability"] == "unstable"
    assert summ["dc_gain"] is None and summ["bandwidth"] is None
    assert not any(t.startswith(("DC gain", "Bandwidth")) for t in summ["text"])
    top = max((p for p in summ["poles"]), key=lambda p: p["re"])
    assert not top["approximate"] and complex(top["re"], abs(top["im"])) == pytest.approx(
        complex(s.real, abs(s.imag)), abs=1e-8)
