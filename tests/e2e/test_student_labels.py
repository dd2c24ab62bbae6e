"""Readable and explained (issue 11): sizes at 1280x720 and 390x844, parameter descriptions
beside their symbols, named choices for an int parameter, the set point marked inactive in
Manual, and a signal generator that applies whole signals only (a late ramp starts now)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest

from tests.e2e._page import button, run_for, spin, state, type_value, wait_until

pytestmark = pytest.mark.e2e

# A plugin plant with a named int parameter, written where the test server can load it.
PLUGIN = Path(tempfile.mkdtemp(prefix="vcl-choices-"))
(PLUGIN / "choice_plant.py").write_text(
    '''"""A first-order plant with a named int parameter (the page shows a menu)."""

from vcl import Parameter, Plant, Variable, register_plant


@register_plant
class ChoicePlant(Plant):
    name = "choice_plant"
    title = "Plant with a named choice"
    doc = "$$\\dot y = -y + f u$$ for the form $f$ chosen by name."
    parameters = (
        Parameter("form", "form", "", 1, 1, 3, "Which form of the model", kind="int",
                  choices=("1: lag", "2: lag with gain 2", "3: lag with gain 3")),
    )
    states = (Variable("y", "y", "", "#1f77b4", "state"),)
    inputs = (Variable("u", "u", "", "#d62728", "mv"),)
    outputs = (Variable("y", "y", "", "#1f77b4", "pv"),)
    pairings = {"u": ("y",)}

    def f(self, t, x, u, d, p):
        return [-x[0] + p["form"] * u[0]]
''',
    encoding="utf-8",
)


def _font_px(page, selector: str) -> float:
    """The smallest rendered font size (px on screen) of the elements matching ``selector``."""
    return page.evaluate(
        "(s) => Math.min(...[...document.querySelectorAll(s)].map(e =>"
        " parseFloat(getComputedStyle(e).fontSize) * e.getScreenCTM().a))",
        selector,
    )


def test_parameters_say_what_they_are_beside_the_symbol(lab_page):
    page, rec = lab_page
    desc = page.locator('#plant-params [data-param="J"] .param-desc')
    assert desc.is_visible() and desc.inner_text() == "Rotor moment of inertia"
    box = spin(page, "J")  # the name stays the visible label
    assert "p-plant-J-desc" in box.get_attribute("aria-describedby").split()
    same_row = box.bounding_box()["y"] - 40 < desc.bounding_box()["y"]
    assert same_row and desc.bounding_box()["y"] < box.bounding_box()["y"] + 60
    assert not rec.errors, rec.errors


def test_the_set_point_is_marked_inactive_in_manual(lab_page):
    page, rec = lab_page
    note = page.locator("#sp-omega-note")
    assert note.is_visible() and "inactive in Manual" in note.inner_text()
    assert "sp-omega-note" in spin(page, "Set point").get_attribute("aria-describedby")
    button(page, "Auto").click()
    page.wait_for_function("() => window.VCL.app.state.mode === 'auto'")
    wait_until(lambda: not note.is_visible(), what="the note gone in Auto")
    assert not rec.errors, rec.errors


def test_the_generator_applies_whole_signals_and_a_late_ramp_starts_now(lab_page):
    page, rec = lab_page
    run_for(page, 2.0, speed="10")
    amplitude = spin(page, "Amplitude")
    amplitude.fill("2")
    amplitude.press("Tab")  # edited, not applied
    assert "not applied yet" in page.locator("#gen-pending").inner_text()
    page.get_by_role("combobox", name="Kind", exact=True).select_option("ramp")
    page.wait_for_timeout(400)
    sig = state(page, "signals['mv:V']")
    assert sig["kind"] == "constant" and sig["amplitude"] == 0, "a partial signal reached the plant"
    assert amplitude.input_value() == "2"  # the edit survives the state messages
    t0 = page.evaluate("() => window.VCL.app.animation.values.t")
    button(page, "Apply signal").click()
    page.wait_for_function("() => window.VCL.app.state.signals['mv:V'].kind === 'ramp'")
    sig = state(page, "signals['mv:V']")
    assert sig["amplitude"] == 2
    assert sig["start"] >= t0 - 0.05, "the late ramp starts at 0 (it jumps to t x slope)"
    assert page.locator("#gen-pending").inner_text() == ""

    # a Start typed by the student is kept
    type_value(page, "Start", "1")
    page.wait_for_function("() => window.VCL.app.state.signals['mv:V'].start === 1")
    assert not rec.errors, rec.errors


@pytest.mark.parametrize("live_server", [{"plugins": [PLUGIN]}], indirect=True)
def test_an_int_parameter_with_named_choices_is_a_menu(lab_page):
    page, rec = lab_page
    page.get_by_role("combobox", name="Plant", exact=True).select_option("choice_plant")
    page.wait_for_function("() => window.VCL.app.state.plant === 'choice_plant'")
    menu = page.get_by_role("combobox", name="form", exact=True)
    assert menu.locator("option").all_inner_texts() == [
        "1: lag",
        "2: lag with gain 2",
        "3: lag with gain 3",
    ]
    assert page.get_by_role("spinbutton", name="form").count() == 0  # no number box or slider
    assert page.get_by_role("slider", name="form").count() == 0
    menu.select_option(label="3: lag with gain 3")
    page.wait_for_function("() => window.VCL.app.state.plant_params.form === 3")
    assert not rec.errors, rec.errors


@pytest.mark.parametrize("size", [(1280, 720), (390, 844)])
def test_the_animation_is_readable_on_a_projector_and_a_phone(lab_page, size):
    page, rec = lab_page
    page.set_viewport_size({"width": size[0], "height": size[1]})
    button(page, "Auto").click()
    page.wait_for_function("() => window.VCL.app.state.mode === 'auto'")
    page.wait_for_selector("#animation-root .sp-knob")
    assert _font_px(page, "#animation-root .caption") >= 12
    assert _font_px(page, "#animation-root .wire-label") >= 12
    hit = page.locator("#animation-root .sp-hit").bounding_box()
    assert min(hit["width"], hit["height"]) >= 24, hit
    assert not rec.errors, rec.errors
