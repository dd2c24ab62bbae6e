"""The page shows exactly what the server enforces (issue 10): every control the page leaves
enabled is accepted when sent, every control it disables is refused when sent by hand."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from tests.conftest import LabClient, start_server
from tests.e2e._page import state, wait_until
from vcl.labs.example import EXAMPLE


def _sent_by_hand(page, msg: dict) -> str | None:
    """Send ``msg`` from the page's own socket; the error's message, or None when accepted."""
    page.evaluate("() => { window.__errors = []; document.addEventListener('vcl:error', "
                  "(e) => window.__errors.push(e.detail.message), {once: true}); }")
    before = page.evaluate("() => window.VCL.app.state")
    page.evaluate("(m) => window.VCL.send(m)", msg)
    return wait_until(lambda: (page.evaluate("() => window.__errors[0] ?? null")
                               or (page.evaluate("() => window.VCL.app.state") != before
                                   and "accepted")), 10, f"an answer to {msg}")


def _param_agreement(page) -> list[tuple[str, bool, bool]]:
    """(parameter, disabled in the page, refused by the server) for every plant and controller
    parameter shown."""
    out = []
    for target in ("plant", "controller"):
        values = state(page, f"{target}_params")
        ranges = {p["name"]: (p["min"], p["max"], p["kind"])
                  for p in state(page, f"{target}_info.parameters")}
        for name, value in values.items():
            box = page.locator(f"#p-{target}-{name}")
            if not box.count() or not box.is_visible():
                continue
            disabled = box.is_disabled()
            lo, hi, kind = ranges[name]
            if kind != "float":
                continue  # switches and menus: a structural change, tried elsewhere
            # A value inside the range the page offers, different from the present one.
            new = value + 0.5 * (hi - value) if hi - value > 1e-9 else value - 0.5 * (value - lo)
            answer = _sent_by_hand(page, {"type": "set_params", "target": target,
                                          "values": {name: new}})
            out.append((f"{target}.{name}", disabled, answer != "accepted"))
    return out


@pytest.mark.parametrize("live_server", [{"args": ["--lock", "plant=fopdt",
                                                   "--lock", "controller=pi2"]}],
                         indirect=True)
def test_a_locked_plant_and_controller_leave_their_parameters_free(lab_page):
    page, rec = lab_page
    assert state(page, "plant") == "fopdt" and state(page, "controller") == "pi2"
    rows = _param_agreement(page)
    assert rows, "no parameter was tried"
    disagree = [r for r in rows if r[1] != r[2]]
    assert not disagree, f"page and server disagree (name, disabled, refused): {disagree}"
    # The lock is on the module, not on its parameters: they are all free, and so are the
    # tuning buttons.
    assert not any(disabled for _, disabled, _ in rows)
    assert page.get_by_role("button", name="Tune from FOPDT").count() == 0 or \
        page.locator("#controller-actions button").first.is_enabled()
    assert page.locator("#plant-select").is_disabled()
    assert page.locator("#controller-select").is_disabled()
    assert not rec.errors, rec.errors


# ---------------------------------------------------------------------------- a folder of labs
HOMEWORK = EXAMPLE.replace('tabs = ["analysis"]', 'tabs = ["analysis", "plant"]').replace(
    "# tracking = {", "tracking = {")
BROKEN = 'title = "Broken"\n[plant]\nname = "fopdt"\n[plant.params]\ntau = { valu = 3 }\n'


@pytest.fixture(scope="module")
def labs_server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("labs")
    (folder / "hw.toml").write_text(HOMEWORK, encoding="utf-8")
    (folder / "broken.toml").write_text(BROKEN, encoding="utf-8")
    # The server's secret in a folder of the test's own (never the user's configuration).
    secret = tmp_path_factory.mktemp("config") / "secret"
    with start_server(args=["--labs", str(folder)], env={"VCL_SECRET_FILE": str(secret)}) as url:
        _SECRETS[url] = str(secret)
        yield url, folder


_SECRETS: dict[str, str] = {}


def _secret_of(url: str) -> str:
    return _SECRETS[url]


def _open(browser, url: str):
    context = browser.new_context(viewport={"width": 1280, "height": 720}, accept_downloads=True)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.goto(url)
    return context, page, errors


def _connected(page) -> None:
    page.wait_for_selector("#animation-root[data-ready=true]", timeout=20000)
    page.wait_for_function("() => window.VCL && window.VCL.app && window.VCL.app.state")


def test_the_start_page_lists_the_labs_and_the_problems_of_a_broken_one(browser, labs_server):
    url, folder = labs_server
    context, page, errors = _open(browser, url + "/")
    try:
        link = page.get_by_role("link", name="Tune the PI² on a plant with dead time")
        assert link.get_attribute("href") == "/lab/hw/"
        problems = page.locator("#lab-broken .lab-problems").inner_text()
        assert f"{folder / 'broken.toml'}, line 5, plant.params.tau.valu: unknown key" in problems
        # The lab asks for a name (its draws follow it): the field is required and labelled.
        name = page.get_by_role("textbox", name="Your name", exact=True)
        assert name.get_attribute("required") is not None
        name.fill("Ann")
        page.get_by_role("button", name="Open Tune the PI² on a plant with dead time").click()
        page.wait_for_url("**/lab/hw/?student=Ann")
        _connected(page)
        assert state(page, "plant") == "fopdt"
        page.screenshot(path="/tmp/vcl_e2e_lab_homework.png")
        assert not errors, errors
    finally:
        context.close()
    # The broken lab has no page, and the server goes on serving the others.
    import urllib.error
    import urllib.request

    with pytest.raises(urllib.error.HTTPError) as info:
        urllib.request.urlopen(url + "/lab/broken/", timeout=10)
    assert info.value.code == 404


def test_a_lab_page_shows_and_enforces_its_file(browser, labs_server):
    url, _ = labs_server
    context, page, errors = _open(browser, url + "/lab/hw/?student=Ann")
    try:
        _connected(page)
        # Hidden tabs are absent from the page and from keyboard navigation.
        assert page.locator("#tab-analysis, #panel-analysis, #tab-plant, #panel-plant").count() == 0
        tabs = page.get_by_role("tab")
        tabs.first.focus()
        seen = []
        for _ in range(tabs.count() + 1):
            seen.append(page.evaluate("() => document.activeElement.textContent.trim()"))
            page.keyboard.press("ArrowRight")
        assert seen == ["Information", "Controller", "Simulation", "Information"]
        # The experiment text is beside the lab.
        dock = page.locator("#experiment-dock")
        assert dock.is_visible() and "Homework: tune the PI²" in dock.inner_text()
        # Locked: disabled, and refused when sent by hand. Bounded: the box offers the lab's range.
        assert page.locator("#p-plant-K").is_disabled()
        assert _sent_by_hand(page, {"type": "set_params", "target": "plant",
                                    "values": {"K": 3.0}}).endswith("locked by the instructor")
        kc = page.locator("#p-controller-Kc")
        assert kc.is_enabled() and (kc.get_attribute("min"), kc.get_attribute("max")) == (
            "0.05", "20")
        assert "outside this lab's range [0.05, 20]" in _sent_by_hand(
            page, {"type": "set_params", "target": "controller", "values": {"Kc": 25.0}})
        rows = _param_agreement(page)
        assert not [r for r in rows if r[1] != r[2]], rows
        assert _sent_by_hand(page, {"type": "set_mode", "mode": "manual"}).endswith(
            "locked by the instructor")
        assert page.locator("#gen-kind").is_disabled()  # the scenario's set point is fixed
        box = page.get_by_role("checkbox", name="Set point tracks PV in Manual")
        assert box.is_disabled() and not box.is_checked()  # the lab fixes tracking off
        assert _sent_by_hand(page, {"type": "set_tracking", "on": True}) == (
            "set point tracking in Manual (off) is locked by the instructor")
        # The student's draw: the same name gives the same gain in another session.
        k = state(page, "plant_params.K")
        assert not errors, errors
    finally:
        context.close()
    context, page, errors = _open(browser, url + "/lab/hw/?student=Ann")
    try:
        _connected(page)
        assert state(page, "plant_params.K") == k
    finally:
        context.close()


def test_an_edited_lab_applies_to_sessions_started_after_without_a_restart(labs_server):
    url, folder = labs_server
    path = folder / "edited.toml"
    path.write_text('title = "Edited"\nmode = {value = "manual", locked = true}\n'
                    '[plant]\nname = "fopdt"\n', encoding="utf-8")
    before = LabClient(url, lab="edited")
    assert before.welcome["state"]["locks"] == {"mode": "manual"}
    assert before.welcome["lab"]["title"] == "Edited"
    # The instructor opens Auto (and fixes tau) while the server runs.
    path.write_text('title = "Edited again"\nmode = "auto"\n[plant]\nname = "fopdt"\n'
                    '[plant.params]\ntau = {value = 4.0, locked = true}\n', encoding="utf-8")
    os.utime(path, ns=(time.time_ns(), time.time_ns() + 10**9))
    after = LabClient(url, lab="edited", name="Bob")
    st = after.welcome["state"]
    assert st["mode"] == "auto" and st["plant_params"]["tau"] == 4.0
    assert st["locks"] == {"params": {"plant.tau": {"locked": True}}}
    assert after.welcome["lab"]["title"] == "Edited again"
    after.request({"type": "set_mode", "mode": "manual"})  # free now
    # The session started before keeps the lab it started with.
    before.send({"type": "set_mode", "mode": "auto"})
    assert before.wait("error")["field"] == "mode"
    # The export says which lab, which version of its file, and who.
    with urllib.request.urlopen(f"{url}/api/sessions/{after.session}/export", timeout=10) as r:
        head = r.read().decode()
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    assert f"# lab: edited (Edited again)\n# lab file sha256: {digest}\n# student: Bob\n" in head
    for c in (before, after):
        c.close()


CHECKS_LAB = '''
title = "Checks"
speed = 0
mode = { value = "auto", locked = true }

[plant]
name = "fopdt"
locked = true
params.K = { value = 1.0, locked = true }
params.tau = { value = 2.0, locked = true }
params.theta = { value = 0.0, locked = true }

[controller]
name = "pid"
locked = true
params.Kc = 2.0
params.tau_i = 0.5
params.tau_d = { value = 0.0, locked = true }

[signals."setpoint:y"]
kind = "step"
amplitude = 1.0
start = 1.0
locked = true

[[checks]]
metric = "overshoot"
max = 5.0
after = 1.0
until = 21.0

[[checks]]
metric = "settling_time"
max = 6.0
after = 1.0
until = 21.0

[[checks]]
metric = "offset"
max = 1.0
after = 1.0
until = 21.0
'''


def _verdicts(page) -> dict[str, dict]:
    return page.evaluate("() => Object.fromEntries((window.__checks?.results ?? [])"
                         ".map((r) => [r.metric, r]))")


def test_checks_are_judged_live_on_the_simulation_tab(browser, labs_server):
    import control
    import numpy as np

    url, folder = labs_server
    (folder / "checks.toml").write_text(CHECKS_LAB, encoding="utf-8")
    context, page, errors = _open(browser, url + "/lab/checks/")
    try:
        _connected(page)
        page.evaluate("() => document.addEventListener('vcl:checks', "
                      "(e) => { window.__checks = e.detail; })")
        assert page.locator("#speed-select").input_value() == "0"  # the lab's speed
        box = page.locator("#lab-checks")
        assert box.is_visible() and page.locator("#check-list li").count() == 3
        page.get_by_role("button", name="Run", exact=True).click()
        done = wait_until(lambda: (v := _verdicts(page)) and len(v) == 3 and all(
            r["status"] != "pending" and "so far" not in r["text"] for r in v.values()) and v,
            60, "the checks judged at t = 21 s")
        # The reference: the same PI loop by hand, python-control's step_info.
        loop = control.feedback(control.tf([2 * 0.5, 2], [0.5, 0]) * control.tf([1], [2, 1]), 1)
        info = control.step_info(loop, T=np.linspace(0, 20, 200_001))
        assert done["overshoot"]["status"] == "not met"
        assert done["overshoot"]["value"] == pytest.approx(info["Overshoot"], abs=0.01)
        assert done["overshoot"]["margin"] == pytest.approx(5 - info["Overshoot"], abs=0.01)
        assert done["settling_time"]["status"] == "met"
        assert done["settling_time"]["value"] == pytest.approx(info["SettlingTime"], abs=0.011)
        assert done["offset"]["status"] == "met"
        item = page.locator('#check-list li[data-metric="overshoot"]')
        assert item.inner_text().startswith("✗Overshoot: not met · 19.6%, wanted ≤ 5% (off by")
        assert page.locator("#checks-summary").inner_text() == "2 of 3 checks met"
        page.screenshot(path="/tmp/vcl_e2e_lab_checks.png")
        # The export a student hands in: the checks' verdicts, signed; one changed sample fails.
        with page.expect_download() as dl:
            page.get_by_role("button", name="Export", exact=True).click()
        path = Path(dl.value.path())
        text = path.read_text(encoding="utf-8")
        assert "# check: Overshoot: not met (19.6%, wanted ≤ 5%)\n" in text
        assert "# check: Settling time: met (5.2" in text
        env = {**os.environ, "VCL_SECRET_FILE": _secret_of(url)}
        ok = subprocess.run([sys.executable, "-m", "vcl.cli", "verify", str(path)], env=env,
                            capture_output=True, text=True, timeout=60)
        assert ok.returncode == 0 and ": OK: unmodified" in ok.stdout, ok
        rows = text.splitlines()
        k = next(i for i, line in enumerate(rows) if line.startswith("t,")) + 100
        cells = rows[k].split(",")
        cells[1] = f"{float(cells[1]) + 0.01:.10g}"  # a student "improves" one sample
        rows[k] = ",".join(cells)
        tampered = path.with_name("tampered.csv")
        tampered.write_text("\n".join(rows) + "\n", encoding="utf-8")
        bad = subprocess.run([sys.executable, "-m", "vcl.cli", "verify", str(tampered)],
                             env=env, capture_output=True, text=True, timeout=60)
        assert bad.returncode == 1 and "NOT VERIFIED: the signature does not match" in bad.stdout
        # The student tunes: tau_i = tau cancels the plant's pole, a first-order loop that does
        # not overshoot. Clear and run again: every check met.
        box_ti = page.locator("#p-controller-tau_i")
        box_ti.fill("2")
        box_ti.press("Enter")
        wait_until(lambda: state(page, "controller_params.tau_i") == 2.0, 10, "tau_i = 2")
        page.evaluate("() => { window.__checks = null; window.VCL.send({type: 'clear'}); }")
        wait_until(lambda: state(page, "t") == 0 or state(page, "rows") == 0, 10, "the clear")
        page.evaluate("() => window.VCL.send({type: 'run'})")
        wait_until(lambda: (v := _verdicts(page)) and len(v) == 3 and all(
            r["status"] == "met" and "so far" not in r["text"] for r in v.values()), 60,
            "every check met")
        assert page.locator("#checks-summary").inner_text() == "3 of 3 checks met"
        assert not errors, errors
    finally:
        context.close()
