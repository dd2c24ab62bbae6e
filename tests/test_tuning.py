"""Table 3-1 correlations against hand computation; the optimiser's optimum; the fit."""

from __future__ import annotations

import numpy as np
import pytest
from vcl.controllers.pi2.correlations import REGENERATED, correlation
from vcl.controllers.pi2.itae import RampITAE, optimise, to_scaled
from vcl.controllers.pi2.replicate import Point, fit, ratios

from tests._delay_loop import exact_phase_margin, printed_row
from tests._helpers import test_registry

REG = test_registry()


def test_scheme3_by_hand():
    # theta/tau = 0.25: 0.25^-0.7868 = exp(0.7868 ln 4) = 2.97646, K Kc = 1.0760 x that = 3.20268;
    # tau/tau_i = 0.4317 x 0.25^-0.6820 = 0.4317 x 2.57398 = 1.11119.
    p = correlation(3, 2.0, 10.0, 2.5)
    assert p["Kc"] == pytest.approx(3.20268 / 2.0, rel=1e-4)
    assert p["tau_i1"] == pytest.approx(10.0 / 1.11119, rel=1e-4)
    assert p["tau_i2"] == p["tau_i1"]


def test_gain_row_switches_above_one():
    # theta/tau = 4 (> 1, the corrected condition): K Kc = 0.8318 x 4^-0.0964 = 0.72775.
    assert correlation(3, 1.0, 1.0, 4.0)["Kc"] == pytest.approx(0.72775, rel=1e-4)
    # theta/tau = 1 takes the first row: 1.0760.
    assert correlation(3, 1.0, 1.0, 1.0)["Kc"] == pytest.approx(1.0760)


def test_scheme2_by_hand():
    # theta/tau = 2, K = 0.5, tau = 4: K Kc = 0.8480 x 2^-0.16 = 0.75898;
    # tau/tau_i1 = 0.4880 x 2^-0.5501 = 0.33329; tau/tau_i2 = 0.3805 x 2^-0.8150 = 0.21628.
    p = correlation(2, 0.5, 4.0, 8.0)
    assert p["Kc"] == pytest.approx(0.75898 / 0.5, rel=1e-4)
    assert p["tau_i1"] == pytest.approx(4.0 / 0.33329, rel=1e-4)
    assert p["tau_i2"] == pytest.approx(4.0 / 0.21628, rel=1e-4)


def test_printed_scheme1_by_hand_and_unstable():
    # theta/tau = 0.5, K = tau = 1: tau K Ki1 = 0.2892 x 0.5^-1.7942 = 1.00301,
    # tau² K Ki2 = 1.2358 x 0.5^-1.0495 = 2.55787.
    p = correlation(1, 1.0, 1.0, 0.5, printed=True)
    assert (p["Ki1"], p["Ki2"]) == pytest.approx((1.00301, 2.55787), rel=1e-4)
    _, tail = RampITAE(1, 0.5).evaluate(to_scaled(1, 1.0, 1.0, p))
    assert tail > 0.01  # the ramp is not followed: DESIGN.md item 14


@pytest.mark.parametrize("ratio", list(ratios(10)))
def test_one_click_tunings_settle(ratio):
    """"Tune from FOPDT" never applies a tuning whose ramp error does not die out."""
    plant = REG.plant("fopdt")({"K": 1.0, "tau": 2.0, "theta": 2.0 * float(ratio)})
    for scheme in (1, 2, 3):
        res = REG.controller("pi2")({"scheme": scheme}).run_action("tune_fopdt", plant,
                                                                     lambda *a: None)
        x = to_scaled(scheme, 1.0, 2.0, res.params)
        _, tail = RampITAE(scheme, float(ratio), 3000, span=40.0).evaluate(x)
        assert tail < 0.02, (scheme, ratio, res.message)
    assert REGENERATED[1].source == "vcl replicate pi2"


def test_printed_scheme3_row_fails_at_the_end_of_its_range():
    # At theta/tau = 50 the printed scheme-3 row gives a ramp error that grows with time.
    x = to_scaled(3, 1.0, 1.0, correlation(3, 1.0, 1.0, 50.0))
    tails = [RampITAE(3, 50.0, 4000, span=s).evaluate(x)[1] for s in (30.0, 60.0)]
    assert tails[1] > tails[0] > 0.05


@pytest.mark.parametrize("scheme,theta", [(3, 2.5), (2, 10.0), (1, 5.0)])
def test_optimum_is_a_local_minimum_near_the_correlation(scheme, theta):
    K, tau = 1.0, 10.0
    best = optimise(scheme, K, tau, theta)
    model = RampITAE(scheme, theta / tau)
    f0 = model.cost(best.scaled)
    for i in range(best.scaled.size):
        for factor in (0.97, 1.03):
            x = best.scaled.copy()
            x[i] *= factor
            assert model.cost(x) > f0
    start = to_scaled(scheme, K, tau, correlation(scheme, K, tau, theta))
    assert np.all(np.abs(np.log(best.scaled / start)) < np.log(2.0))
    assert best.itae <= best.start_itae


