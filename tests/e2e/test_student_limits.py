"""Honest limits on the page (issue 11): an MV at its actuator's limit is said beside the bias
and on the Simulation tab, and a closed loop that swings between the limits is flagged as
"saturated, likely unstable" (the linear loop diverges: python-control's poles say so)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from tests.e2e._page import button, run_for, type_value, wait_until

pytestmark = pytest.mark.e2e

G_THETA = control.tf([0.01], [0.005, 0.06, 0.1001, 0.0])  # DC motor V -> theta (DESIGN.md)


def _said(page, selector: str) -> str:
    node = page.locator(selector)
    return node.inner_text() if node.is_visible() else ""


def test_a_bias_beyond_the_supply_is_said_to_saturate(lab_page):
    page, rec = lab_page
    type_value(page, "Bias", "100")
    run_for(page, 1.0, speed="10")
    for where in ("#saturation-message", "#saturation-note"):
        wait_until(lambda w=where: "V saturated at 24 V" in _said(page, w), what=f"{where}")
    assert "likely unstable" not in _said(page, "#saturation-message")  # Manual: no loop
    v = page.evaluate("() => window.VCL.app.chart.data.V.slice(-5)")
    assert v == [24, 24, 24, 24, 24]
    type_value(page, "Bias", "10")
    wait_until(lambda: not page.locator("#saturation-message").is_visible(), what="message gone")
    assert not rec.errors, rec.errors


def test_a_loop_that_swings_between_the_limits_is_flagged_likely_unstable(lab_page):
    page, rec = lab_page
    # P-only on the angle: the linear loop is unstable above Ku ~ 120, stable at 20.
    unstable = control.poles(control.feedback(500 * G_THETA))
    stable = control.poles(control.feedback(20 * G_THETA))
    assert np.max(unstable.real) > 0 > np.max(stable.real)
    page.get_by_role("combobox", name="PV", exact=True).select_option("theta")
    page.wait_for_function("() => window.VCL.app.state.pairing[0][1] === 'theta'")
    page.evaluate("""() => window.VCL.send({type: "set_params", target: "controller",
                                            values: {integral: 0, derivative: 0, Kc: 500}})""")
    page.wait_for_function("() => window.VCL.app.state.controller_params.Kc === 500")
    button(page, "Auto").click()
    page.wait_for_function("() => window.VCL.app.state.mode === 'auto'")
    type_value(page, "Set point", "1")
    run_for(page, 8.0, speed="10")
    wait_until(lambda: "saturated, likely unstable" in _said(page, "#saturation-message"),
               what="the flag on the Simulation tab")
    assert "between its limits (-24 … 24 V)" in _said(page, "#saturation-message")
    assert "likely unstable" in _said(page, "#saturation-note")
    v = page.evaluate("() => window.VCL.app.chart.data.V.slice(-3000)")
    assert min(v) == -24 and max(v) == 24  # bounded by the supply: no divergence stop
    assert page.evaluate("() => window.VCL.app.state.stopped_reason") is None

    type_value(page, "Kc", "20")  # a stable gain: the swinging ends and the flag goes
    wait_until(lambda: "likely unstable" not in _said(page, "#saturation-message"),
               timeout=30, what="the flag gone")
    button(page, "Stop").click()
    assert not rec.errors, rec.errors
