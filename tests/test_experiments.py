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
