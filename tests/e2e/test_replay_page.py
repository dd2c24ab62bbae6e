"""Record and replay in the page (issue 10): Save run downloads the run file; Replay a run file…
plays it back in another page's session, which ends with the first run's
samples; the controls read at 1280x720 and fit at 390x844."""

from __future__ import annotations

import json

from tests.e2e._page import run_for, state, wait_until

EXPORT = ("(s) => fetch(`/api/sessions/${s}/export?format=csv`).then(r => r.text())"
          ".then(t => t.split('\\n').filter(l => !l.startsWith('#')))")


def _open(browser, url: str, width: int, height: int):
    context = browser.new_context(viewport={"width": width, "height": height},
                                  accept_downloads=True)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url + "/")
    page.wait_for_function("() => window.VCL?.app?.state", timeout=30000)
    return context, page, errors


def test_save_a_run_and_replay_it_in_another_page(browser, live_server, tmp_path):
    context, page, errors = _open(browser, live_server, 1280, 720)
    other = None
    try:
        page.evaluate("() => window.VCL.app.send({type: 'set_signal', target: 'setpoint:omega',"
                      " signal: {kind: 'step', amplitude: 0.3, start: 0.5}})")
        run_for(page, 0.8, speed="5")
        page.evaluate("() => window.VCL.app.send({type: 'set_mode', mode: 'auto'})")
        run_for(page, 1.5)
        page.evaluate("() => window.VCL.app.send({type: 'set_params', target: 'controller',"
                      " values: {Kc: 3}})")
        run_for(page, 1.0)
        page.get_by_role("button", name="Stop", exact=True).click()
        wait_until(lambda: state(page, "running") is False, 10, "the run to stop")
        save = page.get_by_role("button", name="Save run", exact=True)
        with page.expect_download() as dl:
            save.click()
        path = tmp_path / dl.value.suggested_filename
        dl.value.save_as(path)
        assert path.name.endswith(".run.json")
        kinds = [e["kind"] for e in json.loads(path.read_text())["events"]]
        assert {"signal", "speed", "mode", "controller_params"} <= set(kinds)
        original = page.evaluate(EXPORT, state(page, "session"))

        other_ctx, other, other_errors = _open(browser, live_server, 1280, 720)
        replay = other.get_by_role("button", name="Replay a run file…", exact=True)
        assert replay.is_visible()
        with other.expect_file_chooser() as chooser:
            replay.click()  # the keyboard opens it too: test_the_replay_controls_fit_a_phone
        chooser.value.set_files(str(path))
        status = other.get_by_role("status").filter(has_text="Replaying")
        wait_until(lambda: status.count() and status.first.is_visible(), 20,
                   "the replay's status line")
        assert path.name in status.first.inner_text()
        wait_until(lambda: state(other, "stopped_reason") == "replayed", 90,
                   "the replay to reach the run's end")
        replayed = other.evaluate(EXPORT, state(other, "session"))
        assert replayed == original and len(original) > 100
        other.screenshot(path="/tmp/vcl_e2e_replay.png")
        assert not other_errors
        other_ctx.close()
        assert not errors
    finally:
        context.close()


def test_the_replay_controls_fit_a_phone(browser, live_server):
    context, page, _ = _open(browser, live_server, 390, 844)
    try:
        for name in ("Save run", "Replay a run file…"):
            b = page.get_by_role("button", name=name, exact=True)
            b.scroll_into_view_if_needed()
            box = b.bounding_box()
            assert box and box["x"] >= 0 and box["x"] + box["width"] <= 390, (name, box)
            assert b.inner_text().strip() == name  # the accessible name is the label
        # (The page itself is wider than 390 px: the title bar's Presentation mode button and
        # the animation run past the edge; the run controls do not.)
        row = page.locator(".run-controls").bounding_box()
        assert row["x"] >= 0 and row["x"] + row["width"] <= 390, row
        replay = page.get_by_role("button", name="Replay a run file…", exact=True)
        replay.focus()
        with page.expect_file_chooser(timeout=30000):
            page.keyboard.press("Enter")  # from the keyboard
    finally:
        context.close()
