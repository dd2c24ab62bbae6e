"""Lecture broadcast and fork (issue 10), with the real server and three Chromium pages: the
instructor broadcasts; two students follow; one forks and changes a gain while the other keeps
following, unchanged; a follower can never drive the lecture."""

from __future__ import annotations

import json

import pytest

from tests.conftest import start_server
from tests.e2e._page import state, wait_until

TOKEN = "instructor-token-for-tests"


@pytest.fixture(scope="module")
def server():
    with start_server(env={"VCL_INSTRUCTOR_TOKEN": TOKEN}) as url:
        yield url


def _page(browser, url: str):
    context = browser.new_context(viewport={"width": 1280, "height": 720})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.goto(url)
    page.wait_for_function("() => window.VCL && window.VCL.app && window.VCL.app.state",
                           timeout=20000)
    return context, page, errors


def test_follow_fork_and_follow_on(browser, server):
    contexts = []
    try:
        ctx, teacher, t_errors = _page(browser, f"{server}/?instructor={TOKEN}")
        contexts.append(ctx)
        panel = teacher.locator("#broadcast-panel")
        assert panel.is_visible()
        teacher.get_by_role("button", name="Broadcast to the class").click()
        status = teacher.locator("#broadcast-status")
        wait_until(lambda: "join code" in status.inner_text(), 10, "the join code")
        code = status.get_attribute("data-code")
        assert len(code) == 6
        teacher.get_by_role("button", name="Run", exact=True).click()
        teacher.locator("#p-controller-Kc").fill("3")
        teacher.locator("#p-controller-Kc").press("Enter")
        wait_until(lambda: state(teacher, "controller_params.Kc") == 3.0, 10, "Kc = 3")

        # Two students follow; the join code typed in lower case still finds the lecture.
        ctx, alice, a_errors = _page(browser, f"{server}/lecture/{code.lower()}/")
        contexts.append(ctx)
        ctx, bob, b_errors = _page(browser, f"{server}/lecture/{code}/")
        contexts.append(ctx)
        for student in (alice, bob):
            assert student.locator("#follow-banner").is_visible()
            assert state(student, "controller_params.Kc") == 3.0
            # The instructor's session id is a bearer token: a follower never sees it.
            assert state(student, "session") == f"lecture-{code}"
            assert student.evaluate("() => document.getElementById('interaction-panel').inert")
        wait_until(lambda: "2 following" in status.inner_text(), 10, "two followers")
        # The analysis is relayed too (a newcomer asks the lecture for one).
        wait_until(lambda: bob.evaluate("() => document.getElementById('analysis-banner')"
                                        "?.textContent ?? ''") not in ("", "Waiting for the "
                                                                      "analysis…"),
                   20, "the follower's analysis")
        t0 = state(bob, "t")
        wait_until(lambda: bob.evaluate("() => window.VCL.app.chart.data.t?.length ?? 0") > 20,
                   10, "frames reach the follower")
        # A follower sends a change by hand: refused, and the lecture does not change.
        bob.evaluate("() => { window.__err = null; document.addEventListener('vcl:error', "
                     "(e) => { window.__err = e.detail; }); }")
        for msg in ({"type": "set_params", "target": "controller", "values": {"Kc": 9}},
                    {"type": "stop"}, {"type": "clear"}, {"type": "broadcast", "on": False},
                    {"type": "hello", "session": None}):
            bob.evaluate("(m) => { window.__err = null; window.VCL.send(m); }", msg)
            err = wait_until(lambda: bob.evaluate("() => window.__err"), 10, f"refusal of {msg}")
            assert "read-only" in err["message"] or err["field"] == "type", err
        assert state(teacher, "controller_params.Kc") == 3.0 and state(teacher, "running")

        # The instructor shows the Analysis tab: the followers show it too.
        teacher.locator("#tab-analysis").click()
        wait_until(lambda: bob.locator("#tab-analysis").get_attribute("aria-selected") == "true",
                   10, "the follower shows the instructor's tab")

        # Alice forks: a session of her own, from the lecture's state of that instant.
        teacher_t = state(teacher, "t")
        ms = alice.evaluate("""() => new Promise((done) => {
            const start = performance.now();
            document.addEventListener('vcl:welcome', (e) => {
              if (e.detail.forked) done(performance.now() - start);
            }, { once: true });
            document.getElementById('fork-button').click();
        })""")
        assert ms < 1000, f"the fork took {ms:.0f} ms"
        assert alice.locator("#follow-banner").is_hidden()
        assert not alice.evaluate("() => document.getElementById('interaction-panel').inert")
        assert state(alice, "session") != f"lecture-{code}"
        assert state(alice, "controller_params.Kc") == 3.0
        assert state(alice, "t") >= teacher_t  # it goes on from the lecture's instant
        assert alice.evaluate("() => window.VCL.app.chart.data.t?.length ?? 0") > 20  # history
        alice.locator("#p-controller-Kc").fill("7")
        alice.locator("#p-controller-Kc").press("Enter")
        wait_until(lambda: state(alice, "controller_params.Kc") == 7.0, 10, "Alice's Kc = 7")
        # The instructor and Bob are unchanged; Bob still follows the run.
        assert state(teacher, "controller_params.Kc") == 3.0
        assert state(bob, "controller_params.Kc") == 3.0
        t1 = state(bob, "t")
        wait_until(lambda: bob.evaluate("() => window.VCL.app.chart.lastT") > t1 + 0.5, 10,
                   "Bob's chart goes on")
        assert t1 >= t0
        wait_until(lambda: "1 following" in status.inner_text(), 10, "one follower left")
        teacher.screenshot(path="/tmp/vcl_e2e_lecture_teacher.png")
        bob.screenshot(path="/tmp/vcl_e2e_lecture_follower.png")
        for errors in (t_errors, a_errors, b_errors):
            assert not [e for e in errors if "read-only" not in e], errors
    finally:
        for c in contexts:
            c.close()


