"""What an instructor found trying the page (issue 2 front end): each fix driven in the real page.

Levels are checked against the plants' models (python-control's DC gain of the two tanks), not
against the page's own earlier output.
"""

from __future__ import annotations

import time

import control
import numpy as np
import pytest

from tests.e2e._page import button, spin, type_value

pytestmark = pytest.mark.e2e


def _state(page, expr: str):
    return page.evaluate(f"() => window.VCL.app.state.{expr}")


def _status(page) -> str:
    return page.locator("#status-message").inner_text()


def test_a_range_older_than_the_page_holds_is_fetched_and_drawn(lab_page):
    page, rec = lab_page
    page.evaluate("() => { window.VCL.app.chart.maxRows = 300; }")  # the page forgets quickly
    page.get_by_role("combobox", name="Speed", exact=True).select_option("10")
    button(page, "Run").click()
    page.wait_for_function("() => window.VCL.app.chart.firstT() > 6", timeout=30000)
    button(page, "Stop").click()
    type_value(page, "t min", "0")
    type_value(page, "t max", "5")  # ends before now: Follow goes off, and the page says so
    assert not page.get_by_role("switch", name="Follow", exact=True).is_checked()
    assert "Follow is off" in _status(page)
    page.wait_for_function("() => { const v = window.VCL.app.chart.view;"
                           " return v && v.data.t.length > 10 && v.data.t[0] < 0.05; }")
    # The chart draws those rows on the typed axis, and the look-back label says which range.
    page.wait_for_function("() => { const c = document.getElementById('chart');"
                           " return c.data && c.data[0].x[0] < 0.05 &&"
                           " Math.abs(c.layout.xaxis.range[1] - 5) < 1e-9; }")
    assert page.locator("#lookback-value").inner_text() == "0 – 5 s"
    page.get_by_role("switch", name="Follow", exact=True).check()
    assert page.locator("#lookback-value").inner_text() == "live"
    assert page.evaluate("() => window.VCL.app.chart.view") is None
    assert not rec.errors, rec.errors


def test_a_generator_error_marks_its_field_and_clears_when_fixed(lab_page):
    page, rec = lab_page
    page.get_by_role("combobox", name="Kind", exact=True).select_option("square")
    page.wait_for_function("() => window.VCL.app.state.signals['mv:V'].kind === 'square'")
    type_value(page, "Period", "0")
    period = spin(page, "Period")
    assert period.get_attribute("aria-invalid") == "true"
    assert "period: must be positive" in page.locator("#gen-period-error").inner_text()
    assert "period" in _status(page)
    type_value(page, "Amplitude", "2")  # not sent while the period is wrong
    time.sleep(0.3)
    assert _state(page, "signals['mv:V'].amplitude") == 0
    assert period.input_value() == "0"  # the user's text stays until they fix it
    type_value(page, "Period", "4")  # now the whole generator is valid: both edits go out
    page.wait_for_function("() => { const s = window.VCL.app.state.signals['mv:V'];"
                           " return s.period === 4 && s.amplitude === 2; }")
    assert period.get_attribute("aria-invalid") is None
    assert page.locator("#gen-period-error").inner_text() == ""
    assert "period" not in _status(page)
    assert not rec.errors, rec.errors


def test_now_sets_the_start_to_the_simulated_time(lab_page):
    page, rec = lab_page
    button(page, "Run").click()
    page.wait_for_function("() => (window.VCL.app.animation.values.t ?? 0) > 1.5")
    page.get_by_role("combobox", name="Kind", exact=True).select_option("ramp")
    button(page, "now").click()
    # Choosing the kind already starts the ramp now (a late shape starts now); "now" sends the
    # later instant: wait until the state holds what the box shows, not for the first answer.
    page.wait_for_function(
        "() => { const s = window.VCL.app.state.signals['mv:V'].start;"
        " return s > 1.5 && Math.abs(s - Number(document.getElementById('gen-start').value))"
        " < 1e-3; }")
    start = _state(page, "signals['mv:V'].start")
    assert float(spin(page, "Start").input_value()) == pytest.approx(start, abs=1e-3)
    assert "absolute simulated" in page.locator("#gen-hint").inner_text()
    assert not rec.errors, rec.errors


