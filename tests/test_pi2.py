"""PI² controller: ramp following through the real engine, Appendix A algebra, bumpless
transfer, anti-windup and the actions."""

from __future__ import annotations

import control
import numpy as np
import pytest
from vcl.controllers.pi2 import schemes

from tests._helpers import test_registry
from vcl.controller import Signals
from vcl.engine import EngineSettings, Simulation
from vcl.signals import Signal

REG = test_registry()
FOPDT, PID, PI2, MOTOR = (REG.plant("fopdt"), REG.controller("pid"), REG.controller("pi2"),
                          REG.plant("dc_motor"))
PLANT = {"K": 2.0, "tau": 3.0, "theta": 1.0}
SLOPE = 0.2


def _ramp_run(controller, seconds: float = 120.0) -> np.ndarray:
    sim = Simulation(FOPDT(PLANT), controller,
                     EngineSettings(dt=0.01, period_steps=50, record_every=10))
    sim.set_mode("auto")
    sim.set_signal("setpoint:y", Signal(kind="ramp", amplitude=SLOPE))
    rows = sim.advance(int(seconds / 0.01))
    return rows[:, sim.history.columns.index("e")]


def test_pi_ramp_error_is_analytic():
    Kc, tau_i = 0.5, 4.0
    e = _ramp_run(PID({"Kc": Kc, "tau_i": tau_i, "derivative": 0}))
    assert e[-1] == pytest.approx(SLOPE * tau_i / (PLANT["K"] * Kc), rel=1e-3)


@pytest.mark.parametrize("params", [
    {"scheme": 1, "Kc": 0.5, "Ki1": 0.2, "Ki2": 0.01},
    {"scheme": 2, "Kc": 0.5, "tau_i1": 4.0, "tau_i2": 12.0},
    {"scheme": 3, "Kc": 0.5, "tau_i1": 8.0},
    {"scheme": 4, "Kc": 0.5, "tau_b1": 3.0, "tau_b2": 36.0},
])
def test_pi2_follows_a_ramp_without_offset(params):
    e = _ramp_run(PI2(params), seconds=300.0)
    assert np.max(np.abs(e[-100:])) < 1e-3 * SLOPE * 3.0  # PI left 0.8 here


def _tf_equal(a, b) -> bool:
    w = np.logspace(-3, 2, 50)
    return np.allclose(a(1j * w), b(1j * w), rtol=1e-9)


def test_transfer_functions_follow_appendix_a():
    s = control.tf("s")
    Kc, t1, t2 = 1.7, 3.0, 11.0
    c2 = PI2({"scheme": 2, "Kc": Kc, "tau_i1": t1, "tau_i2": t2})
    assert _tf_equal(c2.transfer_function(c2.params, 0.001),
                     Kc * (1 + 1 / (t1 * s)) * (1 + 1 / (t2 * s)))
    # by hand: Ki1 = 1.7 (1/3 + 1/11) = 0.72121..., Ki2 = 1.7/33 = 0.051515...
    g = schemes.scheme1_from_series(Kc, t1, t2)
    assert (g.Ki1, g.Ki2) == pytest.approx((0.7212121212, 0.0515151515))
    c1 = PI2({"scheme": 1, "Kc": Kc, "Ki1": g.Ki1, "Ki2": g.Ki2})
    assert _tf_equal(c1.transfer_function(c1.params, 0.001), c2.transfer_function(c2.params, 0))
    # tau'_1 = 33/14, tau'_2 = 33
    b1, b2 = schemes.bl_from_series(t1, t2)
    assert (b1, b2) == pytest.approx((33 / 14, 33.0))
    c4 = PI2({"scheme": 4, "Kc": Kc, "tau_b1": b1, "tau_b2": b2})
    assert _tf_equal(c4.transfer_function(c4.params, 0.001), c2.transfer_function(c2.params, 0))
    # scheme 3 with tau_i is Belanger-Luyben with tau/2 and tau².
    c3 = PI2({"scheme": 3, "Kc": Kc, "tau_i1": 5.0})
    c4b = PI2({"scheme": 4, "Kc": Kc, "tau_b1": 2.5, "tau_b2": 25.0})
    assert _tf_equal(c3.transfer_function(c3.params, 0), c4b.transfer_function(c4b.params, 0))


