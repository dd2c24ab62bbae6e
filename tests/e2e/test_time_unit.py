"""A plant whose time is in minutes (Plant.time_unit, issue 8): the CSTR's page says "min" on
the chart's axis and cursor readout, the status line, the speed menu (1× is one minute per
second, not real time), the controller's time parameters and the Analysis tab's axes; back
on the DC motor it says "s" again."""

from __future__ import annotations

import pytest

from tests.e2e._page import button, chart_axis

pytestmark = pytest.mark.e2e


def _texts(page) -> dict:
    return page.evaluate("""() => {
        const gd = document.getElementById('chart');
        const speed = document.getElementById('speed-select');
        return {
            axis: gd._fullLayout.xaxis.title.text,
            hover: gd._fullLayout.xaxis.unifiedhovertitle.text,
            status: document.getElementById('status-time').textContent,
            speed: [...speed.options].find(o => o.value === '1').textContent,
            speedName: speed.selectedOptions[0].textContent,
            hint: document.querySelector('[data-time-word]').textContent,
        }; }""")


def test_the_cstr_page_says_minutes(lab_page):
    page, rec = lab_page
    page.set_viewport_size({"width": 1280, "height": 720})
    assert _texts(page)["speed"] == "1× (real time)"
    page.get_by_role("combobox", name="Plant", exact=True).select_option("cstr")
    page.wait_for_function("() => window.VCL.app.state.plant === 'cstr'")
    page.wait_for_function("() => document.getElementById('chart')._fullLayout"
                           ".xaxis.title.text === 't (min)'")
    button(page, "Run").click()
    page.wait_for_function("() => (window.VCL.app.animation.values.t ?? 0) > 0.5",
                           timeout=60000)
    button(page, "Stop").click()
    page.wait_for_function("() => !window.VCL.app.state.running")
    texts = _texts(page)
    assert texts["axis"] == "t (min)" and texts["hover"].endswith(" min")
    assert texts["status"].endswith(" min")
    assert texts["speed"] == "1× (1 min per second)"
    assert texts["hint"] == "minutes"
    # The speed menu's accessible name is its label; its option says what 1× means.
    assert page.get_by_role("combobox", name="Speed", exact=True).count() == 1
    # The cursor readout.
    page.get_by_role("spinbutton", name="Cursor t", exact=True).fill("0.2")
    page.get_by_role("spinbutton", name="Cursor t", exact=True).press("Enter")
    page.wait_for_function("() => document.getElementById('chart-readout').textContent"
                           ".includes('t = 0.200 min')")
    # The controller's time parameters: the PID's tau_i and tau_d, the MPC's Ts.
    units = page.evaluate("""() => Object.fromEntries([...document.querySelectorAll(
        '#controller-params .field[data-param]')].map(f => [f.dataset.param,
        f.querySelector('.unit')?.textContent ?? '']))""")
    assert units["tau_i"] == units["tau_d"] == "min", units
    # The Analysis tab's time and frequency axes (the PID in Auto).
    button(page, "Auto").click()
    page.wait_for_function("() => window.VCL.app.state.mode === 'auto'")
    page.get_by_role("tab", name="Analysis", exact=True).click()
    plots = "[...document.querySelectorAll('#panel-analysis .js-plotly-plot')]"
    page.wait_for_function(f"""() => {plots}
        .some(g => (g._fullLayout?.xaxis?.title?.text ?? '') === 't (min)')""", timeout=60000)
    titles = page.evaluate(f"() => {plots}.map(g => g._fullLayout?.xaxis?.title?.text)")
    assert "ω (rad/min)" in titles and "t (s)" not in titles, titles
    page.get_by_role("tab", name="Simulation", exact=True).click()
    page.get_by_role("combobox", name="Controller", exact=True).select_option("mpc")
    page.wait_for_function("() => window.VCL.app.state.controller === 'mpc'"
                           " && !window.VCL.app.state.preparing", timeout=60000)
    page.wait_for_selector("#controller-params .field[data-param=Ts] .unit")
    assert page.locator("#controller-params .field[data-param=Ts] .unit").inner_text() == "min"
    # Back to a plant in seconds.
    page.get_by_role("combobox", name="Controller", exact=True).select_option("pid")
    page.wait_for_function("() => window.VCL.app.state.controller === 'pid'"
                           " && !window.VCL.app.state.preparing", timeout=60000)
    page.get_by_role("combobox", name="Plant", exact=True).select_option("dc_motor")
    page.wait_for_function("() => window.VCL.app.state.plant === 'dc_motor'"
                           " || document.getElementById('confirm-dialog').open")
    if page.evaluate("() => document.getElementById('confirm-dialog').open"):
        button(page, "Swap without export").click()  # the run recorded so far would go
    page.wait_for_function("() => window.VCL.app.state.plant === 'dc_motor'")
    assert page.locator("#controller-params .field[data-param=tau_i] .unit").inner_text() == "s"
    page.wait_for_function("() => document.getElementById('chart')._fullLayout"
                           ".xaxis.title.text === 't (s)'")
    texts = _texts(page)
    assert texts["speed"] == "1× (real time)" and texts["hint"] == "seconds"
    assert chart_axis(page, "xaxis")["length"] > 0
    assert not rec.errors, rec.errors