def test_a_refused_value_and_a_fixed_range_leave_no_stale_error(lab_page):
    page, rec = lab_page
    type_value(page, "J", "5000")
    err = page.locator("#p-plant-J-error")
    err.wait_for(state="visible")
    assert "out of range" in err.inner_text()
    type_value(page, "Kc", "2")  # another change: its state shows J's value in force again
    page.wait_for_function("() => window.VCL.app.state.controller_params.Kc === 2")
    page.wait_for_function("() => !document.getElementById('p-plant-J-error').textContent")
    assert spin(page, "J").input_value() == "0.01"
    assert spin(page, "J").get_attribute("aria-invalid") is None
    assert "out of range" not in _status(page)

    type_value(page, "t max", "0")
    assert "t max must be greater than t min" in _status(page)
    assert spin(page, "t max").get_attribute("aria-invalid") == "true"
    type_value(page, "t max", "10")
    assert "t max must be greater" not in _status(page)
    assert spin(page, "t max").get_attribute("aria-invalid") is None
    assert not rec.errors, rec.errors


def test_silly_inputs_are_explained(lab_page):
    page, rec = lab_page
    type_value(page, "Kc", "1e400")
    text = page.locator("#p-controller-Kc-error").inner_text()
    assert "not a finite number" in text and "-10000, 10000" in text, text
    assert _state(page, "controller_params.Kc") == 1.0

    box = spin(page, "t min")
    box.click()
    page.keyboard.press("Control+A")
    page.keyboard.type("abc")
    page.keyboard.press("Enter")
    assert box.input_value() == "0"
    assert "t min: not a number; kept 0" in _status(page)

    type_value(page, "t max", "1e12")
    assert "limited to 0 … 1e+6 s" in _status(page)
    assert float(spin(page, "t max").input_value()) == 1e6
    type_value(page, "t max", "10")

    # Follow stays on while the range still ends at "now"; it goes off, with a notice, when not.
    button(page, "Run").click()
    page.wait_for_function("() => (window.VCL.app.animation.values.t ?? 0) > 3")
    follow = page.get_by_role("switch", name="Follow", exact=True)
    type_value(page, "t min", "1")
    assert follow.is_checked()
    type_value(page, "t max", "2")
    assert not follow.is_checked()
    assert "Follow is off" in _status(page)
    assert not rec.errors, rec.errors


def test_number_boxes_hold_ten_characters(lab_page):
    page, _ = lab_page
    page.get_by_role("combobox", name="Controller", exact=True).select_option("pi2")
    page.wait_for_function("() => window.VCL.app.state.controller === 'pi2'")
    short = page.evaluate("""() => {
        const ctx = document.createElement('canvas').getContext('2d');
        const out = [];
        for (const n of document.querySelectorAll('input[type=number]')) {
            if (!n.getClientRects().length) continue;
            const cs = getComputedStyle(n);
            ctx.font = cs.font;
            const need = ctx.measureText('-1.2345e-5').width;
            const room = n.clientWidth - parseFloat(cs.paddingLeft) - parseFloat(cs.paddingRight);
            if (room < need) out.push([n.id, room, need]);
        }
        return out;
    }""")
    assert not short, short


def test_bias_hint_says_what_the_bias_is_in_each_mode(lab_page):
    page, _ = lab_page
    hint = page.locator("#bias-V-hint")
    assert "in Manual: the MV itself" in hint.inner_text()
    assert spin(page, "Bias").get_attribute("aria-describedby") == "bias-V-hint"
    button(page, "Auto").click()
    page.wait_for_function("() => window.VCL.app.state.mode === 'auto'")
    assert "in Auto: the controller's output offset" in hint.inner_text()
    label = page.locator("label[for=bias-V]")
    assert label.evaluate("n => getComputedStyle(n).color") == "rgb(29, 39, 51)"  # ink, not MV


