"""The real page in headless Chromium against the real server (issue 2, The page and Tests).

Numbers are checked against python-control: the closed-loop error after a set-point step with
the PI controller typed into the page must follow 1/(1 + C G) of the DC motor's transfer
function, so the whole path page -> websocket -> session -> engine -> frames -> export is
verified, not only that "something moved".
"""

from __future__ import annotations

import csv
import io
import time
from urllib.parse import urlparse

import control
import numpy as np
import pytest

from tests.e2e._page import button, spin, type_value, wait_until

pytestmark = pytest.mark.e2e

LOOPBACK = {"127.0.0.1", "localhost", "::1"}


def _last(page, column: str) -> float | None:
    return page.evaluate(f"() => window.VCL.app.animation.values[{column!r}] ?? null")


def _rows(page) -> int:
    return page.evaluate("() => (window.VCL.app.chart.data.t || []).length")


def _wait_value(page, column: str, pred, timeout: float = 10.0) -> float:
    def ok():
        v = _last(page, column)
        return (v,) if v is not None and pred(v) else None  # a tuple: 0.0 is a value too

    return wait_until(ok, timeout, f"the condition on {column}")[0]


def test_page_loads_nothing_from_the_internet(lab_page):
    page, rec = lab_page
    button(page, "Run").click()
    page.wait_for_function("() => (window.VCL.app.chart.data.t || []).length > 20")
    page.wait_for_function("() => document.querySelector('#chart .main-svg') !== null")
    hosts = set()
    for url in rec.urls:
        parts = urlparse(url)
        if parts.scheme in ("http", "https", "ws", "wss"):
            hosts.add(parts.hostname)
        else:
            assert parts.scheme in ("blob", "data"), url
    assert hosts and hosts <= LOOPBACK, f"requests left the machine: {sorted(hosts - LOOPBACK)}"
    assert any(u.endswith("/vendor/plotly.min.js") for u in rec.urls)
    assert any(u.endswith("/modules/plant/dc_motor/animation.js") for u in rec.urls)
    assert not rec.errors, rec.errors


