"""The page under hostile Markdown (issue 13): a plugin's documentation and an experiment file
that try every known way of running script, in headless Chromium. No dialog may open, and the
Content-Security-Policy must stop inline script even when it reaches the page by other means."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.e2e._page import button

HOSTILE = Path(__file__).resolve().parent / "plugins" / "hostile"

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.parametrize("live_server", [{"plugins": [HOSTILE],
                                             "env": {"VCL_DEFAULT_PLANT": "hostile"}}],
                            indirect=True),
]


def _watch_dialogs(page) -> list[str]:
    dialogs: list[str] = []

    def seen(dialog) -> None:
        dialogs.append(dialog.message)
        dialog.dismiss()

    page.on("dialog", seen)
    return dialogs


def test_a_hostile_doc_runs_no_script(browser, live_server) -> None:
    context = browser.new_context()
    page = context.new_page()
    dialogs = _watch_dialogs(page)
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        response = page.goto(live_server + "/")
        assert "script-src 'self'" in response.headers["content-security-policy"]
        page.wait_for_function("() => window.VCL && window.VCL.app && window.VCL.app.state")
        assert page.evaluate("() => window.VCL.app.state.plant") == "hostile"
        for tab in ("Plant", "Information"):  # show both docs, then poke at every link in them
            page.get_by_role("tab", name=tab).click()
            page.wait_for_timeout(300)
        assert page.locator("#plant-doc math").count() >= 1, "the ordinary maths is gone"
        assert "alert" in page.inner_text("#plant-doc")  # shown as text, not run
        bad = page.evaluate("""() => [...document.querySelectorAll('*')].flatMap(el =>
            [...el.attributes].filter(a => /^on/i.test(a.name) ||
              /^\\s*javascript:/i.test(a.value)).map(a => el.tagName + ' ' + a.name))""")
        assert bad == [], f"script in attributes: {bad}"
        for link in page.locator("#plant-doc a, #panel-info a").all():
            link.click(timeout=2000, force=True)
        # The page still works with the policy in force: a run draws its chart.
        page.get_by_role("tab", name="Simulation").click()
        button(page, "Run").click()
        page.wait_for_function("() => document.querySelector('#chart .main-svg') !== null",
                               timeout=20000)
        page.wait_for_function("() => (window.VCL.app.chart.data.t || []).length > 5")
        page.wait_for_timeout(500)
        assert dialogs == [], f"script ran: {dialogs}"
        csp = [e for e in errors if "Content Security Policy" in e]
        assert csp == [], f"the page itself breaks its policy: {csp}"
    finally:
        context.close()


def test_the_policy_blocks_inline_script_however_it_arrives(browser, live_server) -> None:
    """Belt and braces: markup that slips past the renderer still cannot run."""
    context = browser.new_context()
    page = context.new_page()
    dialogs = _watch_dialogs(page)
    try:
        page.goto(live_server + "/")
        page.wait_for_function("() => window.VCL && window.VCL.app && window.VCL.app.state")
        page.evaluate("""() => {
            document.getElementById('plant-doc').innerHTML +=
                '<img src="x" onerror="alert(1)"><a id="js" href="javascript:alert(2)">x</a>';
            const s = document.createElement('script');
            s.textContent = 'alert(3)';
            document.body.append(s);
        }""")
        page.get_by_role("tab", name="Plant").click()
        page.click("#js", force=True)
        page.wait_for_timeout(500)
        assert dialogs == []
    finally:
        context.close()