def test_fit_recovers_a_power_law():
    r = ratios(25)
    pts = [Point(3, float(x), (1.2 * x**-0.8 if x <= 1 else 0.9 * x**-0.1), 0.4 * x**-0.7,
                 float("nan"), 1.0, 1.0, 1, 0.0, 0.0, True) for x in r]
    rule = fit(pts, 3)
    assert (rule.gain_low.a, rule.gain_low.b) == pytest.approx((1.2, -0.8))
    assert (rule.gain_high.a, rule.gain_high.b) == pytest.approx((0.9, -0.1))
    assert (rule.first.a, rule.first.b) == pytest.approx((0.4, -0.7))


def test_replicate_writes_to_replication_pi2_when_no_out_is_given(capsys):
    """`vcl replicate pi2` as the issue writes it parses, and --help names the default folder."""
    from pathlib import Path

    from vcl.cli import build_parser
    from vcl.commands.replicate import out_dir

    parser = build_parser()
    assert out_dir(parser.parse_args(["replicate", "pi2"])) == Path("replication-pi2")
    assert out_dir(parser.parse_args(["replicate", "pi2", "--out", "x/y"])) == Path("x/y")
    with pytest.raises(SystemExit):
        parser.parse_args(["replicate", "--help"])
    assert "./replication-pi2" in " ".join(capsys.readouterr().out.split())


# -- settled, slow or unstable (issue 4) ----------------------------------------------------------
def _exact_root(K, tau, theta, values, scheme, s0):
    """A root of the exact characteristic quasi-polynomial of the FOPDT loop, by Newton from s0:
    s²(tau s + 1) + K e^(-theta s)(Kc s² + Ki1 s + Ki2) = 0 (no Padé approximation)."""
    from vcl.controllers.pi2.schemes import scheme1_gains

    g = scheme1_gains(scheme, values)
    s = complex(s0)
    for _ in range(100):
        n = g.Kc * s * s + g.Ki1 * s + g.Ki2
        dn = 2 * g.Kc * s + g.Ki1
        ex = K * np.exp(-theta * s)
        f = s * s * (tau * s + 1) + ex * n
        df = 3 * tau * s * s + 2 * s + ex * (dn - theta * n)
        step = f / df
        s -= step
        if abs(step) < 1e-14 * max(1.0, abs(s)):
            break
    assert abs(s * s * (tau * s + 1) + K * np.exp(-theta * s) * (g.Kc * s * s + g.Ki1 * s
                                                                   + g.Ki2)) < 1e-10
    return s


def _dominant(poles):
    return poles[np.argmax(poles.real)]


@pytest.mark.parametrize(("K", "tau", "theta"), [(1.0, 10.0, 10.0), (1.0, 2.0, 20.0)])
def test_belanger_luyben_on_figure_3_6_plants_is_slow_not_unstable(K, tau, theta):
    """The theta ~ tau plant of the issue: stable (the exact delay's dominant root is in the left
    half plane, time constant 528 s), so the message says slow, never unstable."""
    from vcl.controllers.pi2.verdict import closed_loop_poles, ramp_verdict

    values = correlation(4, K, tau, theta)
    s = _exact_root(K, tau, theta, values, 4, _dominant(closed_loop_poles(4, K, tau, theta,
                                                                           values)))
    assert s.real < 0
    verdict = ramp_verdict(4, K, tau, theta, values)
    assert verdict.kind == "slow"
    assert verdict.slowest == pytest.approx(-1.0 / s.real, rel=0.01)
    assert verdict.slowest > verdict.horizon / 3  # e^-3: the error is still there at the end
    res = REG.controller("pi2")({"scheme": 4}).run_action(
        "tune_fopdt", REG.plant("fopdt")({"K": K, "tau": tau, "theta": theta}), lambda *a: None)
    assert "unstable" not in res.message and "stable but slow" in res.message
    assert res.details["stable"] and not res.details["settles"]


def test_an_unstable_loop_is_called_unstable():
    # Scheme 3 with three times Table 3-1's gain on K 1, tau 10, theta 10: the exact
    # quasi-polynomial has a root in the right half plane.
    from vcl.controllers.pi2.verdict import closed_loop_poles, ramp_verdict

    values = correlation(3, 1.0, 10.0, 10.0)
    values["Kc"] *= 3
    s = _exact_root(1.0, 10.0, 10.0, values, 3,
                    _dominant(closed_loop_poles(3, 1.0, 10.0, 10.0, values)))
    assert s.real > 0
    verdict = ramp_verdict(3, 1.0, 10.0, 10.0, values)
    assert verdict.kind == "unstable" and "unstable" in verdict.text()


