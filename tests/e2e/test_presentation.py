"""Presentation mode (issue 10): one switch, larger type, thicker traces, higher contrast,
still within a 1280x720 projector's width, kept after a reload."""

from __future__ import annotations

from tests.e2e._page import wait_until


def test_presentation_mode_at_1280x720(browser, live_server):
    context = browser.new_context(viewport={"width": 1280, "height": 720})
    page = context.new_page()
    try:
        page.goto(live_server + "/")
        page.wait_for_function("() => window.VCL?.app?.state", timeout=20000)
        page.get_by_role("button", name="Run", exact=True).click()
        wait_until(lambda: page.locator("#chart .js-line").count() > 0, 20, "the chart's lines")
        size = "() => parseFloat(getComputedStyle(document.documentElement).fontSize)"
        width = ("() => Math.max(...[...document.querySelectorAll('#chart .js-line')]"
                 ".map((p) => parseFloat(getComputedStyle(p).strokeWidth)))")
        ink = "() => getComputedStyle(document.body).color"
        before, before_width = page.evaluate(size), page.evaluate(width)
        switch = page.get_by_role("button", name="Presentation mode", exact=True)
        switch.focus()
        page.keyboard.press("Enter")  # from the keyboard
        assert switch.get_attribute("aria-pressed") == "true"
        after = page.evaluate(size)
        assert after >= 1.25 * before, (before, after)
        wait_until(lambda: page.evaluate(width) >= 4, 10, "thicker traces")
        assert before_width <= 2
        assert page.evaluate(ink) == "rgb(0, 0, 0)"  # black text on white
        colours = page.evaluate("() => { const s = getComputedStyle(document.getElementById("
                                "'present-button')); return [s.color, s.backgroundColor]; }")
        assert colours == ["rgb(23, 50, 79)", "rgb(255, 255, 255)"]  # the switch reads "on"
        # Still one screen wide: nothing runs off the projector's right edge.
        assert page.evaluate("() => document.documentElement.scrollWidth") <= 1280
        page.screenshot(path="/tmp/vcl_e2e_presentation.png")
        page.reload()
        page.wait_for_function("() => window.VCL?.app?.state", timeout=20000)
        assert page.get_by_role("button", name="Presentation mode").get_attribute(
            "aria-pressed") == "true"
        assert page.evaluate(size) == after
    finally:
        context.close()