def test_a_wrong_token_opens_a_student_page(browser, server):
    ctx, page, _ = _page(browser, f"{server}/?instructor=wrong-token")
    try:
        assert page.locator("#broadcast-panel").is_hidden()
        page.evaluate("() => { window.__err = null; document.addEventListener('vcl:error', "
                      "(e) => { window.__err = e.detail; }); window.VCL.send("
                      + json.dumps({"type": "broadcast", "on": True}) + "); }")
        err = wait_until(lambda: page.evaluate("() => window.__err"), 10, "the refusal")
        assert "locked by the instructor" in err["message"]
    finally:
        ctx.close()


def test_the_class_overview_watches_and_presents_a_student(browser, server):
    contexts = []
    try:
        ctx, teacher, t_errors = _page(browser, f"{server}/?instructor={TOKEN}")
        contexts.append(ctx)
        ctx, ann, _ = _page(browser, f"{server}/?student=Ann")
        contexts.append(ctx)
        ann.locator("#p-controller-Kc").fill("4")
        ann.locator("#p-controller-Kc").press("Enter")
        wait_until(lambda: state(ann, "controller_params.Kc") == 4.0, 10, "Ann's Kc = 4")
        row = teacher.locator(".class-row", has_text="Ann")
        row.wait_for(timeout=10000)
        assert "Ann · Manual · t = 0.0 s (stopped)" in row.inner_text()
        # Watch: Ann's session, read-only, in a tab of its own.
        with teacher.context.expect_page() as popup:
            row.get_by_role("button", name="Watch Ann").click()
        watch = popup.value
        watch.wait_for_function("() => window.VCL?.app?.state", timeout=20000)
        assert state(watch, "controller_params.Kc") == 4.0
        assert watch.locator("#follow-banner").is_visible()
        # Present: the broadcast's followers see Ann's run, then the instructor's again.
        teacher.get_by_role("button", name="Broadcast to the class").click()
        status = teacher.locator("#broadcast-status")
        wait_until(lambda: "join code" in status.inner_text(), 10, "the join code")
        code = status.get_attribute("data-code")
        ctx, bob, _ = _page(browser, f"{server}/lecture/{code}/")
        contexts.append(ctx)
        assert state(bob, "controller_params.Kc") == 1.0  # the instructor's own run
        teacher.locator(".class-row", has_text="Ann").get_by_role(
            "button", name="Show Ann to the class").click()
        wait_until(lambda: state(bob, "controller_params.Kc") == 4.0, 10, "Bob sees Ann's run")
        teacher.locator(".class-row", has_text="Ann").get_by_role(
            "button", name="Show my own run").click()
        wait_until(lambda: state(bob, "controller_params.Kc") == 1.0, 10, "back to the lecture")
        assert state(bob, "session") == f"lecture-{code}"  # never a student's id either
        teacher.screenshot(path="/tmp/vcl_e2e_class_overview.png")
        assert not t_errors, t_errors
    finally:
        for c in contexts:
            c.close()
