"""Record and replay in the page (issue 10): Save run downloads the run file; Replay a run file…
plays it back in another page's session, which ends with the first run's
samples; the controls read at 1280x720 and fit at 390x844."""

from __future__ import annotations

import json

import pytest

from tests.conftest import start_server
from tests.e2e._page import choose_file, run_for, state, wait_until
from vcl.labs.example import EXAMPLE

EXPORT = ("(s) => fetch(`/api/sessions/${s}/export?format=csv`).then(r => r.text())"
          ".then(t => t.split('\\n').filter(l => !l.startsWith('#')))")


def _open(browser, url: str, width: int, height: int, query: str = ""):
    context = browser.new_context(viewport={"width": width, "height": height},
                                  accept_downloads=True)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url + "/" + query)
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
        # (The keyboard opens it too: test_the_replay_controls_fit_a_phone.)
        choose_file(other, replay.click, str(path))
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
        # (The whole page fits too, but for the drawing's own scroll box: test_phone_width.)
        row = page.locator(".run-controls").bounding_box()
        assert row["x"] >= 0 and row["x"] + row["width"] <= 390, row
        replay = page.get_by_role("button", name="Replay a run file…", exact=True)

        def from_the_keyboard():
            replay.focus()
            page.keyboard.press("Enter")

        choose_file(page, from_the_keyboard)
    finally:
        context.close()


@pytest.fixture(scope="module")
def labs_server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("labs")
    (folder / "hw.toml").write_text(EXAMPLE, encoding="utf-8")
    secret = tmp_path_factory.mktemp("config") / "secret"
    with start_server(args=["--labs", str(folder)], env={"VCL_SECRET_FILE": str(secret)}) as url:
        yield url


def test_a_labs_run_replays_read_only_in_that_labs_page(browser, labs_server, tmp_path):
    """Ann saves her run in the lab; Bob plays it back in the same lab's page: read-only
    (the forms inert, no export of Ann's run), then Clear Chart gives him his own run back."""
    context, page, errors = _open(browser, f"{labs_server}/lab/hw", 1280, 720, "?student=Ann")
    other_ctx = None
    try:
        run_for(page, 8.0, speed="10")
        page.evaluate("() => window.VCL.app.send({type: 'set_params', target: 'controller',"
                      " values: {Kc: 2.5}})")
        run_for(page, 8.0)
        page.get_by_role("button", name="Stop", exact=True).click()
        wait_until(lambda: state(page, "running") is False, 10, "the run to stop")
        with page.expect_download() as dl:
            page.get_by_role("button", name="Save run", exact=True).click()
        path = tmp_path / dl.value.suggested_filename
        dl.value.save_as(path)
        assert json.loads(path.read_text())["lab"]["name"] == "hw"
        original = page.evaluate(EXPORT, state(page, "session"))

        other_ctx, other, other_errors = _open(browser, f"{labs_server}/lab/hw", 1280, 720,
                                               "?student=Bob")
        own_k = state(other, "plant_params.K")
        choose_file(other, other.get_by_role("button", name="Replay a run file…", exact=True).click,
                    str(path))
        status = other.locator("#replay-status")
        wait_until(lambda: "(read-only in this lab)" in status.inner_text(), 20,
                   "the read-only replay's status line")
        assert other.evaluate("() => document.getElementById('interaction-panel').inert")
        assert other.get_by_role("button", name="Export", exact=True).is_disabled()
        assert other.get_by_role("button", name="Save run", exact=True).is_disabled()
        wait_until(lambda: state(other, "stopped_reason") == "replayed", 90,
                   "the replay to reach the run's end")
        wait_until(lambda: status.inner_text().startswith(f"Replayed {path.name}"), 10,
                   "the status to say the replay ended")
        assert other.get_by_role("button", name="Run", exact=True).is_disabled()
        other.screenshot(path="/tmp/vcl_e2e_lab_replay.png")
        # The samples are Ann's (read back through the page's history, not an export).
        n = other.evaluate("() => window.VCL.app.state.rows")
        assert n == len(original) - 2 and n > 100  # the CSV's header and its last empty line

        other.get_by_role("button", name="Clear Chart", exact=True).click()
        wait_until(lambda: state(other, "replay") is None, 20, "the way back to the lab")
        assert status.is_hidden()
        assert state(other, "plant_params.K") == own_k and state(other, "t") == 0
        assert not other.evaluate("() => document.getElementById('interaction-panel').inert")
        assert other.get_by_role("button", name="Export", exact=True).is_enabled()
        assert not other_errors and not errors
    finally:
        if other_ctx is not None:
            other_ctx.close()
        context.close()
