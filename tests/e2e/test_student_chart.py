"""The live chart as a student reads it (issue 11, "A chart you can read").

The real page in headless Chromium against the real server: the y-axes fit the visible window,
typed y limits per pane with a reset, e on an axis of its own, the hover and cursor readout, PNG
and SVG downloads, a default window from the plant's time scale, r and e kept through Manual and
a PV re-pairing, and a redraw whose cost depends on the window's pixels, not on the buffer.
"""

from __future__ import annotations

import time

import pytest

from tests.e2e._page import (
    button,
    chart_axis,
    chart_traces,
    run_for,
    spin,
    state,
    type_value,
    wait_until,
)

pytestmark = pytest.mark.e2e


def _trace(page, name: str) -> dict | None:
    return next((t for t in chart_traces(page) if t["name"] == name), None)


def test_the_y_axes_fit_the_visible_window_and_take_typed_limits(lab_page):
    page, rec = lab_page
    type_value(page, "Bias", "100")
    run_for(page, 2.0, speed="10")
    type_value(page, "Bias", "3")
    # The state that answers the change carries the time it applied at (an earlier state may
    # still be the page's when the box is typed in).
    page.wait_for_function("() => window.VCL.app.state.bias.V === 3")
    t_change = state(page, "t")
    # once the 10 s window holds only V = 3, the MV axis is about 3, not 0 ... 105
    page.wait_for_function("(t) => window.VCL.app.animation.values.t >= t", arg=t_change + 10.5)
    button(page, "Stop").click()
    page.wait_for_function("() => !window.VCL.app.state.running")

    def fitted():
        lo, hi = chart_axis(page, "yaxis2")["range"]
        return 2 <= lo < 3 < hi <= 4

    wait_until(fitted, what="the MV axis fits V = 3 (2 <= lo < 3 < hi <= 4)")

    # typed limits for one pane; the others stay automatic; the reset gives automatic back
    type_value(page, "MV y min", "-5")
    type_value(page, "MV y max", "5")
    wait_until(lambda: chart_axis(page, "yaxis2")["range"] == [-5, 5], what="typed MV limits")
    assert spin(page, "MV y max").get_attribute("aria-invalid") is None
    type_value(page, "MV y max", "-10")  # below the minimum: refused, said beside the box
    assert spin(page, "MV y max").get_attribute("aria-invalid") == "true"
    assert "greater" in page.locator("#y-mv-error").inner_text()
    button(page, "Auto y axes").click()
    wait_until(lambda: chart_axis(page, "yaxis2")["range"][1] <= 4, what="automatic MV axis")
    assert spin(page, "MV y max").input_value() == ""
    assert spin(page, "MV y max").get_attribute("aria-invalid") is None
    assert not rec.errors, rec.errors


def test_e_has_its_own_axis_and_r_e_survive_manual_and_a_re_pairing(lab_page):
    page, rec = lab_page
    button(page, "Auto").click()
    page.wait_for_function("() => window.VCL.app.state.mode === 'auto'")
    type_value(page, "Set point", "1")
    run_for(page, 1.0)
    e = _trace(page, "e = r − ω")
    pv = _trace(page, "ω (rad/s)")
    assert e and pv and e["yaxis"] != pv["yaxis"], "e shares the PV axis"
    assert chart_axis(page, "yaxis4")["range"][1] > 0.5  # e (about 1 at the step) fills its axis

    # back to Manual: the Auto part of the record keeps its r and e
    button(page, "Manual").click()
    page.wait_for_function("() => window.VCL.app.state.mode === 'manual'")
    run_for(page, 0.5)
    r = _trace(page, "r (ω set point)")
    assert r and any(v == 1 for v in r["y"]), "r of the Auto part is gone"

    # a re-pairing to θ: the old r stays ω's set point; θ's r has nothing before the change
    page.get_by_role("combobox", name="PV", exact=True).select_option("theta")
    page.wait_for_function("() => window.VCL.app.state.pairing[0][1] === 'theta'")
    t_pair = state(page, "t")
    button(page, "Auto").click()
    page.wait_for_function("() => window.VCL.app.state.mode === 'auto'")
    run_for(page, 0.5)
    button(page, "Stop").click()
    # On a busy machine the steps above can take longer than the 10 s window: show the whole run.
    page.evaluate("""() => { const c = window.VCL.app.chart;
                           c.setRange({min: 0, max: Math.max(10, c.lastT), follow: false}); }""")
    wait_until(lambda: _trace(page, "r (ω set point), earlier pairing"), what="ω's r kept")
    old = _trace(page, "r (ω set point), earlier pairing")
    assert any(v == 1 for v in old["y"])
    new = _trace(page, "r (θ set point)")
    assert new, [t["name"] for t in chart_traces(page)]
    assert all(y is None for x, y in zip(new["x"], new["y"], strict=True) if x < t_pair - 0.1), (
        "ω's set point is drawn as θ's"
    )
    assert not rec.errors, rec.errors


