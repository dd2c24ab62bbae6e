"""The linear plant's CSTR preset is drawn as the reactor, in absolute units (issue 8): each
value is the published operating point plus the deviation in the units of the seed's matrices
(plants/linear/spec.py); another preset gets the generic gauges, and back again."""

from __future__ import annotations

import os

import pytest

from tests.e2e._page import button

pytestmark = pytest.mark.e2e

SHOTS = os.environ.get("VCL_SHOTS")
REACTOR = "svg[aria-label^='Reactor']"


def _preset(page, n: int) -> None:
    page.get_by_role("combobox", name="preset", exact=True).select_option(str(n))
    page.wait_for_function(f"(n) => window.VCL.app.state.plant_params.preset === {n}", arg=n,
                           timeout=60000)
    page.wait_for_function("() => !window.VCL.app.state.preparing", timeout=60000)


@pytest.mark.parametrize("size", [(1280, 720), (390, 844)])
def test_the_cstr_preset_is_the_reactor_in_absolute_units(lab_page, size):
    page, rec = lab_page
    page.set_viewport_size({"width": size[0], "height": size[1]})
    page.get_by_role("combobox", name="Plant", exact=True).select_option("linear")
    page.wait_for_function("() => window.VCL.app.state.plant === 'linear'")
    page.wait_for_selector(REACTOR, state="attached", timeout=20000)  # preset 2 is the default
    # A disturbance, so that every deviation moves away from 0.
    dist = page.evaluate("() => Object.keys(window.VCL.app.state.signals)"
                         ".filter(k => k.startsWith('disturbance:'))")
    assert dist == ["disturbance:d"], dist
    page.evaluate("() => window.VCL.send({type: 'set_signal', target: 'disturbance:d',"
                  " signal: {kind: 'constant', offset: 1.0}})")
    page.wait_for_function("() => window.VCL.app.state.signals['disturbance:d'].offset === 1")
    button(page, "Run").click()
    page.wait_for_function("() => (window.VCL.app.animation.values.t ?? 0) > 3",
                           timeout=120000)
    button(page, "Stop").click()
    page.wait_for_function("() => !window.VCL.app.state.running")
    page.wait_for_timeout(200)
    v = page.evaluate("() => window.VCL.app.animation.values")
    assert abs(v["h"]) > 1e-3 and abs(v["T"]) > 1e-3  # deviations, not absolute values
    svg = page.locator(REACTOR)
    text = svg.evaluate("n => n.textContent")
    assert f"T = {324.5 + v['T']:.1f} K" in text
    assert f"c = {0.878 + v['c']:.3f} kmol/m³" in text
    assert f"h = {0.659 + 0.1 * v['h']:.3f} m" in text
    assert f"coolant Tc = {300 + v['Tc']:.1f} K" in text
    assert f"F = {0.1 + 0.001 * v['F']:.4f}" in text
    assert f"feed F0 + ΔF0 = {0.1 + 0.001 * v['d']:.4f} m³/min" in text
    drawn = float(svg.locator("rect[data-fraction]").get_attribute("data-fraction"))
    assert drawn == pytest.approx(0.659 + 0.1 * v["h"], abs=1e-9)  # the tank is 1 m tall
    box = svg.bounding_box()
    assert box and box["x"] >= 0 and box["x"] + box["width"] <= size[0] + 1
    if SHOTS:
        page.screenshot(path=f"{SHOTS}/linear-reactor-{size[0]}.png")
    # Another model: the gauges; the CSTR preset again: the reactor.
    _preset(page, 5)
    page.wait_for_selector(REACTOR, state="detached")
    page.wait_for_selector("#animation-root .gauge", timeout=20000)
    _preset(page, 2)
    page.wait_for_selector(REACTOR, state="attached", timeout=20000)
    assert not rec.errors, rec.errors