def test_run_auto_tuning_setpoint_and_export(lab_page, tmp_path):
    page, rec = lab_page
    button(page, "Run").click()
    page.wait_for_function("() => (window.VCL.app.chart.data.t || []).length > 5")
    n0, t0 = _rows(page), _last(page, "t")
    time.sleep(0.6)
    assert _rows(page) > n0 and _last(page, "t") > t0, "the traces do not grow"
    assert button(page, "Stop").is_visible()
    assert page.locator("#loop-badge").inner_text() == "Open loop"

    # Close the loop mid-run: the page says so everywhere it matters.
    button(page, "Auto").click()
    page.wait_for_function("() => window.VCL.app.state.mode === 'auto'")
    assert page.locator("#loop-badge").inner_text() == "Closed loop"
    assert "Closed loop" in page.locator("#panel-simulation .loop-banner").inner_text()
    assert "Closed loop" in page.locator("#panel-analysis .loop-banner").inner_text()

    # Type a set point; r reaches the running simulation.
    type_value(page, "Set point", "1")
    _wait_value(page, "r", lambda v: v == 1.0)
    time.sleep(2.5)  # the slow default PI (Kc = 1, tau_i = 1) acts for a while
    e_before = _last(page, "e")
    assert e_before > 0.3, f"with Kc = 1 the error stays large (got {e_before})"

    # Retune mid-run: the loop now settles within a few seconds.
    type_value(page, "Kc", "50")
    page.wait_for_function("() => window.VCL.app.state.controller_params.Kc === 50")
    _wait_value(page, "e", lambda v: abs(v) < 0.02, timeout=8)
    page.screenshot(path="/tmp/vcl_e2e_auto.png")
    # The Controller tab shows the new transfer function: Kc (1 + 1/(tau_i s)) = (50 s + 50)/s.
    page.get_by_role("tab", name="Controller").click()
    tf = page.locator("#controller-tf")
    assert tf.locator(".num").inner_text() == "50 s + 50"
    assert tf.locator(".den").inner_text() == "s"
    page.get_by_role("tab", name="Simulation").click()

    # Drag the white set-point needle to the top of the speed gauge (the middle of its scale).
    knob = page.locator(".dc-motor .sp-knob").bounding_box()
    top = page.evaluate("""() => {
        const svg = document.querySelector('svg.dc-motor');
        const p = svg.createSVGPoint(); p.x = 466; p.y = 52;
        const q = p.matrixTransform(svg.getScreenCTM());
        return {x: q.x, y: q.y};
    }""")
    page.mouse.move(knob["x"] + knob["width"] / 2, knob["y"] + knob["height"] / 2)
    page.mouse.down()
    page.mouse.move((knob["x"] + top["x"]) / 2, (knob["y"] + top["y"]) / 2, steps=4)
    page.mouse.move(top["x"], top["y"], steps=4)
    page.mouse.up()
    needle = page.get_by_role("slider", name="Set point", exact=True)
    _wait_value(page, "r", lambda v: abs(v) < 0.1)
    time.sleep(1.0)  # the last throttled drag message has landed and the needle follows r again
    r_drag = _last(page, "r")
    assert abs(r_drag) < 0.1
    assert float(needle.get_attribute("aria-valuenow")) == pytest.approx(r_drag, abs=1e-9)

    # ... and move it from the keyboard.
    needle.focus()
    needle.press("ArrowUp")
    # One arrow press moves 1/100 of the gauge's span (the declared range of omega, widened to
    # the next 1-2-5 value when the speed has left it).
    lo, hi = (float(needle.get_attribute(a)) for a in ("aria-valuemin", "aria-valuemax"))
    assert lo <= -2 and hi >= 2
    step = (hi - lo) / 100
    _wait_value(page, "r", lambda v: abs(v - (r_drag + step)) < 1e-6)

    # Export: a CSV with the declared columns, the set point and the error.
    with page.expect_download() as info:
        button(page, "Export").click()
    path = tmp_path / "run.csv"
    info.value.save_as(path)
    text = path.read_text(encoding="utf-8")
    body = [line for line in text.splitlines() if not line.startswith("#")]
    assert body[0].startswith("t,")
    header = body[0].split(",")
    for col in ("omega", "theta", "V", "TL", "r", "e"):
        assert col in header
    # An empty cell is a value that did not exist then: r and e while the loop was open.
    rows = csv.reader(io.StringIO("\n".join(body[1:])))
    data = np.array([[float(x) if x else np.nan for x in row] for row in rows])
    assert data.shape[0] > 100
    c = {name: data[:, j] for j, name in enumerate(header)}
    for name in ("t", "omega", "theta", "i", "V", "TL"):
        assert np.isfinite(c[name]).all(), name
    auto = np.isfinite(c["r"])
    assert auto.any() and not auto.all(), "r is recorded in Auto only"
    np.testing.assert_allclose(c["e"][auto], (c["r"] - c["omega"])[auto], atol=1e-9)

    # The response to the typed set point with Kc = 1, tau_i = 1, against python-control.
    ks = int(np.argmax(c["r"] == 1.0))
    ts = c["t"][ks]
    win = (c["t"] >= ts) & (c["t"] <= ts + 1.5)
    G = control.tf([0.01], [0.005, 0.06, 0.1001])
    C = control.tf([1.0, 1.0], [1.0, 0.0])  # Kc (1 + 1/(tau_i s))
    tt = c["t"][win] - ts
    _, e_ref = control.forced_response(control.feedback(1, C * G), tt, np.ones_like(tt))
    dt_rec = float(np.median(np.diff(c["t"])))
    # The step lands somewhere in the recording interval before ts: allow one interval's slope.
    np.testing.assert_allclose(c["e"][win], e_ref, atol=0.01 + 2 * dt_rec)
    assert not rec.errors, rec.errors


def test_bad_input_is_reported_and_the_run_goes_on(lab_page):
    page, _ = lab_page
    button(page, "Run").click()
    page.wait_for_function("() => (window.VCL.app.chart.data.t || []).length > 5")
    type_value(page, "J", "5000")  # declared range 1e-4 ... 1
    err = page.locator("#p-plant-J-error")
    err.wait_for(state="visible")
    assert "out of range" in err.inner_text()
    assert "out of range" in page.locator("#status-message").inner_text()
    n = _rows(page)
    time.sleep(0.5)
    assert _rows(page) > n, "the run stopped after a bad input"
    assert page.evaluate("() => window.VCL.app.state.plant_params.J") == 0.01