def test_pi2_shows_only_the_parameters_of_its_scheme(lab_page):
    page, rec = lab_page
    page.get_by_role("combobox", name="Controller", exact=True).select_option("pi2")
    page.wait_for_function("() => window.VCL.app.state.controller === 'pi2'")
    params = page.evaluate("() => window.VCL.app.catalog.controllers"
                           ".find(c => c.name === 'pi2').parameters")
    conds = {p["name"]: p.get("shown_when") or {} for p in params}

    def shown():
        return {n for n in conds if page.locator(f"#p-controller-{n}").is_visible()}

    seen = {}
    for scheme in (1, 2, 3, 4):
        # The scheme is a named choice (a menu), not a number.
        page.get_by_role("combobox", name="scheme", exact=True).select_option(str(scheme))
        page.wait_for_function(f"() => window.VCL.app.state.controller_params.scheme === {scheme}")
        want = {n for n, c in conds.items() if all(scheme in v for v in c.values())}
        seen[scheme] = shown()
        assert seen[scheme] == want, (scheme, seen[scheme], want)
    # Seed chapter 3: scheme 1 is Kc, Ki1, Ki2; scheme 3 is Kc and tau_i1.
    assert {"Ki1", "Ki2"} <= seen[1] and "tau_i1" not in seen[1]
    assert "tau_i1" in seen[3] and not {"Ki1", "Ki2", "tau_i2"} & seen[3]
    assert not rec.errors, rec.errors


def _fraction(page, selector: str) -> float:
    return float(page.locator(selector).get_attribute("data-fraction"))


def test_fopdt_tank_is_empty_at_zero_and_follows_the_declared_range(lab_page):
    page, rec = lab_page
    page.get_by_role("combobox", name="Plant", exact=True).select_option("fopdt")
    page.wait_for_function("() => window.VCL.app.state.plant === 'fopdt'")
    page.get_by_role("combobox", name="Speed", exact=True).select_option("10")
    button(page, "Run").click()
    page.wait_for_function("() => (window.VCL.app.animation.values.t ?? 0) > 0.5")
    assert _fraction(page, "#animation-root rect[data-fraction]") == 0.0  # y = 0: empty
    type_value(page, "Bias", "1")
    hi = page.evaluate("() => window.VCL.app.catalog.plants.find(p => p.name === 'fopdt')"
                       ".outputs[0].range[1]")
    page.wait_for_function("() => window.VCL.app.animation.values.y > 0.5", timeout=30000)
    button(page, "Stop").click()
    time.sleep(0.3)
    y = page.evaluate("() => window.VCL.app.animation.values.y")
    assert _fraction(page, "#animation-root rect[data-fraction]") == pytest.approx(y / hi, abs=1e-3)
    assert not rec.errors, rec.errors


def test_two_tanks_are_empty_at_zero_and_fill_to_the_model_gain(lab_page):
    page, rec = lab_page
    page.get_by_role("combobox", name="Plant", exact=True).select_option("two_tanks")
    page.wait_for_function("() => window.VCL.app.state.plant === 'two_tanks'")
    page.get_by_role("combobox", name="Speed", exact=True).select_option("10")
    button(page, "Run").click()
    page.wait_for_function("() => (window.VCL.app.animation.values.t ?? 0) > 0.5")
    waters = page.locator("#animation-root rect[data-fraction]")
    assert [float(w.get_attribute("data-fraction")) for w in waters.all()] == [0.0, 0.0]
    type_value(page, "Bias q₁", "1")
    p = _state(page, "plant_params")
    sys = control.ss([[p["a11"], p["a12"]], [p["a21"], p["a22"]]],
                     [[p["b1"]], [0.0]], np.eye(2), np.zeros((2, 1)))
    h_ss = np.asarray(control.dcgain(sys)).ravel()  # (5/7, 4/7) for the defaults
    page.wait_for_function("(h) => Math.abs(window.VCL.app.animation.values.h1 - h) < 1e-3",
                           arg=float(h_ss[0]), timeout=30000)
    button(page, "Stop").click()
    time.sleep(0.3)
    top = page.evaluate("() => window.VCL.app.catalog.plants.find(p => p.name === 'two_tanks')"
                        ".outputs.map(v => v.range[1])")
    got = [float(w.get_attribute("data-fraction")) for w in waters.all()]
    assert got == pytest.approx([h_ss[0] / top[0], h_ss[1] / top[1]], abs=2e-3)
    page.screenshot(path="/tmp/vcl_e2e_two_tanks_levels.png")
    assert not rec.errors, rec.errors


@pytest.mark.parametrize("live_server", [{"args": ["--lock", "mode=manual",
                                                   "--lock", "plant_params=true"]}],
                         indirect=True)
def test_instructor_locks_are_announced_in_the_header(lab_page):
    page, _ = lab_page
    notice = page.locator("#lock-notice")
    assert notice.is_visible()
    assert notice.inner_text() == "Instructor locks: Manual only, plant parameters fixed"
    page.screenshot(path="/tmp/vcl_e2e_lock_notice.png")
