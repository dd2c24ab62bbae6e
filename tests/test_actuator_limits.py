"""Actuator limits (issue 11, "Honest limits"): a plant's MVs saturate where the device does.

The DC motor's armature voltage is limited to -24 ... 24 V. The references are independent of
the lab: the motor's DC gain from its transfer function (python-control), and the saturated PI
loop with conditional integration integrated by scipy's DOP853 from the motor's equations
written out here.
"""

from __future__ import annotations

from dataclasses import replace

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tests._helpers import test_registry
from vcl.checks import ContractError, check_plant
from vcl.engine import EngineSettings, Simulation
from vcl.signals import Signal

J, B, K, R, L = 0.01, 0.1, 0.01, 1.0, 0.5  # DESIGN.md section 4
V_MAX = 24.0


def _sim(**pid: float) -> Simulation:
    reg = test_registry()
    return Simulation(reg.plant("dc_motor")(), reg.controller("pid")(pid),
                      EngineSettings(record_every=1))


def _column(sim: Simulation, name: str) -> tuple[np.ndarray, np.ndarray]:
    cols, data = sim.history.table()
    return data[:, 0], data[:, cols.index(name)]


def test_the_motor_declares_its_supply():
    reg = test_registry()
    motor = reg.plant("dc_motor")()
    assert motor.inputs[0].limits == (-V_MAX, V_MAX)
    assert reg.plant("dc_motor").info(motor)["inputs"][0]["limits"] == [-V_MAX, V_MAX]


def test_a_bias_beyond_the_supply_is_applied_at_the_limit_in_manual():
    sim = _sim()
    sim.set_bias("V", 100.0)
    sim.advance(8000)
    _, v = _column(sim, "V")
    _, w = _column(sim, "omega")
    assert np.all(v == V_MAX)
    G = control.tf([K], np.polyadd(np.polymul([J, B], [L, R]), [K * K]))
    assert w[-1] == pytest.approx(V_MAX * control.dcgain(G), rel=1e-3)  # 2.398 rad/s, not 9.99


def _motor_pi(kc: float, tau_i: float, r: float, t_end: float, anti_windup: bool):
    """omega(t), V(t) of the saturated PI speed loop (set point step r at t = 0, from rest)."""

    def law(w, z):
        e = r - w
        return kc * (e + z / tau_i), e

    def rhs(t, x):
        _, w, i, z = x
        u, e = law(w, z)
        v = min(max(u, -V_MAX), V_MAX)
        winding = anti_windup and ((u > V_MAX and kc * e > 0) or (u < -V_MAX and kc * e < 0))
        return [w, (K * i - B * w) / J, (v - R * i - K * w) / L, 0.0 if winding else e]

    t = np.linspace(0.0, t_end, 2001)
    sol = solve_ivp(rhs, (0.0, t_end), [0.0, 0.0, 0.0, 0.0], method="DOP853", t_eval=t,
                    rtol=1e-10, atol=1e-12, max_step=1e-3)
    u = np.array([law(w, z)[0] for w, z in zip(sol.y[1], sol.y[3], strict=True)])
    return t, sol.y[1], np.clip(u, -V_MAX, V_MAX)


def test_a_saturated_pi_loop_integrates_conditionally_as_an_independent_model():
    """Kc = 50, tau_i = 0.5 s and a 2 rad/s step ask 100 V: V sits at 24 V for a while, and
    the integral holds meanwhile (conditional integration); winding up would overshoot more."""
    kc, tau_i, r, t_end = 50.0, 0.5, 2.0, 4.0
    sim = _sim(Kc=kc, tau_i=tau_i, derivative=0)
    sim.set_pairing((("V", "omega"),))
    sim.set_mode("auto")
    sim.set_signal("setpoint:omega", Signal("step", amplitude=r))
    sim.advance(round(t_end / sim.settings.dt) + 1)
    t, w = _column(sim, "omega")
    _, v = _column(sim, "V")
    t_ref, w_ref, v_ref = _motor_pi(kc, tau_i, r, t_end, anti_windup=True)
    assert np.max(np.abs(np.interp(t_ref, t, w) - w_ref)) < 2e-3
    assert np.max(np.abs(np.interp(t_ref, t, v) - v_ref)) < 0.5
    assert v.max() == pytest.approx(V_MAX) and np.mean(v == V_MAX) > 0.05  # it does saturate
    _, w_wound, _ = _motor_pi(kc, tau_i, r, t_end, anti_windup=False)
    overshoot, wound = (w.max() - r) / r, (w_wound.max() - r) / r
    assert overshoot < wound - 0.05, (overshoot, wound)


