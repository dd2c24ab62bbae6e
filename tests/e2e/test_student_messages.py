"""Messages where the student looks (issue 11): a stopped run says why beside Run and the
parameters and in a status line that stays on screen, and the message goes with its cause; an
action that fails says why in its own panel and stays off, with the reason, while it cannot run."""

from __future__ import annotations

import pytest

from tests.e2e._page import button, state, type_value, wait_until

pytestmark = pytest.mark.e2e


def _in_viewport(page, selector: str) -> bool:
    return page.evaluate(
        "(s) => { const r = document.querySelector(s).getBoundingClientRect();"
        " return r.height > 0 && r.top >= 0 && r.bottom <= window.innerHeight; }",
        selector,
    )


def test_a_divergence_is_said_beside_run_and_goes_with_clear(lab_page):
    page, rec = lab_page
    page.set_viewport_size({"width": 1280, "height": 720})
    # The DC motor's 24 V supply bounds everything: the FOPDT is an abstract model without
    # actuator limits, so an input of 1e10 takes its output beyond 1e9 and the run stops.
    page.get_by_role("combobox", name="Plant", exact=True).select_option("fopdt")
    page.wait_for_function("() => window.VCL.app.state.plant === 'fopdt'")
    type_value(page, "Bias", "1e10")
    page.wait_for_function("() => window.VCL.app.state.bias.u === 1e10")
    button(page, "Run").click()
    page.wait_for_function(
        "() => window.VCL.app.state.stopped_reason === 'diverged'", timeout=20000
    )
    for where in ("#run-message", "#interaction-message"):
        msg = page.locator(where)
        wait_until(msg.is_visible, what=f"{where} shown")
        assert "diverged" in msg.inner_text(), where
    assert _in_viewport(page, "#run-message"), "the message beside Run is off screen"
    # the status line stays on screen, wherever the page is scrolled
    page.mouse.wheel(0, 3000)
    assert "diverged" in page.locator("#status-message").inner_text()
    assert _in_viewport(page, "#status-message"), "the status line is off screen"

    type_value(page, "Bias", "1")
    button(page, "Clear Chart").click()
    dialog = page.get_by_role("dialog")
    if dialog.count() and dialog.is_visible():  # history recorded: the page asks first
        button(page, "Clear without export").click()
    page.wait_for_function("() => !window.VCL.app.state.stopped_reason")
    wait_until(lambda: not page.locator("#run-message").is_visible(), what="message gone")
    assert not page.locator("#interaction-message").is_visible()
    assert "diverged" not in page.locator("#status-message").inner_text()
    assert not rec.errors, rec.errors


def test_an_action_that_cannot_apply_to_the_plant_is_off_from_the_start_with_the_reason(lab_page):
    """Action.needs: "Tune from FOPDT" on the DC motor is off before anyone presses it, says
    why beside it, comes back on the FOPDT, and goes off again when the FOPDT's dead time is 0
    (Table 3-1 scales with theta/tau)."""
    page, rec = lab_page
    page.get_by_role("combobox", name="Controller", exact=True).select_option("pi2")
    page.wait_for_function("() => window.VCL.app.state.controller === 'pi2'")
    tune = button(page, "Tune from FOPDT")
    wait_until(tune.is_disabled, what="the action off on the DC motor, before any press")
    reason = page.locator("#action-reason-tune_fopdt")
    assert reason.is_visible() and "Not available" in reason.inner_text()
    assert "the fopdt plant" in reason.inner_text()
    assert tune.get_attribute("aria-describedby") == "action-reason-tune_fopdt"
    assert button(page, "Optimise ITAE").is_disabled()
    assert not page.locator("#action-status").is_visible()  # nothing started, nothing failed

    # another plant: the action is offered again, and it runs
    page.get_by_role("combobox", name="Plant", exact=True).select_option("fopdt")
    dialog = page.get_by_role("dialog")
    if dialog.count() and dialog.is_visible():
        button(page, "Swap without export").click()
    page.wait_for_function("() => window.VCL.app.state.plant === 'fopdt'")
    wait_until(tune.is_enabled, what="the action offered again")
    assert not reason.is_visible()
    tune.click()
    text = page.locator("#action-text")
    wait_until(lambda: "Applied" in text.inner_text(), what="the tuning result")
    assert state(page, "controller") == "pi2"

    # a plant parameter that makes it inapplicable: off again, with that reason
    page.evaluate("""() => window.VCL.send({type: "set_params", target: "plant",
                                            values: {theta: 0}})""")
    wait_until(tune.is_disabled, what="the action off at theta = 0")
    assert "dead time > 0" in reason.inner_text()
    assert not rec.errors, rec.errors