# Every visible control of the open tab: its role, the text of its visible label, and a mark
# (data-a11y) to find that very element among those playwright finds by role and name.
_CONTROLS_JS = """(tab) => {
    const out = [];
    const sel = 'button, input, select, [role=slider], [role=tab], [role=switch]';
    for (const n of document.querySelectorAll(sel)) {
        if (n.closest('#chart') || n.closest('[hidden]')) continue;  // plotly's own; hidden
        if (!n.getClientRects().length) continue;                     // not rendered
        let label = '';
        const by = n.getAttribute('aria-labelledby');
        if (n.tagName === 'BUTTON') label = n.textContent.trim();
        else if (n.labels && n.labels.length) label = n.labels[0].textContent.trim();
        else if (by) label = by.split(' ')  // a table's cell: its column and row headers
            .map((i) => document.getElementById(i).textContent.trim()).join(' ');
        let role = n.getAttribute('role');
        const kinds = {number: 'spinbutton', range: 'slider', checkbox: 'checkbox',
                       text: 'textbox'};
        if (!role) role = n.tagName === 'BUTTON' ? 'button'
            : n.tagName === 'SELECT' ? 'combobox' : kinds[n.type];
        const mark = tab + '-' + out.length;
        n.dataset.a11y = mark;
        out.push({id: n.id, mark, role, label});
    }
    return out;
}"""

TABS = ("Information", "Plant", "Controller", "Analysis", "Simulation")


def test_every_control_on_every_tab_is_named_by_its_label(lab_page):
    page, _ = lab_page
    button(page, "Auto").click()  # the set-point needle appears
    page.wait_for_function("() => window.VCL.app.state.mode === 'auto'")
    page.wait_for_function("() => document.querySelectorAll('#analysis-poles tbody tr').length",
                           timeout=20000)
    names: dict[str, set[str]] = {}
    for tab in TABS:
        page.get_by_role("tab", name=tab, exact=True).click()
        page.wait_for_function("(t) => !document.getElementById('panel-' + t).hidden",
                               arg={"Information": "info"}.get(tab, tab.lower()))
        controls = page.evaluate(_CONTROLS_JS, tab)
        names[tab] = set()
        for c in controls:
            assert c["label"], f"{tab} tab: control without a visible label: {c}"
            found = page.get_by_role(c["role"], name=c["label"], exact=True)
            marks = found.evaluate_all("els => els.map(e => e.dataset.a11y)")
            assert c["mark"] in marks, f"{tab} tab: {c['role']} {c['id']!r} is not named " \
                                       f"{c['label']!r}"
            names[tab].add(c["label"])
    common = {"Manual", "Auto", "Kc", "tau_i", "tau_d", "I", "D", "J", "Controller", "PV",
              "Bias", "Set point"} | set(TABS)
    for tab in TABS:
        assert common <= names[tab], (tab, common - names[tab])
    assert {"Run", "Clear Chart", "Export", "Export ASCII", "Speed", "Target", "Kind", "Amplitude",
            "Period", "Duty", "t min", "t max", "Look back"} <= names["Simulation"]
    graph = {"Reset axes", "Download PNG", "Download SVG", "Re min", "Im max"}
    assert graph <= names["Analysis"] and {"t min", "ω max", "phase min"} <= names["Analysis"]
    assert graph <= names["Controller"]


def test_each_analysis_graph_groups_its_controls_under_its_title(lab_page):
    page, _ = lab_page
    page.get_by_role("tab", name="Analysis", exact=True).click()
    page.wait_for_function("() => document.querySelectorAll('#analysis-poles tbody tr').length",
                           timeout=20000)
    titles = page.locator("#analysis-root .graph-title").all_inner_texts()
    assert set(titles) == {"Unit-step response", "Pole-zero map", "Bode plot", "Nyquist plot",
                           "Nichols plot", "Root locus"}
    for title in titles:
        group = page.get_by_role("group", name=title, exact=True)
        assert group.count() == 1, title
        for label in ("Reset axes", "Download PNG", "Download SVG"):
            assert group.get_by_role("button", name=label, exact=True).count() == 1, (title, label)
        # the typed limits too: two per axis, named as shown
        assert group.get_by_role("spinbutton").count() >= 4, title
    step = page.get_by_role("group", name="Unit-step response", exact=True)
    assert step.get_by_role("spinbutton", name="t max", exact=True).count() == 1
    page.get_by_role("tab", name="Controller", exact=True).click()
    own = page.get_by_role("group", name="Controller pole-zero map", exact=True)
    assert own.get_by_role("button", name="Reset axes", exact=True).is_visible()


