"""Headless Chromium for the browser tests (Debian's chromium through playwright).

``playwright install`` cannot run here, so the browser is the system one at /usr/bin/chromium.
Without it the tests are skipped with the reason, unless ``VCL_REQUIRE_BROWSER=1`` (CI), which
turns the skip into a failure.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

CHROMIUM = Path(os.environ.get("VCL_CHROMIUM", "/usr/bin/chromium"))
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def _unavailable(reason: str) -> None:
    if os.environ.get("VCL_REQUIRE_BROWSER") == "1":
        pytest.fail(f"VCL_REQUIRE_BROWSER=1 but {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """A headless Chromium for a module's tests; each test opens its own context (fresh
    cookies, storage and page). Not one for the whole run: while playwright's sync API is
    started, an event loop runs in this thread and every later ``asyncio.run`` fails."""
    if not CHROMIUM.exists():
        _unavailable(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("the playwright package is not installed (pip install -e '.[test]')")
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=ARGS)
        try:
            yield b
        finally:
            b.close()


class PageRecord:
    """Every request, websocket and script error of one page."""

    def __init__(self) -> None:
        self.urls: list[str] = []
        self.errors: list[str] = []


@pytest.fixture
def lab_page(browser: Any, live_server: str) -> Iterator[tuple[Any, PageRecord]]:
    """A fresh page (and so a fresh session) on the live server, opened and connected."""
    context = browser.new_context(viewport={"width": 1440, "height": 900}, accept_downloads=True)
    page = context.new_page()
    rec = PageRecord()
    page.on("request", lambda r: rec.urls.append(r.url))
    page.on("websocket", lambda ws: rec.urls.append(ws.url))
    page.on("pageerror", lambda e: rec.errors.append(str(e)))
    page.on("console", lambda m: rec.errors.append(m.text) if m.type == "error" else None)
    page.goto(live_server + "/")
    page.wait_for_selector("#animation-root[data-ready=true]", timeout=20000)
    page.wait_for_function("() => window.VCL && window.VCL.app && window.VCL.app.state")
    try:
        yield page, rec
    finally:
        context.close()
