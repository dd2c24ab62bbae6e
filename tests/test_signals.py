"""Each signal generator against its formula, and the text syntax of parse_signal."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vcl.signals import KINDS, Signal, evaluate, parse_signal

T = np.linspace(-1.0, 7.0, 1601)
A, OFF, P, D, S = 1.5, -0.25, 2.0, 0.3, 0.5  # amplitude, offset, period, duty, start


def formula(kind: str, t: float) -> float:
    """The shapes written out one instant at a time (module docstring of vcl.signals)."""
    if kind == "constant":
        return OFF
    if t < S:
        return OFF
    s = t - S
    phase = (s / P) % 1.0
    return {
        "step": OFF + A,
        "ramp": OFF + A * s,
        "sine": OFF + A * math.sin(2 * math.pi * s / P),
        "square": OFF + A if phase < D else OFF - A,
        "pulse": OFF + A if phase < D else OFF,
        "sawtooth": OFF + A * phase,
    }[kind]


@pytest.mark.parametrize("kind", ["constant", "step", "ramp", "sine", "square", "pulse",
                                  "sawtooth"])
def test_generator_matches_its_formula(kind):
    sig = Signal(kind, amplitude=A, offset=OFF, period=P, duty=D, start=S)
    got = sig(T)
    want = np.array([formula(kind, t) for t in T])
    # Away from the switching instants (where rounding may pick either side) they agree exactly.
    phase = np.mod((T - S) / P, 1.0)
    edges = (np.abs(phase - D) < 1e-9) | (np.abs(phase) < 1e-9) | (np.abs(phase - 1) < 1e-9)
    np.testing.assert_allclose(got[~edges], want[~edges], atol=1e-12)
    assert got.shape == T.shape


@pytest.mark.parametrize("left", [False, True])
def test_a_batch_of_signals_gives_each_signals_own_bits(left):
    # The engine evaluates a batch's signals by kind, a row of times each; each row must be
    # what that signal gives alone (`vcl replay` steps a session alone), to the last bit.
    sigs = [Signal(k, amplitude=A * (1 + 0.1 * i), offset=OFF, period=P + 0.07 * i, duty=D,
                   start=S + 0.3 * i) for i, k in enumerate(KINDS * 3)]
    rows = np.stack([T + 0.01 * i for i in range(len(sigs))])
    got = evaluate(sigs, rows, left=left)
    for sig, t, row in zip(sigs, rows, got, strict=True):
        assert np.array_equal(row, sig.left(t) if left else sig(t))


def test_duty_sets_the_fraction_of_each_period_that_is_high():
    t = np.linspace(0, 10, 100001)[:-1]
    for duty in (0.1, 0.5, 0.8):
        on = Signal("pulse", amplitude=1.0, period=1.0, duty=duty)(t)
        assert on.mean() == pytest.approx(duty, abs=1e-3)


def test_scalar_time_gives_a_value():
    assert float(Signal("step", amplitude=2.0, start=1.0)(1.0)) == 2.0
    assert float(Signal("step", amplitude=2.0, start=1.0)(0.999)) == 0.0


@pytest.mark.parametrize(("text", "expected"), [
    ("step:value=1,at=0.5", Signal("step", amplitude=1.0, start=0.5)),
    ("2.5", Signal("constant", offset=2.5)),
    ("constant:value=3", Signal("constant", offset=3.0)),
    ("ramp:slope=0.1,start=2", Signal("ramp", amplitude=0.1, start=2.0)),
    ("sine:amplitude=2,frequency=0.5,offset=1", Signal("sine", amplitude=2.0, period=2.0,
                                                        offset=1.0)),
    ("square: amplitude = 1 , period = 4 , duty = 0.25",
     Signal("square", amplitude=1.0, period=4.0, duty=0.25)),
    ("pulse:a=3,period=1,duty=0.1", Signal("pulse", amplitude=3.0, period=1.0, duty=0.1)),
    ("sawtooth:amplitude=1,period=3", Signal("sawtooth", amplitude=1.0, period=3.0)),
    ("step", Signal("step")),
])
def test_parse_signal(text, expected):
    assert parse_signal(text) == expected


def test_describe_round_trips_through_parse_signal():
    sig = Signal("square", amplitude=0.7, offset=0.1, period=3.0, duty=0.2, start=1.0)
    assert parse_signal(sig.describe()) == sig


@pytest.mark.parametrize(("text", "names"), [
    ("stp:value=1", "kind"),
    ("step:value", "expected key=value"),
    ("step:value=abc", "abc' is not a number"),
    ("step:colour=1", "colour"),
    ("sine:period=0", "period"),
    ("sine:frequency=-1", "frequency"),
    ("square:duty=1.5", "duty"),
    ("step:value=nan", "amplitude"),
    ("step:at=inf", "start"),
])
def test_parse_errors_name_the_problem(text, names):
    with pytest.raises(ValueError, match=names):
        parse_signal(text)