def test_hover_and_cursor_read_time_and_values(lab_page):
    page, rec = lab_page
    type_value(page, "Bias", "2")
    run_for(page, 3.0)
    button(page, "Stop").click()
    page.wait_for_function("() => !window.VCL.app.state.running")
    box = page.locator("#chart .nsewdrag").first.bounding_box()
    page.mouse.move(box["x"] + 0.15 * box["width"], box["y"] + 0.5 * box["height"])
    readout = page.locator("#chart-readout")
    wait_until(lambda: "At t = " in readout.inner_text(), what="the hover readout")
    assert "ω = " in readout.inner_text() and "V = 2 V" in readout.inner_text()
    page.mouse.move(0, 0)

    # a typed cursor: the readout gives the values at that time, between recorded samples
    type_value(page, "Cursor t", "1.005")
    page.wait_for_function("() => document.getElementById('chart').layout.shapes.length === 1")
    text = readout.inner_text()
    assert text.startswith("Cursor at t = 1.005 s"), text
    omega = page.evaluate("""() => { const d = window.VCL.app.chart.data;
        const i = d.t.findIndex(t => t >= 1.005); return (d.omega[i - 1] + d.omega[i]) / 2; }""")
    shown = float(text.split("ω = ")[1].split(" ")[0])
    assert shown == pytest.approx(omega, rel=2e-3)
    type_value(page, "Cursor t", "")
    page.wait_for_function("() => document.getElementById('chart').layout.shapes.length === 0")
    assert not rec.errors, rec.errors


def test_the_chart_downloads_as_png_and_svg(lab_page):
    page, rec = lab_page
    run_for(page, 0.5)
    for fmt, magic in (("PNG", b"\x89PNG"), ("SVG", b"<svg")):
        with page.expect_download() as info:
            button(page, f"Download {fmt}").click()
        download = info.value
        assert download.suggested_filename.endswith("." + fmt.lower())
        with open(download.path(), "rb") as f:
            assert f.read(4) == magic
    assert not rec.errors, rec.errors


def test_the_default_window_follows_the_plant_time_scale(lab_page):
    page, rec = lab_page
    plants = {p["name"]: p for p in page.evaluate("() => window.VCL.app.catalog.plants")}
    assert plants["dc_motor"]["time_scale"] == 10
    assert spin(page, "t max").input_value() == "10"
    page.get_by_role("combobox", name="Plant", exact=True).select_option("fopdt")
    page.wait_for_function("() => window.VCL.app.state.plant === 'fopdt'")
    scale = plants["fopdt"]["time_scale"]
    assert scale >= 60  # some minutes for tau = 10 s
    wait_until(lambda: spin(page, "t max").input_value() == f"{scale:g}", what="t max = time scale")
    run_for(page, 0.2)
    wait_until(lambda: chart_axis(page, "xaxis")["range"] == [0, scale], what="the chart's window")
    assert not rec.errors, rec.errors


def test_each_pane_is_150_px_at_1280x720(lab_page):
    page, rec = lab_page
    page.set_viewport_size({"width": 1280, "height": 720})
    button(page, "Auto").click()
    run_for(page, 0.5)
    time.sleep(0.3)
    for axis in ("yaxis", "yaxis2", "yaxis3"):
        assert chart_axis(page, axis)["length"] >= 150, axis
    assert not rec.errors, rec.errors


