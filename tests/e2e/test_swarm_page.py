"""The swarm in the real page (issue 9): pick the plant and the flocking law, close the loop,
run, and see the robots drawn in the arena where the server puts them."""

from __future__ import annotations

import numpy as np
import pytest

from tests.e2e._page import button, state, wait_until

pytestmark = pytest.mark.e2e


ROBOTS_JS = (
    "() => [...document.querySelectorAll('svg.swarm g.robot')].map(g => ({"
    " i: +g.dataset.robot, shown: g.getAttribute('display') !== 'none',"
    " m: g.transform.baseVal.consolidate()?.matrix }))"
    ".map(r => ({i: r.i, shown: r.shown, x: r.m && r.m.e, y: r.m && r.m.f,"
    " a: r.m && Math.atan2(r.m.b, r.m.a)}))")


def _swarm_under_flocking(page) -> None:
    """Pick the swarm and the flocking law from the page's menus, and wait until both are built."""
    page.get_by_role("combobox", name="Plant", exact=True).select_option("swarm")
    page.wait_for_function("() => window.VCL.app.state.plant === 'swarm'")
    page.get_by_role("combobox", name="Controller", exact=True).select_option("flocking")
    page.wait_for_function("() => window.VCL.app.state.controller === 'flocking'"
                           " && !window.VCL.app.state.preparing", timeout=60000)


def _robots(page) -> list[dict]:
    return page.evaluate(ROBOTS_JS)


def test_the_swarm_is_drawn_and_follows_the_server(lab_page):
    page, rec = lab_page
    _swarm_under_flocking(page)
    page.wait_for_selector("svg.swarm g.robot", state="attached", timeout=20000)
    assert page.evaluate("() => document.querySelector('svg.swarm').dataset.robots") == "3"
    button(page, "Auto").click()
    button(page, "Run").click()
    # Under load a session may run below real time: wait for simulated, not wall, time.
    page.wait_for_function("() => (window.VCL.app.animation.values.t ?? 0) > 1", timeout=120000)
    button(page, "Stop").click()
    page.wait_for_function("() => !window.VCL.app.state.running")
    # The drawing agrees with the server's latest poses, headings included.
    wait_until(lambda: page.evaluate("() => !!document.querySelector('svg.swarm .virtual-leader')"),
               what="the virtual leader is drawn in Auto")
    wait_until(lambda: (r := _robots(page)) and all(b["shown"] for b in r), what="robots drawn")
    # The values and the drawing read in one go (a late frame may still arrive after Stop).
    values, robots, occupied = page.evaluate(
        "() => [Object.assign({}, window.VCL.app.animation.values), (" + ROBOTS_JS + ")(),"
        " [...document.querySelectorAll('svg.swarm .zone-R')]"
        ".map(z => z.dataset.occupied === 'true')]")
    # Pixels per metre and the arena's origin from robots 1 and 2; robot 3 must then fall
    # where its pose puts it (x to the right, y up), heading included.
    (a, b) = robots[0], robots[1]
    s = (a["x"] - b["x"]) / (values["x1_1"] - values["x1_2"])
    assert s > 50
    ox, oy = a["x"] - s * values["x1_1"], a["y"] + s * values["x2_1"]
    for r in robots:
        i = r["i"]
        assert r["x"] == pytest.approx(ox + s * values[f"x1_{i}"], abs=1.0)
        assert r["y"] == pytest.approx(oy - s * values[f"x2_{i}"], abs=1.0)
        d = (-r["a"] - values[f"x3_{i}"] + 3.14159) % 6.28318 - 3.14159  # SVG's y runs down
        assert abs(d) < 0.01
    # The R zones are tinted exactly for the robots with another within R.
    R = state(page, "controller_params.R")
    pos = [(values[f"x1_{i}"], values[f"x2_{i}"]) for i in (1, 2, 3)]
    near = [any(((p[0] - q[0]) ** 2 + (p[1] - q[1]) ** 2) ** 0.5 < R
                for q in pos if q is not p) for p in pos]
    assert occupied == near
    readout = page.get_by_role("status").filter(has_text="closest").inner_text()
    assert "closest" in readout and "formation error" in readout
    assert state(page, "mode") == "auto"
    assert not [e for e in rec.errors if "favicon" not in e], rec.errors