def test_scheme1_to_scheme2_and_its_condition():
    # Kc = 2, Ki1 = 1, Ki2 = 0.1: 2 tau² ... roots of 0.1 t² - t + 2 = 0 are 5 +- sqrt(5).
    Kc, t1, t2 = schemes.series_from_scheme1(2.0, 1.0, 0.1)
    assert (t1, t2) == pytest.approx((5 - 5**0.5, 5 + 5**0.5))
    assert schemes.series_from_scheme1(2.0, 1.0, 0.2) is None  # 1 < 4·2·0.2 = 1.6
    assert schemes.series_from_bl(2.5, 25.0) == pytest.approx((5.0, 5.0))
    assert schemes.series_from_bl(2.5, 20.0) is None  # tau'_2 < 4 tau'_1²


@pytest.mark.parametrize("scheme", [1, 2, 3, 4])
def test_engine_runs_the_series_form_as_its_transfer_function(scheme):
    """Closed loop of each realisation against python-control's simulation of the same TF."""
    params = {1: {"Kc": 0.5, "Ki1": 0.2, "Ki2": 0.01}, 2: {"Kc": 0.5, "tau_i1": 4, "tau_i2": 12},
              3: {"Kc": 0.5, "tau_i1": 8}, 4: {"Kc": 0.5, "tau_b1": 3, "tau_b2": 36}}[scheme]
    ctrl = PI2({"scheme": scheme, **params})
    plant = {"K": 2.0, "tau": 3.0, "theta": 0.0}
    sim = Simulation(FOPDT(plant), ctrl)
    sim.set_mode("auto")
    sim.set_signal("setpoint:y", Signal(kind="step", amplitude=1.0))
    rows = sim.advance(20000)
    t, y = rows[:, 0], rows[:, sim.history.columns.index("y")]
    loop = control.feedback(ctrl.transfer_function(ctrl.params, 0.001) * control.tf([2], [3, 1]))
    _, yref = control.forced_response(loop, T=t, U=np.ones_like(t))
    assert np.max(np.abs(y - yref)) < 2e-3


@pytest.mark.parametrize("scheme", [1, 2, 3, 4])
def test_bumpless_manual_to_auto(scheme):
    sim = Simulation(FOPDT(PLANT), PI2({"scheme": scheme, "tau_i2": 30.0, "tau_b2": 30.0}))
    sim.set_bias("u", 0.7)
    sim.advance(5000)
    sim.set_signal("setpoint:y", Signal(kind="constant", offset=3.0))
    u_before = sim.probe()[0][0]
    sim.set_mode("auto")
    rows = sim.advance(10)
    u = rows[:, sim.history.columns.index("u")]
    assert u[0] == pytest.approx(u_before, abs=1e-9)


def test_anti_windup_holds_the_integrators():
    ctrl = PI2({"scheme": 3, "Kc": 1.0, "tau_i1": 5.0, "u_max": 1.0})
    sim = Simulation(FOPDT(PLANT), ctrl)
    sim.set_mode("auto")
    sim.set_signal("setpoint:y", Signal(kind="constant", offset=10.0))  # needs u = 5
    sim.advance(30000)
    x_hold = sim.xc.copy()
    sim.advance(30000)
    assert np.allclose(sim.xc, x_hold)  # clipped and pushed further out: nothing integrates
    assert sim.probe()[0][0] == pytest.approx(1.0)


def test_initial_state_gives_the_applied_output():
    ctrl = PI2({"scheme": 2, "Kc": 2.0, "tau_i1": 3.0, "tau_i2": 7.0})
    sig = Signals(r=np.array([1.0]), y=np.array([0.4]), u=np.array([2.5]), bias=np.array([0.1]))
    xc, bias = ctrl.initial_state(sig, ctrl.params, 0.001)
    e = 0.6
    assert bias[0] + 2.0 * (e + xc[0] / 3.0) + xc[1] / 7.0 == pytest.approx(2.5)


def test_tune_action_message_and_values():
    ctrl = PI2({"scheme": 3})
    res = ctrl.run_action("tune_fopdt", FOPDT({"K": 1, "tau": 10, "theta": 2.5}), lambda *a: None)
    assert "θ/τ = 0.25" in res.message
    assert res.params["Kc"] == pytest.approx(3.2027, rel=1e-4)
    assert f"{res.params['Kc']:.4g}" in res.message
    assert res.details["stable"]


def test_scheme1_says_when_it_has_no_scheme2_form():
    ctrl = PI2({"scheme": 1})
    res = ctrl.run_action("optimise_itae", FOPDT({"K": 1, "tau": 10, "theta": 2.5}),
                          lambda *a: None)
    p = res.params
    assert (p["Ki1"] ** 2 < 4 * p["Kc"] * p["Ki2"]) == ("no real scheme-2 form" in res.message)


