"""The numbers quoted in the DC motor experiments (templates/experiments) against python-control.

Students check their readings against these figures, so a typo in an experiment is a bug.
"""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy.optimize import brentq

from vcl.docs_render import experiments_dir

G = control.tf([0.01], [0.005, 0.06, 0.1001])  # DC motor speed, DESIGN.md section 4 defaults


def _text(stem: str) -> str:
    return (experiments_dir() / f"{stem}.md").read_text(encoding="utf-8")


def _motor(J: float = 0.01, b: float = 0.1, K: float = 0.01, R: float = 1.0, L: float = 0.5
           ) -> tuple[np.ndarray, float, float]:
    """Poles (fast first), gain and 63.2 % time of the speed step, from the closed form of an
    overdamped second-order response (numpy roots; no python-control, no lab code)."""
    den = np.polyadd(np.polymul([J, b], [L, R]), [K * K])
    fast, slow = np.sort(np.roots(den).real)
    kp = K / (b * R + K * K)

    def y(t: float) -> float:
        return kp * (1 + (slow * np.exp(fast * t) - fast * np.exp(slow * t)) / (fast - slow))

    return np.array([fast, slow]), kp, brentq(lambda t: y(t) - 0.632 * kp, 1e-9, 100.0)


def test_open_loop_gain_and_time_constant():
    text = _text("01_open_loop_step")
    assert control.dcgain(G) == pytest.approx(0.0999, abs=5e-5)
    (fast, slow), kp, t63 = _motor()
    assert 1 / -slow == pytest.approx(0.50, abs=0.005)
    assert (fast, slow) == pytest.approx((-9.9975, -2.0025), abs=5e-5)
    assert kp == pytest.approx(0.0999, abs=5e-5)
    assert t63 == pytest.approx(0.61, abs=0.005)
    assert "0.0999" in text and "0.50" in text and "-2.0025" in text and "-9.9975" in text
    assert "about 0.61 s after the step" in text


def test_open_loop_slow_pole_is_the_electrical_one():
    """The slow pole follows R/L, the fast one b/J (the text's central claim)."""
    text = _text("01_open_loop_step")
    (fast, slow), _, _ = _motor()
    assert slow == pytest.approx(-1.0 / 0.5, rel=0.01)   # -R/L
    assert fast == pytest.approx(-0.1 / 0.01, rel=0.01)  # -b/J
    assert "near $-R/L = -2$ (the **electrical**" in text
    assert "near $-b/J = -10$ (the **mechanical**" in text
    # Doubling L: the slow pole halves and the response is much slower; the gain is unchanged.
    (_, slow_l), kp_l, t63_l = _motor(L=1.0)
    assert slow_l == pytest.approx(-1.001, abs=5e-4) and "$-1.001$" in text
    assert t63_l == pytest.approx(1.10, abs=0.005) and "about 1.10 s" in text
    assert kp_l == pytest.approx(0.0999, abs=5e-5)
    # Doubling J: the fast pole moves, the slow one hardly; the 63 % time grows a little.
    (fast_j, slow_j), _, t63_j = _motor(J=0.02)
    assert fast_j == pytest.approx(-4.997, abs=5e-4) and "$-4.997$" in text
    assert slow_j == pytest.approx(-2.003, abs=5e-4) and "$-2.003$" in text
    assert t63_j == pytest.approx(0.73, abs=0.005) and "about 0.73 s" in text
    assert "from 0.61 s to" in text


def test_p_only_offsets_and_ultimate_gain():
    text = _text("02_p_only")
    for kc, quoted in ((10, "0.50"), (50, "0.17"), (100, "0.091")):
        offset = 1 - control.dcgain(control.feedback(kc * G))
        assert offset == pytest.approx(float(quoted), rel=0.03)
        assert quoted in text
    gm, _, wu, _ = control.margin(G * control.tf([1], [1, 0]))
    assert gm == pytest.approx(120, rel=0.005) and "K_u \\approx 120" in text
    assert 2 * np.pi / wu == pytest.approx(1.40, abs=0.005) and "1.40" in text


@pytest.mark.parametrize(("kc", "tau_i", "overshoot", "settling"),
                         [(10, 0.5, 0, 1.6), (50, 0.5, 16, 0.83), (100, 0.5, 30, 0.78),
                          (200, 0.5, 44, 0.72), (50, 0.1, 73, 3.8)])