def test_a_malfunction_from_the_form_and_a_dragged_robot(lab_page):
    page, rec = lab_page
    _swarm_under_flocking(page)
    button(page, "Auto").click()
    button(page, "Run").click()
    page.wait_for_function("() => (window.VCL.app.animation.values.t ?? 0) > 0.5",
                           timeout=120000)
    # The form: robot 2 stops for 3 s from now.
    page.get_by_role("spinbutton", name="Robot", exact=True).fill("2")
    page.get_by_role("combobox", name="does", exact=True).select_option("stops")
    page.get_by_role("spinbutton", name="for (s)", exact=True).fill("3")
    button(page, "Start now").click()
    page.wait_for_function("() => window.VCL.app.state.plant_params.fault_robot === 2")
    p = state(page, "plant_params")
    assert p["fault_kind"] == 0 and p["fault_for"] == 3 and p["fault_start"] > 0.5
    wait_until(lambda: page.evaluate(
        "() => document.querySelector('svg.swarm g.robot[data-robot=\"2\"]').dataset.fault")
        == "true", timeout=30, what="robot 2 drawn as malfunctioning")
    # Dragging robot 3 onto a point of the arena carries it there (stopped first: a robot
    # moving at 2 m/s leaves the spot the mouse was sent to).
    button(page, "Stop").click()
    page.wait_for_function("() => !window.VCL.app.state.running")
    # The robot's disc, not its group: the group's box holds the nose too, and the middle of
    # that box misses both when the robot heads diagonally.
    box = page.locator('svg.swarm g.robot[data-robot="3"] circle').bounding_box()
    target = page.evaluate("""() => { const el = document.querySelector('svg.swarm');
        const m = el.getScreenCTM(); const s = 640 / 6;  // px per metre of the 6 m arena
        const p = new DOMPoint(14 + 1.0 * s, 14 + (4 - 3.0) * s).matrixTransform(m);
        return [p.x, p.y]; }""")  # the point (1, 3) m
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    page.mouse.move(*target, steps=5)
    page.mouse.up()
    page.wait_for_function("() => window.VCL.app.state.plant_params.fault_robot === 3")
    p = state(page, "plant_params")
    assert p["fault_kind"] == 3
    assert p["fx"] == pytest.approx(1.0, abs=0.02) and p["fy"] == pytest.approx(3.0, abs=0.02)
    assert not [e for e in rec.errors if "favicon" not in e], rec.errors


def test_a_path_drawn_on_the_arena_becomes_the_leaders_path(lab_page):
    page, rec = lab_page
    _swarm_under_flocking(page)
    page.wait_for_selector("svg.swarm", timeout=20000)
    to_px = """([x, y]) => { const el = document.querySelector('svg.swarm');
        const s = 640 / 6; const p = new DOMPoint(14 + x * s, 14 + (4 - y) * s)
        .matrixTransform(el.getScreenCTM()); return [p.x, p.y]; }"""
    # A square of side 2 m with its corner at (1, 1), drawn counter-clockwise.
    corners = [(1, 1), (3, 1), (3, 3), (1, 3), (1, 1.05)]
    button(page, "Draw path").click()
    assert button(page, "Draw path").get_attribute("aria-pressed") == "true"
    page.mouse.move(*page.evaluate(to_px, corners[0]))
    page.mouse.down()
    for c in corners[1:]:
        page.mouse.move(*page.evaluate(to_px, c), steps=8)
    page.mouse.up()
    page.wait_for_function("() => window.VCL.app.state.controller_params.path === 3")
    p = state(page, "controller_params")
    pts = [(p[f"wx_{j}"], p[f"wy_{j}"]) for j in range(1, 14)]
    # Every waypoint lies on the square's outline, the first at its start, spread along it.
    for x, y in pts:
        on_edge = min(abs(x - 1), abs(x - 3), abs(y - 1), abs(y - 3))
        assert on_edge < 0.03 and 0.97 < x < 3.03 and 0.97 < y < 3.03, (x, y)
    assert pts[0] == pytest.approx((1, 1), abs=0.03)
    assert pts[3] == pytest.approx((1 + 8 * 3 / 13, 1), abs=0.05)  # 3/13 of the 8 m outline
    assert button(page, "Draw path").get_attribute("aria-pressed") == "false"
    assert not [e for e in rec.errors if "favicon" not in e], rec.errors


