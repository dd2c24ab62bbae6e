"""A lab's checks (issue 10) against independent references: python-control's step_info and
step response of the closed loop built by hand, an analytic second-order response."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from vcl.engine import Simulation
from vcl.labs.checks import Response, check_run, evaluate
from vcl.labs.model import CheckSpec
from vcl.registry import default_registry
from vcl.signals import Signal

K, TAU, KC, TI = 1.0, 2.0, 2.0, 0.5  # a first-order plant under PI: overshoot from the zero


def _run(u_max: float = 1e6) -> Simulation:
    """The PI loop's response to a unit set-point step at t = 1 s, run by the engine to 21 s."""
    reg = default_registry([])
    sim = Simulation(reg.plants["fopdt"]({"K": K, "tau": TAU, "theta": 0.0}),
                     reg.controllers["pid"]({"Kc": KC, "tau_i": TI, "tau_d": 0.0,
                                             "u_max": u_max}))
    sim.set_mode("auto")
    sim.set_signal("setpoint:y", Signal(kind="step", amplitude=1.0, start=1.0))
    while sim.t < 21.0 - 1e-9:
        sim.advance(min(1000, round((21.0 - sim.t) / sim.settings.dt)))
    return sim


@pytest.fixture(scope="module")
def run() -> Simulation:
    return _run()


@pytest.fixture(scope="module")
def reference() -> tuple[dict, np.ndarray, np.ndarray]:
    """The same loop by hand: T = CG / (1 + CG), C = Kc (1 + 1/(Ti s)), G = K / (tau s + 1)."""
    g = control.tf([K], [TAU, 1.0])
    c = control.tf([KC * TI, KC], [TI, 0.0])
    loop = control.feedback(c * g, 1)
    t = np.linspace(0.0, 20.0, 200_001)
    _, y = control.step_response(loop, t)
    return control.step_info(loop, T=t), t, y


def _spec(metric: str, **kw) -> CheckSpec:
    return CheckSpec(metric=metric, after=1.0, until=21.0, **{"max": 1e9, **kw})


def test_overshoot_settling_and_rise_match_step_info(run, reference):
    info, _, _ = reference
    got = {r.metric: r.value for r in check_run(run, [_spec("overshoot"), _spec("settling_time"),
                                                      _spec("rise_time"), _spec("offset")])}
    assert got["overshoot"] == pytest.approx(info["Overshoot"], abs=0.01)  # per cent
    # One record interval (0.01 s): the checks see the recorded samples.
    assert got["settling_time"] == pytest.approx(info["SettlingTime"], abs=0.011)
    assert got["rise_time"] == pytest.approx(info["RiseTime"], abs=0.011)
    assert got["offset"] == pytest.approx(0.0, abs=1e-3)


def test_iae_and_itae_match_the_reference_response(run, reference):
    _, t, y = reference
    e = np.abs(1.0 - y)
    got = {r.metric: r.value for r in check_run(run, [_spec("iae"), _spec("itae")])}
    assert got["iae"] == pytest.approx(np.trapezoid(e, t), rel=1e-4)
    assert got["itae"] == pytest.approx(np.trapezoid(t * e, t), rel=1e-4)


def test_met_not_met_and_by_how_much(run, reference):
    info, _, _ = reference
    res = check_run(run, [_spec("overshoot", max=5.0), _spec("overshoot", max=25.0),
                          _spec("settling_time", max=6.0), _spec("mv_limit", max=None)])
    over5, over25, settle, free = res
    assert over5.status == "not met" and over5.margin == pytest.approx(5.0 - info["Overshoot"],
                                                                        abs=0.01)
    assert over25.status == "met" and over25.margin == pytest.approx(25 - info["Overshoot"],
                                                                      abs=0.01)
    assert "wanted ≤ 5%" in over5.text
    assert settle.status == "met" and settle.margin > 0
    assert free.status == "met" and free.text == "no MV limit hit"
    # The PI's first move is Kc x 1 = 2 > u_max = 1.5: the limit is hit.
    (limit,) = check_run(_run(u_max=1.5), [_spec("mv_limit", max=None)])
    assert limit.status == "not met" and limit.text == "an MV limit was hit"


def test_an_analytic_second_order_response():
    zeta, wn = 0.3, 2.0
    t = np.linspace(0.0, 15.0, 30_001)
    wd = wn * math.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2)
                                      * np.sin(wd * t))
    rs = Response(t, y, np.ones_like(t), np.zeros_like(t), now=15.0)
    over, settle = evaluate([CheckSpec(metric="overshoot", max=50.0),
                             CheckSpec(metric="settling_time", max=60.0)], [rs, rs])
    assert over.value == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)),
                                       rel=1e-4)
    # The 2 % envelope exp(-zeta wn t) / sqrt(1 - zeta^2) = 0.02 bounds the settling time.
    envelope = -math.log(0.02 * math.sqrt(1 - zeta**2)) / (zeta * wn)
    assert 0.8 * envelope < settle.value <= envelope


def test_pending_until_the_run_can_be_judged():
    res = evaluate([CheckSpec(metric="settling_time", max=10.0, after=1.0)], [None])
    assert res[0].status == "pending" and "t = 1 s" in res[0].text
    # Half a second after the step: not settled, and still time to settle within 10 s.
    t = np.linspace(1.0, 1.5, 51)
    rs = Response(t, 1 - np.exp(-(t - 1)), np.ones_like(t), np.zeros_like(t), now=1.5)
    res = evaluate([CheckSpec(metric="settling_time", max=10.0, after=1.0),
                    CheckSpec(metric="settling_time", max=0.2, after=1.0)], [rs, rs])
    assert res[0].status == "pending" and res[0].text == "not settled yet"
    assert res[1].status == "not met" and res[1].text.startswith("not settled within 0.2 s")