def test_actions_need_an_fopdt_plant():
    with pytest.raises(ValueError, match="plant"):
        PI2().run_action("tune_fopdt", MOTOR(), lambda *a: None)
    with pytest.raises(ValueError, match="theta"):
        PI2().run_action("tune_fopdt", FOPDT({"theta": 0}), lambda *a: None)


@pytest.mark.parametrize(("gains", "complex_zeros"), [
    # Ki1² against 4·Kc·Ki2 by hand: 0.01 < 0.04, 1 > 0.04, 0.36 < 0.4, 0.49 > 0.4.
    ({"Kc": 1.0, "Ki1": 0.1, "Ki2": 0.01}, True),
    ({"Kc": 1.0, "Ki1": 1.0, "Ki2": 0.01}, False),
    ({"Kc": 2.0, "Ki1": 0.6, "Ki2": 0.05}, True),
    ({"Kc": 2.0, "Ki1": 0.7, "Ki2": 0.05}, False),
])
def test_notes_say_when_typed_scheme1_gains_have_no_scheme2_form(gains, complex_zeros):
    ctrl = PI2({"scheme": 1, **gains})
    notes = ctrl.notes()
    assert any("no real scheme-2 form" in n for n in notes) == complex_zeros
    # The same gains in another scheme are not scheme-1 gains: nothing to say.
    assert PI2({"scheme": 2, **gains}).notes() == []
    # Changed by hand (as set_params does): the note follows the current values.
    ctrl.params = dict(ctrl.params, Ki1=10.0)
    assert ctrl.notes() == []


def test_controller_notes_default_to_none():
    assert PID().notes() == []


def test_each_time_parameter_has_one_unit_in_the_page_and_the_export():
    """tau'_2 of (A-1) multiplies 1/s², so it is in s²; tau_i1, tau_i2 multiply 1/s."""
    from vcl.export import header_lines

    units = {p.name: p.unit for p in PI2.parameters}
    assert units["tau_i1"] == units["tau_i2"] == "s" and units["tau_b2"] == "s²"
    sim = Simulation(FOPDT(PLANT), PI2({"scheme": 4, "tau_b1": 3.0, "tau_b2": 36.0}))
    head = "\n".join(header_lines(sim))
    assert "controller parameter: tau_b2 = 36 s² (" in head
    assert "controller parameter: tau_i2 = 10 s (" in head
    # Scheme 4 uses tau_b2, not tau_i2:
    # Kc (1 + 1/(3 s) + 1/(36 s²)) = Kc (36 s² + 12 s + 1)/(36 s²).
    ctrl = PI2({"scheme": 4, "Kc": 2.0, "tau_b1": 3.0, "tau_i1": 999.0, "tau_i2": 999.0,
                "tau_b2": 36.0})
    s = control.tf("s")
    assert _tf_equal(ctrl.transfer_function(ctrl.params, 0),
                     2.0 * (36 * s**2 + 12 * s + 1) / (36 * s**2))


def _used_by(scheme: int) -> set[str]:
    """Parameters that change the transfer function of ``scheme`` (found by perturbing each)."""
    base = PI2({"scheme": scheme, "Kc": 1.3, "Ki1": 0.4, "Ki2": 0.02, "tau_i1": 6.0,
                "tau_i2": 9.0, "tau_b1": 4.0, "tau_b2": 70.0})
    ref = base.transfer_function(base.params, 0.001)
    used = set()
    for p in PI2.parameters:
        if p.name in ("scheme", "u_min", "u_max"):
            continue
        other = PI2(dict(base.params, **{p.name: base.params[p.name] * 1.5}))
        if not _tf_equal(other.transfer_function(other.params, 0.001), ref):
            used.add(p.name)
    return used


@pytest.mark.parametrize("scheme", [1, 2, 3, 4])
def test_the_page_shows_exactly_the_parameters_of_the_scheme(scheme):
    """shown_when against the transfer function: a parameter is shown iff it changes C(s)."""
    shown = set()
    for p in PI2.parameters:
        cond = p.info()["shown_when"]
        if all(float(scheme) in values for values in cond.values()) and p.name not in (
                "scheme", "u_min", "u_max"):
            shown.add(p.name)
    assert shown == _used_by(scheme)


