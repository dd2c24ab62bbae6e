"""What the MPC thinks, on the chart (issue 8): the latest sample's predicted CVs and MVs over
the horizon, dashed in each variable's colour, from the sample's time on; a switch named as
shown turns them off and on from the keyboard."""

from __future__ import annotations

import os

import pytest

from tests.e2e._page import button, chart_traces, type_value

pytestmark = pytest.mark.e2e

SHOTS = os.environ.get("VCL_SHOTS")


def _predicted(page) -> list[dict]:
    return [t for t in chart_traces(page) if t["name"].endswith(" predicted")]


@pytest.mark.parametrize("size", [(1280, 720), (390, 844)])
def test_the_predictions_are_overlaid_dashed_and_switchable(lab_page, size):
    page, rec = lab_page
    page.set_viewport_size({"width": size[0], "height": size[1]})
    switch = page.get_by_role("switch", name="Show predictions", exact=True)
    page.get_by_role("combobox", name="Plant", exact=True).select_option("cstr")
    page.wait_for_function("() => window.VCL.app.state.plant === 'cstr'")
    assert switch.is_hidden()  # a PID does not predict
    page.get_by_role("combobox", name="Controller", exact=True).select_option("mpc")
    page.wait_for_function("() => window.VCL.app.state.controller === 'mpc'"
                           " && !window.VCL.app.state.preparing", timeout=60000)
    switch.wait_for(state="visible")
    assert switch.is_checked()
    button(page, "Auto").click()
    page.wait_for_function("() => window.VCL.app.state.mode === 'auto'")
    type_value(page, "t max", "1")  # a window of 1 min: it follows the run before the end
    button(page, "Run").click()
    page.wait_for_function("() => window.VCL.app.chart.prediction"
                           " && window.VCL.app.chart.prediction.sample >= 3", timeout=120000)
    button(page, "Stop").click()
    page.wait_for_function("() => !window.VCL.app.state.running")
    page.wait_for_timeout(300)  # the last redraw
    pred = page.evaluate("() => window.VCL.app.chart.prediction")
    drawn = {t["name"]: t for t in _predicted(page)}
    assert set(drawn) == {"c predicted", "h predicted", "Tc predicted", "F predicted"}, drawn
    for name, trace in drawn.items():
        series = pred["series"][name.split()[0]]
        assert trace["x"] == pytest.approx(series["t"]) and trace["y"] == pytest.approx(series["y"])
    assert drawn["c predicted"]["yaxis"] == "y" and drawn["Tc predicted"]["yaxis"] == "y2"
    lines = page.evaluate("""() => document.getElementById('chart').data
        .filter(t => t.name.endsWith(' predicted')).map(t => [t.line.dash, t.line.color])""")
    colours = page.evaluate("""() => Object.fromEntries(window.VCL.app.state.plant_info.outputs
        .concat(window.VCL.app.state.plant_info.inputs).map(v => [v.name, v.color]))""")
    assert all(dash == "longdash" for dash, _ in lines)
    assert sorted(c for _, c in lines) == sorted(colours[n] for n in ("c", "h", "Tc", "F"))
    # The predicted horizon starts at the sample's time, Np samples of Ts ahead.
    Ts = page.evaluate("() => window.VCL.app.state.controller_params.Ts")
    Np = page.evaluate("() => window.VCL.app.state.controller_params.Np")
    assert pred["series"]["c"]["t"][0] == pytest.approx(pred["t0"])
    assert pred["series"]["c"]["t"][-1] == pytest.approx(pred["t0"] + Np * Ts)
    # The following window keeps room ahead of now for the horizon (up to half its width).
    x0, x1 = page.evaluate("() => document.getElementById('chart').layout.xaxis.range")
    now = page.evaluate("() => window.VCL.app.chart.lastT")
    assert x0 <= now and x1 >= min(pred["t0"] + Np * Ts, now + (x1 - x0) / 2) - 1e-9
    if SHOTS:
        page.screenshot(path=f"{SHOTS}/mpc-prediction-{size[0]}.png", full_page=True)
    # Off and on again from the keyboard.
    switch.focus()
    page.keyboard.press("Space")
    page.wait_for_function("() => !document.getElementById('chart').data"
                           ".some(t => t.name.endsWith(' predicted'))")
    page.keyboard.press("Space")
    page.wait_for_function("() => document.getElementById('chart').data"
                           ".some(t => t.name.endsWith(' predicted'))")
    box = switch.bounding_box()
    assert box and box["x"] >= 0 and box["x"] + box["width"] <= size[0]
    # Manual: the controller is off, so is what it thought.
    button(page, "Manual").click()
    page.wait_for_function("() => !document.getElementById('chart').data"
                           ".some(t => t.name.endsWith(' predicted'))")
    assert not rec.errors, rec.errors
