"""The set point tracks the PV in Manual (issue 11), on by default: closing the loop starts at
e = 0, so a P-only loop is not left dead with its bias holding the error. With the option off,
closing the loop away from the set point moves the bias of a P-only controller, and the page
says so beside the option."""

from __future__ import annotations

import pytest

from tests.e2e._page import button, run_for, state, type_value, wait_until

pytestmark = pytest.mark.e2e


def _p_only(page) -> None:
    page.evaluate("""() => window.VCL.send({type: "set_params", target: "controller",
                                            values: {integral: 0, derivative: 0, Kc: 10}})""")
    page.wait_for_function("() => window.VCL.app.state.controller_params.integral === 0")


def test_closing_the_loop_starts_at_e_0_and_a_p_only_loop_then_acts(lab_page):
    page, rec = lab_page
    box = page.get_by_role("checkbox", name="Set point tracks PV in Manual", exact=True)
    assert box.is_checked()
    _p_only(page)
    type_value(page, "Set point", "1")  # typed in Manual: tracking replaces it at the switch
    page.wait_for_function(
        "() => window.VCL.app.state.signals['setpoint:omega'].offset === 1")
    button(page, "Auto").click()
    page.wait_for_function("() => window.VCL.app.state.mode === 'auto'")
    assert state(page, "signals['setpoint:omega'].offset") == 0  # the PV at rest
    assert state(page, "bias.V") == 0  # nothing absorbed: e = 0 at the switch
    assert not page.locator("#sp-track-note").is_visible()

    type_value(page, "Set point", "1")  # now the P-only loop acts: V = Kc e = 10 V at first
    run_for(page, 2.0, speed="5")
    button(page, "Stop").click()
    v = page.evaluate("() => window.VCL.app.chart.data.V.slice(-1)[0]")
    omega = page.evaluate("() => window.VCL.app.chart.data.omega.slice(-1)[0]")
    assert v > 4 and omega > 0.4, (v, omega)  # towards omega = 0.5, V = 5 (offset 0.5)
    assert not rec.errors, rec.errors


def test_with_tracking_off_the_page_says_that_the_bias_absorbed_the_error(lab_page):
    page, rec = lab_page
    box = page.get_by_role("checkbox", name="Set point tracks PV in Manual", exact=True)
    box.uncheck()
    page.wait_for_function("() => window.VCL.app.state.setpoint_tracking === false")
    _p_only(page)
    type_value(page, "Set point", "1")
    page.wait_for_function(
        "() => window.VCL.app.state.signals['setpoint:omega'].offset === 1")
    button(page, "Auto").click()
    page.wait_for_function("() => window.VCL.app.state.mode === 'auto'")
    assert state(page, "signals['setpoint:omega'].offset") == 1  # kept
    assert state(page, "bias.V") == -10  # bias = u - Kc e = 0 - 10 * 1
    note = page.locator("#sp-track-note")
    wait_until(note.is_visible, what="the note beside the option")
    assert "moved the bias of V from 0 to -10" in note.inner_text()
    button(page, "Manual").click()
    wait_until(lambda: not note.is_visible(), what="the note gone in Manual")
    assert not rec.errors, rec.errors