def test_the_analysis_tab_shows_the_error_dynamics_and_warns_of_a_bad_gain(lab_page):
    """The poles of s^2 - k2 s - k1 (Table 5-1's gains: (s + 10)^2), the settling time of its
    step response against scipy's root of 1 - (1 + 10 t) e^(-10 t) = 0.98, and a plain
    warning, announced, when k2 > 0 makes them unstable."""
    from scipy.optimize import brentq

    page, rec = lab_page
    _swarm_under_flocking(page)
    page.get_by_role("tab", name="Analysis", exact=True).click()
    page.wait_for_selector("#analysis-designs:not([hidden]) #analysis-design-1", timeout=60000)
    assert page.locator("#analysis-design-0-poles").inner_text().startswith("Poles: -10 (")
    ts = brentq(lambda t: 1 - (1 + 10 * t) * np.exp(-10 * t) - 0.98, 0.1, 2.0)
    verdict = page.locator("#analysis-design-0-verdict").inner_text()
    assert f"settling time {float(f'{ts:.4g}'):g} s" in verdict, verdict
    caption = page.get_by_role("figure", name="Unit-step response, Position error in x1 "
                               "(s² - k2 s - k1)")
    assert caption.get_by_role("button", name="Reset axes").count() == 1
    k2 = page.get_by_role("spinbutton", name="k2", exact=True)
    k2.fill("5")
    k2.press("Enter")
    alert = page.locator("#analysis-design-0-verdict[role=alert]")
    alert.wait_for(timeout=30000)
    text = alert.inner_text()
    assert "unstable" in text and "Re s = 2.5" in text and "make both k1 and k2 negative" in text
    # the x2 axis keeps its own gains
    assert "Stable" in page.locator("#analysis-design-1-verdict").inner_text()
    assert not [e for e in rec.errors if "favicon" not in e], rec.errors


CHARTED_JS = "() => (document.getElementById('chart').data || []).map(t => t.meta)"


def test_charted_variables_thin_the_chart_not_the_record(lab_page):
    """20 robots: the chart starts with robots 1-3's numbered variables; typed numbers and the
    family boxes choose others; a bad entry is refused in words; the record keeps every robot."""
    page, rec = lab_page
    page.get_by_role("combobox", name="Plant", exact=True).select_option("swarm")
    page.wait_for_function("() => window.VCL.app.state.plant === 'swarm'")
    n = page.locator("#p-plant-N")  # the PID's filter N has the same label
    n.fill("20")
    n.press("Enter")
    page.wait_for_function("() => window.VCL.app.state.plant_params.N === 20"
                           " && !window.VCL.app.state.preparing", timeout=120000)
    numbers = page.get_by_role("textbox", name="Numbers charted", exact=True)
    wait_until(lambda: numbers.input_value() == "1-3", what="the default choice 1-3")
    button(page, "Run").click()
    page.wait_for_function("() => (window.VCL.app.animation.values.t ?? 0) > 0.3", timeout=60000)

    def charted_numbers():
        metas = page.evaluate(CHARTED_JS)
        return {int(m.rsplit("_", 1)[1]) for m in metas if m and m.rsplit("_", 1)[-1].isdigit()}

    wait_until(lambda: charted_numbers() == {1, 2, 3}, what="robots 1-3 charted")
    numbers.fill("5, 7-8")
    numbers.press("Enter")
    wait_until(lambda: charted_numbers() == {5, 7, 8}, what="robots 5, 7, 8 charted")
    page.get_by_role("checkbox", name="x3_i", exact=True).uncheck()
    wait_until(lambda: not any((m or "").startswith("x3_") for m in page.evaluate(CHARTED_JS))
               and any((m or "").startswith("x1_") for m in page.evaluate(CHARTED_JS)),
               what="headings left out")
    numbers.fill("0-3")
    numbers.press("Enter")
    alert = page.locator("#charted-error")
    wait_until(lambda: "the numbers run from 1 to 20" in alert.inner_text(), what="the refusal")
    assert numbers.get_attribute("aria-invalid") == "true"
    assert charted_numbers() == {5, 7, 8}  # the last good choice stays
    # Everything is still recorded: the chart's own buffer holds robot 20's pose.
    cols = page.evaluate("() => window.VCL.app.chart.columns")
    assert {"x1_20", "x2_20", "x3_20"} <= set(cols)
    button(page, "Stop").click()
    assert not [e for e in rec.errors if "favicon" not in e], rec.errors


