"""The reactor and the MPC in the real page (issue 8): the CSTR's own animation draws the level
and the temperature the server sends, and the MPC closes the loop from the page."""

from __future__ import annotations

import pytest

from tests.e2e._page import button

pytestmark = pytest.mark.e2e


def test_the_reactor_is_drawn_and_the_mpc_runs_it(lab_page):
    page, rec = lab_page
    page.get_by_role("combobox", name="Plant", exact=True).select_option("cstr")
    page.wait_for_function("() => window.VCL.app.state.plant === 'cstr'")
    page.wait_for_selector("svg[aria-label^='Reactor']", state="attached", timeout=20000)
    assert any(u.endswith("/modules/plant/cstr/animation.js") for u in rec.urls)
    page.get_by_role("combobox", name="Controller", exact=True).select_option("mpc")
    page.wait_for_function("() => window.VCL.app.state.controller === 'mpc'"
                           " && !window.VCL.app.state.preparing", timeout=60000)
    button(page, "Run").click()
    page.wait_for_function("() => (window.VCL.app.animation.values.t ?? 0) > 0.5",
                           timeout=120000)
    button(page, "Stop").click()
    page.wait_for_function("() => !window.VCL.app.state.running")
    values = page.evaluate("() => window.VCL.app.animation.values")
    assert values["Tc"] == pytest.approx(300.0) and values["F"] == pytest.approx(0.1)
    drawn = float(page.evaluate(
        "() => document.querySelector(\"svg[aria-label^='Reactor'] rect[data-fraction]\")"
        ".dataset.fraction"))
    assert drawn == pytest.approx(values["h"] / 1.0, abs=1e-6)  # the tank is 1 m tall
    text = page.evaluate("() => document.querySelector(\"svg[aria-label^='Reactor']\")"
                         ".textContent")
    assert "coolant Tc = 300.0 K" in text and f"T = {values['T']:.1f} K" in text