def test_redraw_benchmark_at_20000_rows(lab_page, record_property):
    """Reports the cost of a redraw with a full buffer while the run goes on (a figure, printed
    and recorded as a property; not a timed pass/fail). What it checks: the chart hands plotly
    the visible window thinned to the pixel width, not the 20 000 rows."""
    page, rec = lab_page
    button(page, "Auto").click()
    page.evaluate("""() => {
      window.VCL.send({type: "set_signal", target: "setpoint:omega", signal: {kind: "square",
                       amplitude: 1, offset: 0, period: 4, duty: 0.5, start: 0}});
      window.VCL.send({type: "set_speed", factor: 0});
      window.VCL.send({type: "run"});
    }""")
    page.wait_for_function(
        "() => (window.VCL.app.chart.data.t || []).length >= 20000", timeout=180000
    )
    page.evaluate("() => window.VCL.send({type: 'set_speed', factor: 1})")
    time.sleep(1.0)
    page.evaluate("""() => {
      const c = window.VCL.app.chart;
      const draw = c.draw.bind(c);
      window.__draws = [];
      c.draw = () => {
        const a = performance.now();
        draw();
        window.__draws.push(performance.now() - a);
      };
    }""")
    cdp = page.context.new_cdp_session(page)
    cdp.send("Performance.enable")

    def busy() -> float:
        metrics = cdp.send("Performance.getMetrics")["metrics"]
        return next(m["value"] for m in metrics if m["name"] == "TaskDuration")

    b0 = busy()
    time.sleep(4.0)
    main_thread = (busy() - b0) / 4.0 * 1000
    draws = sorted(page.evaluate("() => window.__draws"))
    drawn = page.evaluate("""() => { const c = document.getElementById("chart");
        return {points: c.data.reduce((n, t) => n + t.x.length, 0), traces: c.data.length,
                width: c.clientWidth, rows: window.VCL.app.chart.data.t.length}; }""")
    figure = {
        "redraws": len(draws),
        "median_ms": round(draws[len(draws) // 2], 1),
        "p90_ms": round(draws[int(0.9 * len(draws))], 1),
        "main_thread_ms_per_s": round(main_thread),
        **drawn,
    }
    record_property("redraw at 20000 rows", figure)
    print(f"\nredraw with {drawn['rows']} rows, running at 1x: {figure}")
    assert drawn["rows"] >= 20000 and len(draws) >= 10
    # thinned to the pixel width: about two points per pixel column and trace at most
    assert drawn["points"] <= 2.5 * drawn["width"] * drawn["traces"], drawn
    assert not rec.errors, rec.errors


_POINTS = r"""() => [...document.querySelectorAll('#chart .scatterlayer .trace path.js-line')]
  .map(p => (p.getAttribute('d').match(/-?[\d.]+,-?[\d.]+/g) || [])
    .map(s => s.split(',').map(Number)))"""


def test_redraws_between_window_steps_move_the_lines_without_plotly(lab_page):
    """Between the window's steps a redraw only moves the lines: it writes their paths
    without Plotly.react (7-15 ms a call), and they are the paths plotly itself draws."""
    page, rec = lab_page
    button(page, "Auto").click()
    page.evaluate("""() => {
      window.VCL.send({type: "set_signal", target: "setpoint:omega", signal: {kind: "square",
                       amplitude: 1, offset: 0, period: 4, duty: 0.5, start: 0}});
      const c = window.VCL.app.chart;
      const react = window.Plotly.react;
      window.Plotly.react = (...args) => { window.__reacts++; return react(...args); };
      const draw = c.draw.bind(c);
      c.draw = () => { window.__draws++; draw(); };
    }""")
    run_for(page, 12.0, speed="10")  # past the first transient: the y ranges stand still
    page.evaluate("() => window.VCL.send({type: 'set_speed', factor: 1})")
    page.wait_for_function("() => window.VCL.app.state.speed === 1")
    page.evaluate("() => { window.__reacts = 0; window.__draws = 0; }")
    run_for(page, 3.0)
    draws, reacts = page.evaluate("() => [window.__draws, window.__reacts]")
    assert draws >= 5, draws
    # a 10 s window steps every 2 s: a few plotly redraws (steps, a new y range), not one a draw
    assert reacts <= draws / 3, (draws, reacts)

    # Stopped: a redraw that moves the lines, then one through plotly; the same vertices.
    button(page, "Stop").click()
    page.wait_for_function("() => !window.VCL.app.state.running")
    page.evaluate("() => { const c = window.VCL.app.chart; c.draw(); c.draw(); }")
    assert page.evaluate("() => window.VCL.app.chart.stats.fast") is True
    ours = page.evaluate(_POINTS)
    page.evaluate("() => { const c = window.VCL.app.chart; c.frame = null; c.draw(); }")
    page.wait_for_function("() => !document.getElementById('chart')._transitioning")
    theirs = page.evaluate(_POINTS)
    assert len(ours) == len(theirs) >= 3
    for mine, plotly in zip(ours, theirs, strict=True):
        assert mine[0] == pytest.approx(plotly[0], abs=0.02)
        assert mine[-1] == pytest.approx(plotly[-1], abs=0.02)
        # plotly drops collinear vertices; each of its vertices is one of ours
        have = {(round(x, 1), round(y, 1)) for x, y in mine}
        missing = [v for v in plotly if (round(v[0], 1), round(v[1], 1)) not in have]
        assert len(missing) <= 0.02 * len(plotly), missing[:5]
    assert not rec.errors, rec.errors