def test_the_pair_distance_plot_with_the_r_and_R_lines(lab_page):
    """Figures 5-6 to 5-8 in the arena: the distances of robots 1-3's pairs (recomputed here
    from the poses the page holds), the r and R lines at the law's live values, and the
    closest pair (the plant's d_min) on request."""
    page, rec = lab_page
    _swarm_under_flocking(page)
    button(page, "Auto").click()
    button(page, "Run").click()
    page.wait_for_function("() => (window.VCL.app.animation.values.t ?? 0) > 1", timeout=120000)
    button(page, "Stop").click()
    page.wait_for_function("() => !window.VCL.app.state.running")
    read = ("() => [Object.assign({}, window.VCL.app.animation.values),"
            " [...document.querySelectorAll('svg.swarm-distances .pair-distance')]"
            ".map(p => [p.dataset.pair, +p.dataset.d, p.getAttribute('points').split(' ').length]),"
            " [...document.querySelectorAll('svg.swarm-distances line')]"
            ".map(l => [l.getAttribute('class'), +l.dataset.value])]")
    values, pairs, lines = page.evaluate(read)
    assert [p[0] for p in pairs] == ["d12", "d13", "d23"]
    for name, d, points in pairs:
        a, b = int(name[1]), int(name[2])
        want = np.hypot(values[f"x1_{a}"] - values[f"x1_{b}"],
                        values[f"x2_{a}"] - values[f"x2_{b}"])
        assert d == pytest.approx(want, rel=1e-9)
        assert points > 10  # a second of history at a point per 50 ms
    assert dict(lines) == {"line-r": 0.3, "line-R": 0.5}
    big_r = page.get_by_role("spinbutton", name="R", exact=True)
    big_r.fill("0.6")
    big_r.press("Enter")
    wait_until(lambda: dict(page.evaluate(read)[2]).get("line-R") == 0.6, what="R moved to 0.6")
    page.get_by_role("combobox", name="Distances", exact=True).select_option(label="closest pair")
    values, pairs, _ = page.evaluate(read)
    assert [p[0] for p in pairs] == ["closest"]
    assert pairs[0][1] == pytest.approx(values["d_min"], rel=1e-12)
    label = page.locator("svg.swarm-distances").get_attribute("aria-label")
    assert "r = 0.3 m, R = 0.6 m" in label
    assert not [e for e in rec.errors if "favicon" not in e], rec.errors


TO_PX = """([x, y]) => { const el = document.querySelector('svg.swarm');
    const s = 640 / 6; const p = new DOMPoint(14 + x * s, 14 + (4 - y) * s)
    .matrixTransform(el.getScreenCTM()); return [p.x, p.y]; }"""


def _drag(page, locator, to) -> None:
    box = locator.bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    page.mouse.move(*page.evaluate(TO_PX, list(to)), steps=5)
    page.mouse.up()