def test_table_3_1_on_the_theta_near_tau_plant_settles():
    from vcl.controllers.pi2.verdict import ramp_verdict

    assert ramp_verdict(3, 1.0, 10.0, 10.0, correlation(3, 1.0, 10.0, 10.0)).kind == "settled"


# -- the printed scheme-1 rows, read literally (issue 12) ------------------------------------------
def _printed_scheme1(r: float) -> tuple[float, float, float]:
    return printed_row(1, r)


def _exact_phase_margin(r: float) -> float:
    return exact_phase_margin(*_printed_scheme1(r), r)[0]


def test_printed_scheme1_rows_lose_the_loop_from_0_384():
    """Where the literal rows go unstable: the exact phase margin crosses 0 at theta/tau = 0.3841,
    and the roots of the exact quasi-polynomial cross the imaginary axis there."""
    from scipy.optimize import brentq
    from vcl.controllers.pi2.correlations import PRINTED_SCHEME1_UNSTABLE_FROM
    from vcl.controllers.pi2.verdict import closed_loop_poles

    critical = brentq(_exact_phase_margin, 0.3, 0.5, xtol=1e-6)
    assert critical == pytest.approx(0.3841, abs=2e-4)
    assert PRINTED_SCHEME1_UNSTABLE_FROM == pytest.approx(critical, abs=1e-3)
    assert _exact_phase_margin(0.25) == pytest.approx(43.7, abs=0.1)  # stable there
    for r in (0.1, 0.2, 0.3):
        assert _exact_phase_margin(r) > 20
    for r, sign in ((0.37, -1), (0.38, -1), (0.39, 1), (0.5, 1), (1.0, 1), (5.0, 1), (50.0, 1)):
        kc, k1, k2 = _printed_scheme1(r)
        values = {"Kc": kc, "Ki1": k1, "Ki2": k2}
        s = _exact_root(1.0, 1.0, r, values, 1,
                        _dominant(closed_loop_poles(1, 1.0, 1.0, r, values)))
        assert np.sign(s.real) == sign, (r, s)


def test_printed_scheme1_rows_ring_but_settle_on_experiment_10s_plant():
    """theta/tau = 0.25: stable, the ramp followed, an ITAE 13.9 times the optimum (the ITAE of
    both tunings from an independent method-of-steps simulation, not the lab's)."""
    from vcl.controllers.pi2.verdict import ramp_verdict

    from tests._delay_loop import fopdt_pi2, itae, ramp_error

    K, tau, theta = 1.0, 10.0, 2.5
    printed = correlation(1, K, tau, theta, printed=True)
    assert (printed["Kc"], printed["Ki1"] * tau, printed["Ki2"] * tau**2) == pytest.approx(
        _printed_scheme1(0.25), rel=1e-12)
    t = np.linspace(0.0, 15 * tau, 30001)
    e_printed = ramp_error(fopdt_pi2(K, tau, theta, **printed), t)
    assert abs(e_printed[-1]) / t[-1] < 1e-3  # followed at tf
    # It rings: the error changes sign again and again within tf, and the dominant exact root
    # (damping 0.20, period 48 s) is lightly damped.
    assert np.count_nonzero(np.diff(np.sign(e_printed[t > 5])) != 0) >= 5
    from vcl.controllers.pi2.verdict import closed_loop_poles

    s = _exact_root(K, tau, theta, printed, 1,
                    _dominant(closed_loop_poles(1, K, tau, theta, printed)))
    assert -s.real / abs(s) == pytest.approx(0.20, abs=0.01)
    best = optimise(1, K, tau, theta)
    ratio = itae(t, e_printed) / itae(t, ramp_error(fopdt_pi2(K, tau, theta, **best.params), t))
    assert ratio == pytest.approx(13.9, abs=0.05)
    assert ramp_verdict(1, K, tau, theta, printed).kind == "settled"


def test_texts_describe_the_printed_scheme1_rows_as_they_behave():
    from vcl.controllers.pi2 import correlations

    import controllers.pi2 as pi2
    from vcl.docs_render import experiments_dir

    plant = REG.plant("fopdt")({"K": 1.0, "tau": 10.0, "theta": 2.5})
    message = REG.controller("pi2")({"scheme": 1}).run_action("tune_fopdt", plant,
                                                              lambda *a: None).message
    exp10 = (experiments_dir() / "10_pi_versus_pi2_ramp.md").read_text(encoding="utf-8")
    for text in (message, pi2.DOC, correlations.__doc__, exp10):
        flat = " ".join(text.split())
        assert "ring" in flat and "0.38" in flat, text
        assert "make this loop unstable" not in flat and "destabilise" not in flat
    for text in (pi2.DOC, correlations.__doc__, exp10):
        assert "13.9 times the optimum" in " ".join(text.split())
