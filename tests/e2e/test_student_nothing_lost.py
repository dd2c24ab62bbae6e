"""Nothing lost without warning (issue 11): Clear and a plant swap with a recorded run ask first,
offer to export it, and say what happened; Cancel keeps everything."""

from __future__ import annotations

import pytest

from tests.e2e._page import button, run_for, state, wait_until

pytestmark = pytest.mark.e2e


def test_clear_with_a_record_asks_and_can_export_first(lab_page):
    page, rec = lab_page
    run_for(page, 1.0)
    button(page, "Stop").click()
    page.wait_for_function("() => !window.VCL.app.state.running")
    t = state(page, "t")

    button(page, "Clear Chart").click()
    dialog = page.get_by_role("dialog", name="Clear the recorded run?")
    dialog.wait_for()
    assert button(page, "Export CSV first").is_visible()
    button(page, "Cancel").click()
    assert not dialog.is_visible()
    assert state(page, "t") == t, "Cancel erased the run"

    button(page, "Clear Chart").click()
    with page.expect_download() as info:
        button(page, "Export CSV first").click()
    path = info.value.path()
    with open(path, encoding="utf-8") as f:
        text = f.read()
    assert text.startswith("#") and "\nt," in text
    last = [line for line in text.splitlines() if line and line[0].isdigit()][-1]
    assert float(last.split(",")[0]) == pytest.approx(t, abs=0.02)  # the whole run
    page.wait_for_function("() => window.VCL.app.state.t === 0")
    notice = page.locator("#status-message").inner_text()
    assert "Cleared" in notice and "exported as" in notice
    assert not rec.errors, rec.errors


def test_a_plant_swap_with_a_record_asks_and_cancel_keeps_the_plant(lab_page):
    page, rec = lab_page
    run_for(page, 0.5)
    button(page, "Stop").click()
    page.wait_for_function("() => !window.VCL.app.state.running")
    plant = page.get_by_role("combobox", name="Plant", exact=True)
    plant.select_option("fopdt")
    dialog = page.get_by_role("dialog", name="Swap the plant?")
    dialog.wait_for()
    page.keyboard.press("Escape")  # Escape is Cancel
    wait_until(lambda: not dialog.is_visible(), what="the dialog closed")
    assert state(page, "plant") == "dc_motor" and plant.input_value() == "dc_motor"

    plant.select_option("fopdt")
    dialog.wait_for()
    button(page, "Swap without export").click()
    page.wait_for_function("() => window.VCL.app.state.plant === 'fopdt'")
    assert "not exported" in page.locator("#status-message").inner_text()
    # a fresh record (stopped at t = 0): the next swap does not ask
    plant.select_option("two_tanks")
    page.wait_for_function("() => window.VCL.app.state.plant === 'two_tanks'")
    assert not dialog.is_visible()
    assert not rec.errors, rec.errors
