"""docs/replications/pi2/README.md claims only what its data and an independent computation show.

The data are the report's own files (optimal.csv, coefficients.md); the loop figures come from
tests/_delay_loop.py (exact frequency response, Newton on the exact quasi-polynomial, a
method-of-steps simulation), never from the lab's optimiser or simulator.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from tests._delay_loop import (
    exact_phase_margin,
    exact_root,
    fopdt_pi2,
    itae,
    printed_row,
    ramp_error,
)

REPORT = Path(__file__).resolve().parent.parent / "docs" / "replications" / "pi2"


def _readme() -> str:
    return " ".join((REPORT / "README.md").read_text(encoding="utf-8").split())


def _optimal() -> dict[tuple[int, float], dict[str, float]]:
    with open(REPORT / "optimal.csv", newline="") as fh:
        return {(int(r["scheme"]), round(float(r["ratio"]), 6)): {k: float(v) for k, v in r.items()
                                                                   if k != "real_scheme2"}
                for r in csv.DictReader(fh)}


def _tail(scheme: int, r: float) -> float:
    """Mean |e|/r over the last 1 % of tf = 15 max(1, r) of the unit ramp (B.1's test)."""
    tf = 15.0 * max(1.0, r)
    t = np.linspace(0.0, tf, 20001)
    e = ramp_error(fopdt_pi2(1.0, 1.0, r, *printed_row(scheme, r)), t)
    n = len(t) // 100
    return float(np.mean(np.abs(e[-n:]) / t[-n:]))


def test_schemes_compared_as_the_data_show():
    text = _readme()
    opt = _optimal()
    ratios = sorted({r for _, r in opt})
    worse3 = {r: opt[3, r]["itae"] / opt[2, r]["itae"] - 1 for r in ratios}
    assert max(v for r, v in worse3.items() if r >= 0.15) == pytest.approx(0.0825, abs=5e-5)
    assert worse3[0.123899] == pytest.approx(0.15, abs=0.005)
    assert worse3[0.1] == pytest.approx(0.37, abs=0.005)
    assert "within 8.25 % of scheme 2 for θ/τ ≥ 0.15 (15 % above it at 0.124, 37 % at 0.1)" in text
    better1 = max(1 - opt[1, r]["itae"] / opt[2, r]["itae"] for r in ratios)
    assert 0.05 < better1 <= 0.06 and "scheme 1 is at most 6 % better than scheme 2" in text
    assert max(p["tail"] for p in opt.values()) < 4e-4 and "largest final relative error 4e-4" \
        in text


def test_scheme1_start_is_named_for_what_it_is():
    from vcl.controllers.pi2.replicate import seed_start

    text = _readme()
    kc, k1, k2 = printed_row(2, 0.5)  # scheme 2's row written as scheme 1, by hand
    start = seed_start(1, 0.5)
    assert (start["Kc"], start["Ki1"], start["Ki2"]) == pytest.approx((kc, k1, k2), rel=1e-12)
    assert "For scheme 1 the start is not the printed scheme-1 row" in text
    assert "scheme 2's row written as scheme 1" in text


def test_printed_scheme1_rows_as_they_behave():
    text = _readme()
    from scipy.optimize import brentq

    critical = brentq(lambda r: exact_phase_margin(*printed_row(1, r), r)[0], 0.3, 0.5)
    assert round(critical, 3) == 0.384 and "rings below θ/τ = 0.384" in text
    assert exact_phase_margin(*printed_row(1, 0.25), 0.25)[0] == pytest.approx(43.7, abs=0.05)
    assert exact_phase_margin(*printed_row(1, 0.5), 0.5)[0] == pytest.approx(-22.3, abs=0.1)
    assert "phase margin 43.7°" in text and "at 0.5 it is already -22°" in text
    assert "stop following" not in text and "diverge from θ/τ ≈ 1" not in text
    # The interchange is an inference, with the counter-indication at 0.1 (scaled ITAE, tf = 15).
    assert "we infer that their Ki1 and Ki2 rows are interchanged" in text
    t = np.linspace(0.0, 15.0, 30001)
    literal = printed_row(1, 0.1)
    swapped = (literal[0], 1.2358 * 0.1**-1.0495, 0.2892 * 0.1**-1.7942)
    q_lit = itae(t, ramp_error(fopdt_pi2(1.0, 1.0, 0.1, *literal), t))
    q_swp = itae(t, ramp_error(fopdt_pi2(1.0, 1.0, 0.1, *swapped), t))
    assert q_lit == pytest.approx(0.03714, rel=2e-3) and q_swp == pytest.approx(0.1117, rel=2e-3)
    assert "ITAE 0.1117 against 0.03714" in text


def test_seed_scheme2_and_3_rows_follow_the_ramp_for_ratios_1_to_3():
    text = _readme()
    sweep = [r for r in sorted({r for _, r in _optimal()}) if 1.0 <= r <= 3.0]
    worst = {}
    for scheme in (2, 3):
        tails = [_tail(scheme, r) for r in [1.0, 1.0 + 1e-9, *sweep, 3.0]]
        assert max(tails) < 0.01
        worst[scheme] = max(tails)
    assert worst[2] == pytest.approx(0.0033, abs=5e-5) and worst[3] == pytest.approx(0.0038,
                                                                                       abs=5e-5)
    assert "the worst being 0.33 % and 0.38 % just above θ/τ = 1" in text
    assert "do not bring the ramp error under 1 %" not in text
    coeffs = (REPORT / "coefficients.md").read_text(encoding="utf-8")
    for line in coeffs.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 6 and cells[0] in ("2", "3") and cells[1] in ("0.852", "2.49"):
            assert cells[4] != "penalised"


def test_seed_rows_at_ratio_50_are_unstable():
    text = _readme()
    figures = {}
    for scheme in (2, 3):
        g = printed_row(scheme, 50.0)
        pm, wc = exact_phase_margin(*g, 50.0)
        s = exact_root(1.0, 1.0, 50.0, *g, complex(0.0, wc))
        assert s.real > 0
        figures[scheme] = (pm, np.exp(s.real * 750.0))  # growth per horizon tf = 15·50
    assert figures[2][0] == pytest.approx(-1.6, abs=0.05)
    assert figures[3][0] == pytest.approx(-2.7, abs=0.05)
    assert figures[2][1] == pytest.approx(1.5, abs=0.05)
    assert figures[3][1] == pytest.approx(2.2, abs=0.05)
    assert "the exact phase margins are -1.6° and -2.7°" in text
    assert "grow 1.5 and 2.2 times per horizon" in text and "barely damped" not in text


def test_belanger_luyben_as_the_lab_finds_it():
    """The figures are Experiment 11's (tested in test_experiments.py); the report quotes the same
    ones and puts the seed's "unstable" beside them, not in place of them."""
    text = _readme()
    exp = " ".join((REPORT.parent.parent.parent / "templates" / "experiments" /
                    "11_scheme3_versus_belanger_luyben.md").read_text(encoding="utf-8").split())
    for figure in ("3100 s", "215 s", "61 000 s", "7700 s", "180 s"):
        assert figure in text and figure in exp
    assert "stable but useless" in text and "reports the Belanger-Luyben loop on that plant as" \
        " *unstable*" in text
    assert "no longer following the ramp" not in text
