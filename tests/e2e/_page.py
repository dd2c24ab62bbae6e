"""Small helpers shared by the browser tests: find controls by their accessible names, wait."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


def button(page, name: str):
    return page.get_by_role("button", name=name, exact=True)


def spin(page, name: str):
    return page.get_by_role("spinbutton", name=name, exact=True)


def type_value(page, name: str, value: str) -> None:
    """Type into the number box named ``name`` and commit with Enter, as a user would."""
    box = spin(page, name)
    box.fill(value)
    box.press("Enter")


def choose_file(page, trigger: Callable[[], None], path: str | None = None, tries: int = 3):
    """Open the file chooser with ``trigger`` (a click, a key) and give it ``path``.

    Now and then Chromium never reports the chooser of a page that has just drawn itself
    (playwright issue #28023, its ``Page.fileChooserOpened`` not sent); the trigger is then
    fired again, up to ``tries`` times. A button that never opens a chooser still fails.
    """
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    for attempt in range(tries):
        try:
            with page.expect_file_chooser(timeout=8000) as chooser:
                trigger()
        except PlaywrightTimeout:
            if attempt == tries - 1:
                raise
            continue
        if path is not None:
            chooser.value.set_files(path)
        return chooser.value
    raise AssertionError("unreachable")


def wait_until(pred: Callable[[], Any], timeout: float = 10.0, what: str = "condition") -> Any:
    """Poll ``pred`` until it returns something true; fail naming ``what`` after ``timeout``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"{what} never held")


def state(page, expr: str) -> Any:
    """A field of the session state the page holds, e.g. ``state(page, "mode")``."""
    return page.evaluate(f"() => window.VCL.app.state.{expr}")


def chart_traces(page) -> list[dict[str, Any]]:
    """The live chart's traces as drawn: name, y-axis, and the x and y arrays handed to plotly."""
    return page.evaluate(
        "() => (document.getElementById('chart').data || []).map(t =>"
        " ({name: t.name, yaxis: t.yaxis, x: Array.from(t.x), y: Array.from(t.y)}))"
    )


def chart_axis(page, axis: str) -> dict[str, Any]:
    """An axis of the live chart as plotly laid it out: range and pixel length."""
    return page.evaluate(
        "(a) => { const ax = document.getElementById('chart')._fullLayout[a];"
        " return ax ? {range: ax.range.slice(), length: ax._length} : null; }",
        axis,
    )


def run_for(page, seconds: float, speed: str | None = None) -> float:
    """Run until the simulated time has advanced by ``seconds``; return the time reached."""
    if speed is not None:
        page.get_by_role("combobox", name="Speed", exact=True).select_option(speed)
    t0 = page.evaluate("() => window.VCL.app.animation.values.t ?? 0")
    if button(page, "Run").count():
        button(page, "Run").click()
    page.wait_for_function(
        "(t) => (window.VCL.app.animation.values.t ?? 0) >= t", arg=t0 + seconds, timeout=60000
    )
    return page.evaluate("() => window.VCL.app.animation.values.t")
