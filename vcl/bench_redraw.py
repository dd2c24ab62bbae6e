"""``vcl bench --redraw``: what one redraw of the live chart costs in headless Chromium.

The real page on a real server: the DC motor in Auto under a square set point runs as fast as
possible until the page holds a full buffer (20 000 rows), then at 1x while every redraw of the
chart is timed in the page (``performance.now()`` around `Chart.draw`, which includes plotly's
own work) for some seconds. Each run opens a fresh page (a fresh session); the figures are the
median over the runs of each run's median and 90th percentile, and the main thread's busy time
per second (Chrome's ``TaskDuration``: frames, redraws, everything).

Needs playwright and a Chromium (``VCL_CHROMIUM``, default /usr/bin/chromium): the test extras.
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["RedrawRun", "RedrawResult", "redraw", "format_redraw"]

ROWS = 20000
CHROMIUM = os.environ.get("VCL_CHROMIUM", "/usr/bin/chromium")
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]

_START = """() => {
  window.VCL.send({type: "set_mode", mode: "auto"});
  window.VCL.send({type: "set_signal", target: "setpoint:omega", signal: {kind: "square",
                   amplitude: 1, offset: 0, period: 4, duty: 0.5, start: 0}});
  window.VCL.send({type: "set_speed", factor: 0});
  window.VCL.send({type: "run"});
}"""

_TIME_DRAWS = """() => {
  const c = window.VCL.app.chart;
  const draw = c.draw.bind(c);
  window.__draws = [];
  c.draw = () => {
    const a = performance.now();
    draw();
    window.__draws.push([performance.now() - a, c.stats.fast ? 1 : 0]);
  };
}"""

_DRAWN = """() => { const c = document.getElementById("chart");
  return {points: c.data.reduce((n, t) => n + t.x.length, 0), traces: c.data.length,
          width: c.clientWidth, rows: window.VCL.app.chart.data.t.length}; }"""


@dataclass
class RedrawRun:
    """One page: its redraws' median and 90th percentile (ms), the main thread's busy ms per
    second, and what was drawn (points handed to plotly, traces, chart width, rows kept)."""

    redraws: int
    median_ms: float
    p90_ms: float
    main_thread_ms_per_s: float
    #: Redraws that went through Plotly.react (a window step, a new range...) and their median.
    plotly_redraws: int
    plotly_median_ms: float | None
    points: int
    traces: int
    width: int
    rows: int


@dataclass
class RedrawResult:
    runs: list[RedrawRun] = field(default_factory=list)

    def _median(self, name: str) -> float:
        return round(statistics.median(getattr(r, name) for r in self.runs), 1)

    def _plotly_median(self) -> float | None:
        xs = [r.plotly_median_ms for r in self.runs if r.plotly_median_ms is not None]
        return round(statistics.median(xs), 1) if xs else None

    def as_dict(self) -> dict[str, Any]:
        return {
            "median_ms": self._median("median_ms"),
            "p90_ms": self._median("p90_ms"),
            "main_thread_ms_per_s": self._median("main_thread_ms_per_s"),
            "plotly_median_ms": self._plotly_median(),
            "runs": [asdict(r) for r in self.runs],
        }



def main_thread_ms(page: Any, seconds: float) -> float:
    """Milliseconds per second the page's main thread was busy over the next ``seconds``
    (Chromium's TaskDuration, through the DevTools protocol)."""
    cdp = page.context.new_cdp_session(page)
    cdp.send("Performance.enable")

    def busy() -> float:
        metrics = cdp.send("Performance.getMetrics")["metrics"]
        return float(next(m["value"] for m in metrics if m["name"] == "TaskDuration"))

    b0 = busy()
    time.sleep(seconds)
    return (busy() - b0) / seconds * 1000

def _one_run(browser: Any, url: str, seconds: float) -> RedrawRun:
    context = browser.new_context(viewport={"width": 1440, "height": 900})
    try:
        page = context.new_page()
        page.goto(url + "/")
        page.wait_for_selector("#animation-root[data-ready=true]", timeout=30000)
        page.wait_for_function("() => window.VCL && window.VCL.app && window.VCL.app.state")
        page.get_by_role("tab", name="Simulation").click()
        page.evaluate(_START)
        page.wait_for_function(f"() => (window.VCL.app.chart.data.t || []).length >= {ROWS}",
                               timeout=300000)
        page.evaluate("() => window.VCL.send({type: 'set_speed', factor: 1})")
        time.sleep(1.0)
        page.evaluate(_TIME_DRAWS)
        main = main_thread_ms(page, seconds)
        timed = page.evaluate("() => window.__draws")
        drawn = page.evaluate(_DRAWN)
        if not timed:
            raise RuntimeError("the chart did not redraw while it was measured")
        draws = sorted(ms for ms, _ in timed)
        full = sorted(ms for ms, fast in timed if not fast)
        return RedrawRun(len(draws), round(draws[len(draws) // 2], 2),
                         round(draws[int(0.9 * len(draws))], 2), round(main), len(full),
                         round(full[len(full) // 2], 2) if full else None, **drawn)
    finally:
        context.close()


def redraw(runs: int = 5, seconds: float = 4.0,
           progress: Callable[[str], None] = lambda s: None) -> RedrawResult:
    """Time the live chart's redraws on ``runs`` fresh pages of one new server."""
    from playwright.sync_api import sync_playwright

    from .launch import launch

    res = RedrawResult()
    with launch() as server, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
        try:
            for k in range(runs):
                run = _one_run(browser, server.url, seconds)
                progress(f"run {k + 1}/{runs}: median {run.median_ms} ms, "
                         f"p90 {run.p90_ms} ms, {run.points} points")
                res.runs.append(run)
        finally:
            browser.close()
    return res


def format_redraw(res: RedrawResult) -> str:
    d = res.as_dict()
    first = res.runs[0]
    return "\n".join([
        f"Live chart redraw, {first.rows} rows kept, {first.traces} traces, "
        f"{first.width} px wide, headless Chromium ({len(res.runs)} runs)",
        f"  redraw, median of the runs' medians   {d['median_ms']:8.1f} ms",
        f"  redraw, median of the runs' p90       {d['p90_ms']:8.1f} ms",
        f"  main thread busy                      {d['main_thread_ms_per_s']:8.0f} ms/s",
        f"  redraws through plotly                {sum(r.plotly_redraws for r in res.runs):5d} of "
        f"{sum(r.redraws for r in res.runs)}, median "
        + (f"{d['plotly_median_ms']:.1f} ms" if d["plotly_median_ms"] is not None else "-"),
        "  per run (median ms): " + ", ".join(f"{r.median_ms:g}" for r in res.runs),
    ])