def test_keyboard_tab_to_run_and_enter(lab_page):
    page, _ = lab_page
    page.locator("body").focus()
    for _ in range(200):
        page.keyboard.press("Tab")
        if page.evaluate("() => document.activeElement.id") == "run-button":
            break
    else:
        pytest.fail("Tab never reached Run")
    page.keyboard.press("Enter")
    page.wait_for_function("() => window.VCL.app.state.running === true")
    assert button(page, "Stop").is_visible()
    # The tabs move with the arrow keys.
    page.get_by_role("tab", name="Simulation").focus()
    page.keyboard.press("ArrowLeft")
    assert page.get_by_role("tab", name="Analysis").get_attribute("aria-selected") == "true"
    assert page.locator("#analysis-root").is_visible()
    page.keyboard.press("Home")
    assert page.get_by_role("tab", name="Information").get_attribute("aria-selected") == "true"
    assert page.locator("#panel-info .experiment").count() >= 3


PLUGINS = __import__("pathlib").Path(__file__).resolve().parent.parent / "plugins"


@pytest.mark.parametrize("live_server", [{"plugins": [PLUGINS / "good"]}], indirect=True)
def test_a_plant_without_animation_gets_bar_gauges(lab_page):
    page, rec = lab_page
    page.get_by_role("combobox", name="Plant", exact=True).select_option("first_order")
    page.wait_for_function("() => window.VCL.app.state.plant === 'first_order'")
    page.wait_for_selector("#animation-root.gauges .gauge")
    assert {"y", "u"} <= set(page.locator(".gauge-label").all_inner_texts())
    # Each bar in its variable's declared colour (first_order: y #1f77b4, u #d62728).
    colours = page.evaluate("""() => Object.fromEntries([...document.querySelectorAll('.gauge')]
        .map(g => [g.querySelector('.gauge-label').textContent,
                   getComputedStyle(g.querySelector('.gauge-fill')).backgroundColor]))""")
    assert colours["y"] == "rgb(31, 119, 180)" and colours["u"] == "rgb(214, 39, 40)"
    # The form follows the new plant's declarations.
    assert page.locator("#plant-params [data-param]").count() > 0
    assert not page.locator("#p-plant-J").count()

    button(page, "Run").click()
    button(page, "Auto").click()
    marker = page.get_by_role("slider", name="Set point", exact=True)
    marker.focus()
    for _ in range(5):
        marker.press("ArrowUp")  # 1/100 of the declared range (0, 1) per press
    _wait_value(page, "r", lambda v: abs(v - 0.05) < 1e-9)
    # With integral action the loop settles on the new set point.
    _wait_value(page, "e", lambda v: abs(v) < 0.01 and _last(page, "r") == 0.05, timeout=15)
    page.screenshot(path="/tmp/vcl_e2e_gauges.png")
    assert not rec.errors, rec.errors


@pytest.mark.parametrize("live_server", [{"args": ["--lock", "mode=manual",
                                                   "--lock", "controller_params=true"]}],
                         indirect=True)
def test_instructor_locks_disable_the_controls_with_a_note(lab_page):
    page, _ = lab_page
    assert button(page, "Auto").is_disabled()
    note = page.locator("#mode-lock")
    assert note.is_visible() and "Manual" in note.inner_text()
    assert spin(page, "Kc").is_disabled()
    assert not spin(page, "J").is_disabled()  # the plant parameters stay free
    assert page.locator('[data-param="Kc"]').get_attribute("title").startswith("Locked")


def test_a_tab_replaced_by_another_stays_down_until_take_over(lab_page, live_server, lab):
    page, _ = lab_page
    sockets: list = []
    page.on("websocket", lambda ws: sockets.append(ws))
    session = page.evaluate("() => window.VCL.app.session()")
    other = lab(live_server, session)  # the same session opened elsewhere (a duplicated tab)
    assert other.welcome["resumed"] is True
    banner = page.locator("#replaced-banner")
    banner.wait_for(state="visible", timeout=10000)
    assert "another tab" in page.locator("#replaced-text").inner_text()
    assert "another tab" in page.locator("#status-conn").inner_text()
    # No reconnection: the first retry would come after 300 ms, later ones within 5 s.
    time.sleep(2.0)
    assert sockets == [], "the replaced tab reconnected by itself"
    assert other.collect(0.5) is not None and not any(
        m.get("reason") == "replaced" for m in other.messages), "the other tab lost the session"
    # The controls underneath cannot act on a session that is not this tab's.
    assert page.evaluate("() => document.querySelector('main').inert") is True

    take = button(page, "Take over here")
    take.focus()
    page.keyboard.press("Enter")
    banner.wait_for(state="hidden", timeout=10000)
    page.wait_for_function("() => document.querySelector('#status-conn').dataset.state === "
                           "'connected'")
    assert len(sockets) == 1
    # The session came back here (the same id) and the other connection was told and closed.
    notice = other.wait("notice", where=lambda m: m.get("reason") == "replaced")
    assert "another tab" in notice["message"]
    assert page.evaluate("() => window.VCL.app.session()") == session
    button(page, "Run").click()
    page.wait_for_function("() => window.VCL.app.state.running === true")