def test_the_controllers_own_limits_narrow_the_actuators():
    sim = _sim(Kc=50, tau_i=0.5, derivative=0, u_max=5.0)
    sim.set_pairing((("V", "omega"),))
    sim.set_mode("auto")
    sim.set_signal("setpoint:omega", Signal("step", amplitude=2.0))
    sim.advance(3000)
    _, v = _column(sim, "V")
    assert v.max() == pytest.approx(5.0)
    sim2 = _sim(Kc=50, tau_i=0.5, derivative=0, u_max=1e6)  # wider than the supply: 24 V
    sim2.set_pairing((("V", "omega"),))
    sim2.set_mode("auto")
    sim2.set_signal("setpoint:omega", Signal("step", amplitude=2.0))
    sim2.advance(3000)
    assert _column(sim2, "V")[1].max() == pytest.approx(V_MAX)


def test_limits_are_checked_by_the_contract():
    reg = test_registry()
    motor = reg.plant("dc_motor")

    class Backwards(motor):  # type: ignore[misc, valid-type]
        inputs = (replace(motor.inputs[0], limits=(24.0, -24.0)),)

    class OnAState(motor):  # type: ignore[misc, valid-type]
        states = (replace(motor.states[0], limits=(0.0, 1.0)), *motor.states[1:])

    for bad, words in ((Backwards, "low < high"), (OnAState, "only a manipulated")):
        with pytest.raises(ContractError, match=words):
            check_plant(bad)


def _manual(plant: str, params: dict[str, float] | None = None) -> Simulation:
    reg = test_registry()
    return Simulation(reg.plant(plant)(params or {}), reg.controller("pid")(),
                      EngineSettings(record_every=1))


def test_the_tank_cascades_pump_cannot_draw_water_back_nor_exceed_5_m3_s():
    # One tank, tau = 1 s, K = 1: h(t) = K q_applied (1 - exp(-t)) from empty, analytically.
    for asked, applied in ((40.0, 5.0), (-3.0, 0.0)):
        sim = _manual("tank_cascade", {"n": 1, "tau": 1.0, "K": 1.0})
        sim.set_bias("q", asked)
        sim.advance(3000)
        t, h = _column(sim, "h1")
        assert np.all(_column(sim, "q")[1] == applied)
        assert h[-1] == pytest.approx(applied * (1 - np.exp(-t[-1])), abs=1e-9)


def test_the_cstrs_coolant_is_liquid_water_and_its_valve_shuts_or_opens_fully():
    # The level's rate is (F0 - F_applied) / (pi r^2) whatever c and T do: integrate it by hand.
    r, f0 = 0.219, 0.1
    for asked, applied in ((1.0, 0.25), (-0.5, 0.0)):
        sim = _manual("cstr")
        h0 = sim.plant.x0()[2]
        sim.set_bias("F", asked)
        sim.advance(1000)
        t, h = _column(sim, "h")
        assert np.all(_column(sim, "F")[1] == applied)
        assert h[-1] - h0 == pytest.approx((f0 - applied) / (np.pi * r * r) * t[-1], rel=1e-9)
    for asked, applied in ((500.0, 373.15), (100.0, 273.15)):
        sim = _manual("cstr")
        sim.set_bias("Tc", asked)
        sim.advance(10)
        assert np.all(_column(sim, "Tc")[1] == applied)