def test_pi_overshoot_and_settling(kc, tau_i, overshoot, settling):
    text = _text("03_pi_tuning")
    C = kc * control.tf([tau_i, 1], [tau_i, 0])
    info = control.step_info(control.feedback(C * G))
    assert info["Overshoot"] == pytest.approx(overshoot, abs=0.6)
    assert info["SettlingTime"] == pytest.approx(settling, rel=0.04)
    assert f"{overshoot} %" in text and f"{settling:g}" in text
    # The experiment's 0.1 rad/s steps keep the voltage within the 24 V supply (linear loop).
    V = control.feedback(C, G)  # set point -> V
    _, v = control.step_response(V, np.linspace(0.0, 10.0, 20001))
    assert 0.1 * np.max(np.abs(v)) < 24
    assert "steps of 0.1 rad/s" in text and "at most about 20 V" in text


def test_pi_steps_of_1_rad_s_saturate_the_supply():
    """Step 5 of Experiment 3: 1 rad/s steps ask more than 24 V from Kc = 50 on; the figures of
    the saturated loop from an independent DOP853 model of motor + PI with conditional
    integration (tests/test_actuator_limits.py)."""
    from tests.test_actuator_limits import _motor_pi

    text = _text("03_pi_tuning")
    for kc, asked in ((50, "51 V"), (200, "201 V")):
        _, v = control.step_response(control.feedback(kc * control.tf([0.5, 1], [0.5, 0]), G),
                                     np.linspace(0.0, 10.0, 20001))
        assert f"{np.max(v):.0f} V" == asked and asked in text
    for kc, overshoot, settling in ((50, "0 %", "1.35"), (100, "0.9 %", "1.21"),
                                    (200, "3.5 %", "0.97")):
        t, w, v = _motor_pi(kc, 0.5, 1.0, 6.0, anti_windup=True)
        assert v.max() == pytest.approx(24.0)
        assert f"{max(0.0, (w.max() - 1) * 100):.1f}".rstrip("0").rstrip(".") + " %" == overshoot
        late = np.nonzero(np.abs(w - 1) > 0.02)[0][-1]
        assert t[late] == pytest.approx(float(settling), abs=0.01)
        assert overshoot in text and settling in text


def test_p_only_under_the_supply_limit():
    """Experiment 2: the 1 rad/s step saturates at Kc = 50 and 100 but the settled voltage is
    within 24 V (the offset is unchanged); at Ku a 0.1 rad step needs about 12 V at most."""
    text = _text("02_p_only")
    for kc, settled in ((50, "8.3"), (100, "9.1")):
        V = control.feedback(kc, G)
        _, v = control.step_response(V, np.linspace(0.0, 10.0, 10001))
        assert v[0] == pytest.approx(kc) and v[0] > 24
        assert f"{control.dcgain(V):.1f}" == settled and settled + " V" in text.replace(
            "8.3 and 9.1 V", "8.3 V 9.1 V")
    gm, _, _, _ = control.margin(G * control.tf([1], [1, 0]))
    V = control.feedback(gm, G * control.tf([1], [1, 0]))
    _, v = control.step_response(V, np.linspace(0.0, 20.0, 40001))
    assert 0.1 * np.max(np.abs(v)) == pytest.approx(12, abs=0.5) and "about 12 V" in text
    assert "set point of 0.1 rad" in text


def test_experiment_2_names_the_tracking_option_as_the_page_labels_it():
    from vcl.docs_render import experiments_dir

    page = (experiments_dir().parent / "partials" / "interaction.html").read_text("utf-8")
    label = "Set point tracks PV in Manual"
    assert f">{label}</label>" in page and f"**{label}**" in _text("02_p_only")


# -- Experiments 10 and 11: FOPDT loops with dead time, from an independent simulator ------------
# tests/_delay_loop.py integrates the delay-differential loop by the method of steps (scipy's
# DOP853 on each dead-time interval); the tunings are computed here by hand from Table 3-1 and the
# Belanger-Luyben rule as the experiments state them, and compared with the lab's as well.


def _scheme3_by_hand(K: float, tau: float, theta: float) -> tuple[float, float]:
    r = theta / tau
    kkc = 1.0760 * r**-0.7868 if r <= 1 else 0.8318 * r**-0.0964
    return kkc / K, tau / (0.4317 * r**-0.6820)


def _bl_by_hand(K: float, tau: float, theta: float) -> tuple[float, float, float]:
    ku = np.pi * tau / (2 * K * theta)  # integrating model k e^(-theta s)/s, k = K/tau
    tb1 = 2.2 * 4 * theta
    return ku / 3.2, tb1, 4 * tb1 * tb1


