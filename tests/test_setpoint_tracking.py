"""Set point tracking in Manual (issue 11): a student's closing of the loop starts at e = 0."""

from __future__ import annotations

import control
import pytest

from tests._helpers import test_registry
from vcl.engine import Simulation
from vcl.signals import Signal

G = control.tf([0.01], [0.005, 0.06, 0.1001])  # DC motor V -> omega (DESIGN.md section 4)


def _motor(**pid: float) -> Simulation:
    reg = test_registry()
    sim = Simulation(reg.plant("dc_motor")(), reg.controller("pid")(pid))
    sim.set_pairing((("V", "omega"),))
    return sim


def test_closing_the_loop_sets_a_constant_set_point_to_the_pv():
    sim = _motor(Kc=10, integral=0, derivative=0)
    sim.set_bias("V", 5.0)
    sim.advance(3000)
    omega = sim.controller_signals().y[0]
    sim.set_signal("setpoint:omega", Signal(offset=1.0))
    sim.set_mode("auto", track=True)
    assert sim.signals["setpoint:omega"].offset == pytest.approx(omega)
    assert sim.bias["V"] == pytest.approx(5.0)  # e = 0: nothing for the bias to absorb
    assert sim.describe()["setpoint_tracking"] is True


def test_a_shaped_set_point_is_kept_and_tracking_can_be_off():
    sim = _motor(Kc=10, integral=0, derivative=0)
    square = Signal(kind="square", amplitude=0.5, offset=0.5, period=6.0)
    sim.set_signal("setpoint:omega", square)
    sim.set_mode("auto", track=True)
    assert sim.signals["setpoint:omega"] == square
    sim.set_mode("manual")
    sim.set_setpoint_tracking(False)
    sim.set_signal("setpoint:omega", Signal(offset=1.0))
    sim.set_mode("auto", track=True)
    assert sim.signals["setpoint:omega"].offset == 1.0
    assert sim.bias["V"] == pytest.approx(-10.0)  # manual reset: bias = u - Kc e = 0 - 10


def test_experiment_2_offset_after_closing_the_loop_with_tracking():
    """Experiment 2, steps 1-4: Auto at rest (set point tracks to 0, bias stays 0), then a set
    point of 1 rad/s: the P-only offset is python-control's 1/(1 + Kc Kp) = 0.50."""
    sim = _motor(Kc=10, integral=0, derivative=0)
    sim.set_mode("auto", track=True)
    assert sim.signals["setpoint:omega"].offset == 0 and sim.bias["V"] == 0
    sim.set_signal("setpoint:omega", Signal(offset=1.0))
    sim.advance(8000)
    offset = 1 - sim.controller_signals().y[0]
    assert offset == pytest.approx(1 - control.dcgain(control.feedback(10 * G)), abs=1e-4)
    assert round(offset, 2) == 0.50