# -- a change of scheme mid-run (issue 4) ---------------------------------------------------------
# Each pair: the controller before, and by hand from Appendix A the parameters after the change.
# Kc 3.2, tau_i 9 s (scheme 3) is, by (A-15)-(A-16), Ki1 = 3.2·2/9, Ki2 = 3.2/81; by (A-4)-(A-5)
# tau'_1 = 81/18 = 4.5 s, tau'_2 = 81 s². Scheme 2 with 4 s and 12 s: Ki1 = 3.2 (1/4 + 1/12),
# Ki2 = 3.2/48; tau'_1 = 48/16 = 3 s, tau'_2 = 48 s².
CONVERSIONS = [
    ({"scheme": 3, "Kc": 3.2, "tau_i1": 9.0}, 1, {"Ki1": 6.4 / 9, "Ki2": 3.2 / 81}),
    ({"scheme": 3, "Kc": 3.2, "tau_i1": 9.0}, 4, {"tau_b1": 4.5, "tau_b2": 81.0}),
    ({"scheme": 2, "Kc": 3.2, "tau_i1": 4.0, "tau_i2": 12.0}, 1,
     {"Ki1": 3.2 * (1 / 4 + 1 / 12), "Ki2": 3.2 / 48}),
    ({"scheme": 2, "Kc": 3.2, "tau_i1": 4.0, "tau_i2": 12.0}, 4, {"tau_b1": 3.0, "tau_b2": 48.0}),
    ({"scheme": 1, "Kc": 3.2, "Ki1": 3.2 / 3, "Ki2": 3.2 / 48}, 2,
     {"tau_i1": 4.0, "tau_i2": 12.0}),
    ({"scheme": 1, "Kc": 3.2, "Ki1": 6.4 / 9, "Ki2": 3.2 / 81}, 3, {"tau_i1": 9.0}),
    ({"scheme": 4, "Kc": 3.2, "tau_b1": 4.5, "tau_b2": 81.0}, 3, {"tau_i1": 9.0}),
    ({"scheme": 4, "Kc": 3.2, "tau_b1": 3.0, "tau_b2": 48.0}, 2, {"tau_i1": 4.0, "tau_i2": 12.0}),
]


def _ramp_sim(params) -> Simulation:
    sim = Simulation(FOPDT({"K": 1.0, "tau": 10.0, "theta": 2.5}), PI2(params),
                     EngineSettings(dt=0.01, period_steps=50, record_every=1))
    sim.set_mode("auto")
    sim.set_signal("setpoint:y", Signal(kind="ramp", amplitude=1.0))
    return sim


@pytest.mark.parametrize(("before", "scheme", "expected"), CONVERSIONS)
def test_a_scheme_change_converts_the_tuning_and_the_mv_goes_on(before, scheme, expected):
    """The converted controller is Appendix A's, and the MV after the change is the MV the old
    controller would have given (the same transfer function and the same integral of e)."""
    changed, reference = _ramp_sim(before), _ramp_sim(before)
    iu = changed.history.columns.index("u")
    changed.advance(6000)
    reference.advance(6000)
    changed.set_controller_params({"scheme": scheme})
    for name, value in expected.items():
        assert changed.controller.params[name] == pytest.approx(value, rel=1e-9)
    assert changed.controller.notes() == []
    after, ref = changed.advance(3000)[:, iu], reference.advance(3000)[:, iu]
    assert np.max(np.abs(after - ref)) < 1e-6 * np.max(np.abs(ref))


def test_a_scheme_change_without_a_real_form_keeps_the_mv_continuous_and_says_so():
    # Ki1² = 0.04 < 4·Kc·Ki2 = 4·1·0.02: complex zeros, no scheme-2 controller is the same.
    sim = _ramp_sim({"scheme": 1, "Kc": 1.0, "Ki1": 0.2, "Ki2": 0.02,
                     "tau_i1": 7.0, "tau_i2": 11.0})
    iu = sim.history.columns.index("u")
    u_before = sim.advance(6000)[:, iu]
    sim.set_controller_params({"scheme": 2})
    u_after = sim.advance(100)[:, iu]
    step = np.max(np.abs(np.diff(u_before[-50:])))  # the MV's largest move per row before
    assert abs(u_after[0] - u_before[-1]) < 2 * step
    assert sim.controller.params["tau_i1"] == 7.0 and sim.controller.params["tau_i2"] == 11.0
    (note,) = sim.controller.notes()
    assert "scheme 1 to scheme 2" in note and "Ki1² < 4·Kc·Ki2" in note
    sim.set_controller_params({"Kc": 2.0})  # the note is about the converted values only
    assert sim.controller.notes() == []


def test_values_given_with_the_scheme_win_over_the_conversion():
    sim = _ramp_sim({"scheme": 3, "Kc": 3.2, "tau_i1": 9.0})
    sim.advance(100)
    sim.set_controller_params({"scheme": 1, "Ki1": 0.5})
    assert sim.controller.params["Ki1"] == 0.5
    assert sim.controller.params["Ki2"] == pytest.approx(3.2 / 81, rel=1e-12)