def _slowest_mode(K: float, tau: float, theta: float, kc: float, k1: float, k2: float) -> float:
    """Time constant of the rightmost root of the exact quasi-polynomial, Newton started from
    every root of an order-10 Padé model (python-control's pade, not the lab's)."""
    from tests._delay_loop import exact_root

    num, den = control.pade(theta, 10)
    poly = np.polyadd(np.polymul(np.polymul([tau, 1.0, 0.0, 0.0], [1.0]), den),
                      K * np.polymul([kc, k1, k2], num))
    found = []
    for s0 in np.roots(poly):
        try:
            found.append(exact_root(K, tau, theta, kc, k1, k2, s0))
        except AssertionError:
            continue
    lead = max(found, key=lambda s: s.real)
    assert lead.real < 0
    return -1.0 / lead.real


FIG36 = {1: (1.0, 10.0, 10.0, 6000.0), 2: (0.2, 100.0, 5.0, 2000.0), 3: (1.0, 2.0, 20.0, 75000.0)}


@pytest.fixture(scope="module")
def fig36() -> dict[tuple[int, int], dict]:
    """The six loops of Experiment 11 under a 0.1/s ramp: tuning, error, figures."""
    from tests._delay_loop import fopdt_pi2, ramp_error, series_to_parallel, settled_after

    out = {}
    for plant, (K, tau, theta, t_end) in FIG36.items():
        kc, ti = _scheme3_by_hand(K, tau, theta)
        bkc, tb1, tb2 = _bl_by_hand(K, tau, theta)
        for scheme, gains in ((3, series_to_parallel(kc, ti, ti)),
                              (4, (bkc, bkc / tb1, bkc / tb2))):
            horizon = t_end if scheme == 4 else 1000.0
            t = np.linspace(0.0, horizon, int(horizon / (theta / 10)) + 1)
            e = 0.1 * ramp_error(fopdt_pi2(K, tau, theta, *gains), t)
            k = int(np.argmax(np.abs(e)))
            out[plant, scheme] = {"gains": gains, "peak": e[k], "peak_time": t[k],
                                  "settled": settled_after(t, e, 0.05),
                                  "slowest": _slowest_mode(K, tau, theta, *gains)}
    return out


def test_experiment_11_tunings_are_those_of_the_lab():
    text = " ".join(_text("11_scheme3_versus_belanger_luyben").split())
    from vcl.controllers.pi2.correlations import correlation

    quoted = {1: ("$K_c = 1.08$", "$\\tau_i = 23.2$ s", "$K_c = 0.49$", "$\\tau'_1 = 88$ s",
                  "$\\tau'_2 = 30976$ s²"),
              2: ("$K_c = 56.8$", "$\\tau_i = 30$ s", "$K_c = 49.1$", "$\\tau'_1 = 44$ s"),
              3: ("$K_c = 0.67$", "$\\tau_i = 22.3$ s", "$K_c = 0.049$")}
    for plant, (K, tau, theta, _) in FIG36.items():
        kc, ti = _scheme3_by_hand(K, tau, theta)
        bkc, tb1, tb2 = _bl_by_hand(K, tau, theta)
        lab3, lab4 = correlation(3, K, tau, theta), correlation(4, K, tau, theta)
        assert (lab3["Kc"], lab3["tau_i1"]) == pytest.approx((kc, ti), rel=1e-9)
        assert (lab4["Kc"], lab4["tau_b1"], lab4["tau_b2"]) == pytest.approx((bkc, tb1, tb2))
        for q in quoted[plant]:
            assert q in text, q
        values = [kc, ti, bkc, tb1, tb2][:len(quoted[plant])]
        for q, v in zip(quoted[plant], values, strict=True):
            number = float(q.split("=")[1].strip(" $s²"))
            assert v == pytest.approx(number, rel=0.006, abs=1e-3), q