E2E_PLUGINS = __import__("pathlib").Path(__file__).resolve().parent / "plugins"


@pytest.mark.parametrize("live_server", [{"plugins": [E2E_PLUGINS]}], indirect=True)
def test_an_error_is_shown_at_the_parameter_of_its_target(lab_page):
    """gain_kc's Kc (range -1 ... 1) and the PID's Kc (-1e4 ... 1e4) share a name."""
    page, _ = lab_page
    page.get_by_role("combobox", name="Plant", exact=True).select_option("gain_kc")
    page.wait_for_function("() => window.VCL.app.state.plant === 'gain_kc'")
    page.locator("#p-plant-Kc").wait_for()
    plant_err, ctrl_err = page.locator("#p-plant-Kc-error"), page.locator("#p-controller-Kc-error")

    page.locator("#p-controller-Kc").fill("20000")  # out of the PID's range only
    page.locator("#p-controller-Kc").press("Enter")
    ctrl_err.wait_for(state="visible")
    assert "out of range" in ctrl_err.inner_text()
    assert plant_err.inner_text() == "", "a controller error was shown at the plant's Kc"
    assert page.locator("#p-controller-Kc").get_attribute("aria-invalid") == "true"
    assert page.locator("#p-plant-Kc").get_attribute("aria-invalid") is None

    page.locator("#p-plant-Kc").fill("5")  # out of the plant's range, inside the PID's
    page.locator("#p-plant-Kc").press("Enter")
    plant_err.wait_for(state="visible")
    assert "out of range" in plant_err.inner_text()
    state = page.evaluate("() => window.VCL.app.state")
    assert state["plant_params"]["Kc"] == 0.5 and state["controller_params"]["Kc"] == 1.0


# The two tanks' defaults (plants/two_tanks.py): h' = A h + B q.
TANKS_A = np.array([[-3.0, 2.0], [4.0, -5.0]])
TANKS_B = np.diag([1.0, 2.0])