def test_obstacles_and_offsets_placed_from_the_form_and_dragged(lab_page):
    """An obstacle placed from the keyboard form, then dragged: its centre becomes constant
    signals at the drop; robot 2's reference mark dragged: its offset becomes the one whose
    reference (the circle's point plus the offset turned by robot 1's heading) is the drop."""
    page, rec = lab_page
    _swarm_under_flocking(page)
    page.get_by_role("combobox", name="Obstacle", exact=True).select_option("2")
    for name, value in (("obstacle x", "4"), ("obstacle y", "1.5"), ("obstacle radius", "0.4")):
        page.get_by_role("spinbutton", name=name, exact=True).fill(value)
    place = button(page, "Place obstacle")
    place.focus()
    page.keyboard.press("Enter")

    def signal(name):
        return page.evaluate(f"() => window.VCL.app.state.signals['disturbance:{name}']")

    wait_until(lambda: (signal("o2_r") or {}).get("offset") == 0.4, what="obstacle 2 placed")
    assert signal("o2_x")["offset"] == 4 and signal("o2_y")["offset"] == 1.5
    assert signal("o2_x")["kind"] == "constant"
    button(page, "Auto").click()
    button(page, "Run").click()
    page.wait_for_function("() => (window.VCL.app.animation.values.t ?? 0) > 0.5",
                           timeout=120000)
    button(page, "Stop").click()
    page.wait_for_function("() => !window.VCL.app.state.running")
    disc = page.locator('svg.swarm circle.obstacle[data-obstacle="2"]')
    disc.wait_for(timeout=10000)
    _drag(page, disc, (5.0, 3.0))
    wait_until(lambda: abs(signal("o2_x")["offset"] - 5.0) < 0.02
               and abs(signal("o2_y")["offset"] - 3.0) < 0.02, timeout=30,
               what="obstacle 2 dragged")
    assert signal("o2_r")["offset"] == 0.4  # the drag moves it, its size stays

    v = page.evaluate("() => Object.assign({}, window.VCL.app.animation.values)")
    c = state(page, "controller_params")
    # A robot sits on its reference once in formation: "Drag offsets" makes dragging it move
    # its place in the formation instead of carrying it.
    button(page, "Drag offsets").click()
    assert button(page, "Drag offsets").get_attribute("aria-pressed") == "true"
    _drag(page, page.locator('svg.swarm g.robot[data-robot="2"] circle'), (1.5, 1.0))
    wait_until(lambda: state(page, "controller_params.d1_2") != c["d1_2"], timeout=30,
               what="robot 2's offset changed")
    got = state(page, "controller_params")
    # The reference the page drew: the circle's point at t (shifted by the centroid's set
    # points), plus the offset turned by robot 1's heading (frame 1, rotating formation).
    ph = c["omega"] * v["t"] + c["phase"]
    P = np.array([c["c1"] + c["A"] * np.cos(ph) + v.get("r_cx", 0),
                  c["c2"] + c["A"] * np.sin(ph) + v.get("r_cy", 0)])
    th = v["x3_1"]
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    ref = P + rot @ np.array([got["d1_2"], got["d2_2"]])
    assert ref == pytest.approx([1.5, 1.0], abs=0.02)
    assert state(page, "plant_params.fault_robot") == 0  # robot 2 was not carried
    assert not [e for e in rec.errors if "favicon" not in e], rec.errors


def test_on_a_phone_the_arena_comes_before_its_forms(lab_page):
    """At 390 x 844 the arena is on the first screen, its readouts under it, and the forms
    (drawing options, malfunctions, obstacles) after them, in the keyboard's order too."""
    page, rec = lab_page
    page.set_viewport_size({"width": 390, "height": 844})
    _swarm_under_flocking(page)
    page.wait_for_selector("svg.swarm g.robot", state="attached", timeout=20000)
    arena = page.locator("svg.swarm").bounding_box()
    form = page.get_by_role("button", name="Place obstacle", exact=True).bounding_box()
    readout = page.locator(".swarm-readout").bounding_box()
    assert arena and form and readout
    assert 0 <= arena["y"] and arena["y"] + arena["height"] / 2 < 844, arena
    assert arena["y"] < readout["y"] < form["y"]
    assert not rec.errors, rec.errors
