"""The free lab's name field (issue 10): labelled "Your name", typed from the keyboard, carried
by the export; it fits a 390x844 phone and reads at 1280x720."""

from __future__ import annotations

import pytest

from tests.e2e._page import wait_until

EXPORT = "(s) => fetch(`/api/sessions/${s}/export?format=csv`).then(r => r.text())"


@pytest.mark.parametrize("width, height", [(1280, 720), (390, 844)])
def test_a_name_typed_in_the_free_lab_is_in_the_export(browser, live_server, width, height):
    context = browser.new_context(viewport={"width": width, "height": height})
    try:
        page = context.new_page()
        page.goto(live_server + "/")
        page.wait_for_function("() => window.VCL?.app?.state", timeout=30000)
        box = page.get_by_role("textbox", name="Your name", exact=True)
        box.scroll_into_view_if_needed()
        assert box.is_visible()
        b = box.bounding_box()
        assert b["x"] >= 0 and b["x"] + b["width"] <= width and b["height"] >= 20
        box.focus()
        page.keyboard.type("Ann Lee")
        page.keyboard.press("Enter")
        session = page.evaluate("() => window.VCL.app.state.session")
        wait_until(lambda: "# student: Ann Lee\n" in page.evaluate(EXPORT, session), 10,
                   "the name in the export")
        assert page.get_by_text("in your exports").is_visible()
        page.reload()  # the session keeps it
        page.wait_for_function("() => window.VCL?.app?.state", timeout=30000)
        wait_until(lambda: page.get_by_role("textbox", name="Your name").input_value()
                   == "Ann Lee", 10, "the name shown again")
    finally:
        context.close()