def test_two_tanks_both_loops_in_auto_draw_two_setpoint_traces(lab_page):
    page, rec = lab_page
    page.get_by_role("combobox", name="Plant", exact=True).select_option("two_tanks")
    page.wait_for_function("() => window.VCL.app.state.plant === 'two_tanks'")
    # One pairing select and one bias per MV, each named by its visible label.
    assert page.get_by_role("combobox", name="PV for q₁", exact=True).input_value() == "h1"
    assert page.get_by_role("combobox", name="PV for q₂", exact=True).input_value() == "h2"
    type_value(page, "Bias q₂", "0.25")
    page.wait_for_function("() => window.VCL.app.state.bias.q2 === 0.25")
    assert page.evaluate("() => window.VCL.app.state.bias.q1") == 0.0

    button(page, "Auto").click()
    page.wait_for_function("() => window.VCL.app.state.mode === 'auto'")
    page.get_by_role("combobox", name="Speed", exact=True).select_option("10")
    type_value(page, "Set point h₁", "1")
    type_value(page, "Set point h₂", "0.5")
    page.wait_for_function("() => { const s = window.VCL.app.state.signals;"
                           " return s['setpoint:h1'].offset === 1 && "
                           "s['setpoint:h2'].offset === 0.5; }")
    button(page, "Run").click()
    # Two PI loops with the default tuning (Kc = 1, tau_i = 1): the closed loop, written here in
    # state space (z = [h; integrals]), is stable, so integral action takes each level to its own
    # set point.
    Kc, ti = 1.0, 1.0
    Acl = np.block([[TANKS_A - Kc * TANKS_B, Kc / ti * TANKS_B], [-np.eye(2), np.zeros((2, 2))]])
    slowest = -np.max(np.linalg.eigvals(Acl).real)
    assert slowest > 0.1
    _wait_value(page, "h1", lambda v: abs(v - 1.0) < 0.01 and abs(_last(page, "h2") - 0.5) < 0.01,
                timeout=6 / slowest / 10 + 20)  # six time constants at 10x, and margin
    assert _last(page, "r_h1") == 1.0 and _last(page, "r_h2") == 0.5
    traces = page.evaluate("""() => document.getElementById('chart').data.map(
        (t) => ({name: t.name, dash: t.line && t.line.dash, color: t.line && t.line.color,
                 last: t.y[t.y.length - 1]}))""")
    setpoints = {t["name"]: t for t in traces if "set point" in t["name"]}
    assert set(setpoints) == {"r (h₁ set point)", "r (h₂ set point)"}, traces
    assert setpoints["r (h₁ set point)"]["last"] == 1.0
    assert setpoints["r (h₂ set point)"]["last"] == 0.5
    assert all(t["dash"] == "dash" for t in setpoints.values())
    # Each set point in its PV's declared colour (h1 #1f77b4, h2 #17becf).
    assert setpoints["r (h₁ set point)"]["color"] == "#1f77b4"
    assert setpoints["r (h₂ set point)"]["color"] == "#17becf"
    # The animation's set-point handles: named by their label alone, the value announced apart.
    for label, value in (("Set point h₁", 1.0), ("Set point h₂", 0.5)):
        handle = page.get_by_role("slider", name=label, exact=True)
        assert float(handle.get_attribute("aria-valuenow")) == pytest.approx(value)
    page.screenshot(path="/tmp/vcl_e2e_two_tanks.png")
    # The Analysis tab shows one loop at a time, chosen by its labels; poles stay the whole loop's.
    page.get_by_role("tab", name="Analysis", exact=True).click()
    shown = page.get_by_role("combobox", name="Loop shown", exact=True)
    shown.wait_for()
    options = shown.locator("option").all_inner_texts()
    assert options == ["q₁ → h₁", "q₂ → h₂"], options
    shown.select_option("h2")
    page.wait_for_function("() => document.querySelector('#analysis-root')"
                           ".textContent.includes('From the set point of h₂ to h₂')")
    assert not rec.errors, rec.errors


def test_pi2_tune_from_fopdt_from_the_page_sets_the_table_3_1_gains(lab_page):
    page, rec = lab_page
    page.get_by_role("combobox", name="Plant", exact=True).select_option("fopdt")
    page.wait_for_function("() => window.VCL.app.state.plant === 'fopdt'")
    page.get_by_role("combobox", name="Controller", exact=True).select_option("pi2")
    page.wait_for_function("() => window.VCL.app.state.controller === 'pi2'")
    type_value(page, "tau", "20")  # theta / tau = 2.5 / 20 = 0.125, not the default plant's
    page.wait_for_function("() => window.VCL.app.state.plant_params.tau === 20")
    before = page.evaluate("() => window.VCL.app.state.controller_params")
    assert before["scheme"] == 3

    tune = button(page, "Tune from FOPDT")
    tune.focus()
    page.keyboard.press("Enter")
    page.wait_for_function("(kc) => window.VCL.app.state.controller_params.Kc !== kc",
                           arg=before["Kc"], timeout=30000)
    after = page.evaluate("() => window.VCL.app.state.controller_params")
    # Seed Table 3-1, scheme 3 (theta/tau <= 1): K Kc = 1.0760 (theta/tau)^-0.7868,
    # tau / tau_i = 0.4317 (theta/tau)^-0.6820; K = 1.
    r = 2.5 / 20
    assert after["Kc"] == pytest.approx(1.0760 * r ** -0.7868, rel=1e-4)
    assert after["tau_i1"] == pytest.approx(20 / (0.4317 * r ** -0.6820), rel=1e-4)
    assert after["tau_i2"] == pytest.approx(after["tau_i1"])
    # The page shows them, the progress bar is full, the text says they were applied.
    assert float(spin(page, "Kc").input_value()) == pytest.approx(after["Kc"], rel=1e-5)
    page.wait_for_function("() => document.getElementById('action-progress').value === 1")
    text = page.locator("#action-text").inner_text()
    assert "θ/τ = 0.125" in text and "Applied to the running controller." in text, text
    assert ".;" not in text and ". ." not in text
    assert tune.is_enabled() and button(page, "Optimise ITAE").is_enabled()
    assert not rec.errors, rec.errors
