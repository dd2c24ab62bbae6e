"""Lab and instructions together (issue 11): an experiment kept beside the lab stays visible in
the other tabs; on a desktop the animation and interaction panels stay on screen; on a phone Run
comes before the parameters."""

from __future__ import annotations

import pytest

from tests.e2e._page import button

pytestmark = pytest.mark.e2e


def _box(page, selector: str) -> dict:
    return page.locator(selector).first.bounding_box()


def _on_screen(page, selector: str) -> bool:
    b = _box(page, selector)
    vw, vh = page.viewport_size["width"], page.viewport_size["height"]
    return b is not None and b["y"] >= 0 and b["y"] + 40 <= vh and b["x"] + 40 <= vw


@pytest.mark.parametrize("size", [(1440, 900), (1280, 720)])
def test_an_experiment_kept_beside_the_lab_stays_in_the_other_tabs(lab_page, size):
    page, rec = lab_page
    page.set_viewport_size({"width": size[0], "height": size[1]})
    page.get_by_role("tab", name="Information", exact=True).click()
    title = page.locator("article.experiment h3").first.inner_text()
    keep = page.get_by_role("button", name="Keep beside the lab", exact=True).first
    keep.click()
    assert keep.get_attribute("aria-pressed") == "true"
    dock = page.get_by_role("complementary", name=title, exact=True)
    for tab in ("Simulation", "Plant", "Analysis"):
        page.get_by_role("tab", name=tab, exact=True).click()
        assert dock.is_visible(), tab
        assert _on_screen(page, "#experiment-dock"), tab
        assert "Objective" in dock.inner_text()
        # beside the lab: it covers neither the tabs nor the animation
        d, nav, anim = (
            _box(page, "#experiment-dock"),
            _box(page, "#nav-panel"),
            _box(page, "#animation-panel"),
        )
        for other in (nav, anim):
            assert d["x"] >= other["x"] + other["width"] or d["x"] + d["width"] <= other["x"], tab
    assert page.locator("#dock-body [id]").count() == 0  # no repeated ids in the copy
    button(page, "Close experiment").click()
    assert not dock.is_visible()
    assert not rec.errors, rec.errors


def test_on_a_desktop_the_animation_and_interaction_stay_on_screen(lab_page):
    page, rec = lab_page
    page.set_viewport_size({"width": 1280, "height": 720})
    button(page, "Run").click()
    page.locator("#generator").scroll_into_view_if_needed()  # far down the Simulation tab
    page.mouse.move(900, 400)
    page.mouse.wheel(0, 4000)
    assert _on_screen(page, "#animation-root"), "the animation scrolled away"
    assert _on_screen(page, "#interaction-panel"), "the interaction panel scrolled away"
    assert page.get_by_role("button", name="Stop", exact=True).is_visible()
    assert not rec.errors, rec.errors


def test_on_a_phone_run_comes_before_the_parameters(lab_page):
    page, rec = lab_page
    page.set_viewport_size({"width": 390, "height": 844})
    run = _box(page, "#run-button")
    params = _box(page, "#plant-params")
    assert run["y"] < params["y"], "Run sits below every parameter"
    assert run["y"] + run["height"] < 2 * 844, "Run is more than a screen down"
    assert not rec.errors, rec.errors


def test_at_150_percent_zoom_the_chart_is_within_a_screen_of_the_animation(lab_page):
    page, rec = lab_page
    # 1280 x 720 at 150 % zoom is a CSS viewport of 853 x 480
    page.set_viewport_size({"width": 853, "height": 480})
    button(page, "Run").click()
    page.wait_for_function("() => document.querySelector('#chart .main-svg') !== null")
    anim, chart = _box(page, "#animation-panel"), _box(page, "#chart")
    assert chart["y"] - (anim["y"] + anim["height"]) < 480, (anim, chart)
    assert not rec.errors, rec.errors