def test_experiment_11_durations_and_sizes(fig36):
    text = " ".join(_text("11_scheme3_versus_belanger_luyben").split())
    s3, bl = fig36[1, 3], fig36[1, 4]
    assert s3["peak"] == pytest.approx(1.5, abs=0.05) and "about 1.5, after 20 s" in text
    assert s3["peak_time"] == pytest.approx(20.0, abs=1.0)
    assert s3["settled"] == pytest.approx(85.0, abs=5.0) and "from about 85 s on" in text
    assert bl["peak"] == pytest.approx(11.0, abs=0.5) and bl["peak_time"] == pytest.approx(
        350.0, abs=10.0) and "about 11 at 350 s" in text
    assert bl["settled"] == pytest.approx(3100.0, rel=0.02) and "from about 3100 s on" in text
    assert bl["slowest"] == pytest.approx(528.0, abs=1.0) and "slowest mode 528 s" in text
    # Plant 2: both work.
    assert fig36[2, 3]["settled"] == pytest.approx(85.0, abs=5.0)
    assert fig36[2, 4]["settled"] == pytest.approx(215.0, abs=5.0)
    assert "$|e| < 0.05$ from about 85 s on" in text and "from about 215 s on" in text
    # Plant 3: scheme 3 settles; Belanger-Luyben is stable but useless.
    assert fig36[3, 3]["settled"] == pytest.approx(180.0, abs=5.0) and "from about 180 s on" in text
    bl3 = fig36[3, 4]
    assert bl3["peak"] > 100 and bl3["peak_time"] > 2000
    assert "for more than 2000 s, to over 100" in text
    assert bl3["settled"] == pytest.approx(61_000.0, rel=0.02)
    assert "only from about 61 000 s on (17 hours)" in text and bl3["settled"] / 3600 == \
        pytest.approx(17, abs=0.5)
    assert bl3["slowest"] == pytest.approx(7700.0, rel=0.01) and "about 7700 s" in text
    assert "lose the loop" not in text and "still stable, but far too slow" in text


def test_experiment_10_pi_offset_and_pi2_tunings():
    from vcl.controllers.pi2.correlations import correlation
    from vcl.controllers.pi2.itae import optimise

    from tests._delay_loop import fopdt_pi2, itae, ramp_error, series_to_parallel

    text = " ".join(_text("10_pi_versus_pi2_ramp").split())
    K, tau, theta = 1.0, 10.0, 2.5
    # Step 3: a PI controller follows a 0.1/s ramp with the error a tau_I/(K Kc) = 0.5, then 0.25.
    t = np.linspace(0.0, 400.0, 4001)
    for kc, offset in ((2.0, 0.5), (4.0, 0.25)):
        e = 0.1 * ramp_error(fopdt_pi2(K, tau, theta, kc, kc / 10.0, 0.0), t)
        assert e[-1] == pytest.approx(offset, abs=1e-3)
    e = 0.1 * ramp_error(fopdt_pi2(K, tau, theta, 2.0, 0.2, 0.0), t)
    assert e[t == 100.0][0] == pytest.approx(0.5, abs=0.01)  # "wait about 100 s"
    assert "$0.1 \\cdot 10/(1 \\cdot 2) = 0.5$" in text
    # Step 4: Table 3-1, scheme 3.
    kc, ti = _scheme3_by_hand(K, tau, theta)
    assert kc == pytest.approx(3.20, abs=0.005) and ti == pytest.approx(9.0, abs=0.05)
    assert "$K_c \\approx 3.20$" in text and "$\\tau_i \\approx 9.0$ s" in text
    # Step 5: the optimum and its gain in ITAE, both ITAEs from the independent simulator.
    best = optimise(3, K, tau, theta)
    assert best.params["Kc"] == pytest.approx(3.13, abs=0.005)
    assert best.params["tau_i1"] == pytest.approx(9.77, abs=0.005)
    assert "$K_c \\approx 3.13$" in text and "$\\tau_i \\approx 9.77$ s" in text
    t = np.linspace(0.0, 150.0, 15001)

    def q(kc: float, ti: float) -> float:
        return itae(t, ramp_error(fopdt_pi2(K, tau, theta, *series_to_parallel(kc, ti, ti)), t))

    opt = q(best.params["Kc"], best.params["tau_i1"])
    assert 1 - opt / q(kc, ti) == pytest.approx(0.13, abs=0.005) and "by about 13 %" in text
    for dk, dt in ((1.03, 1.0), (0.97, 1.0), (1.0, 1.03), (1.0, 0.97)):
        assert q(best.params["Kc"] * dk, best.params["tau_i1"] * dt) > opt
    # Step 6: the regenerated scheme-1 rows, by hand from coefficients.md, and complex zeros.
    r = theta / tau
    g = (0.9843 * r**-0.8800 / K, 1.3723 * r**-1.0835 / (tau * K),
         0.2968 * r**-1.8169 / (tau * tau * K))
    lab = correlation(1, K, tau, theta)
    assert (lab["Kc"], lab["Ki1"], lab["Ki2"]) == pytest.approx(g, rel=1e-9)
    assert g == pytest.approx((3.33, 0.616, 0.0368), rel=2e-3)
    assert "$K_c \\approx 3.33$" in text and "$K_{i1} \\approx 0.616$" in text
    assert "$K_{i2} \\approx 0.0368$" in text
    assert g[1] ** 2 < 4 * g[0] * g[2] and "no scheme-2 form" in text
