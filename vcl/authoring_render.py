"""``vcl check --render``: each plant's animation drawn in headless Chromium (issue 10).

A server is started with the module's folder as ``--plugins``; the page switches to the plant,
waits until its animation is mounted and runs it for a moment. A failure to load or to mount
(the page then falls back to bar gauges and says so on its console), and any error the page
raises meanwhile, is a `Finding` at the line of the plant's ``animation``. Needs playwright and
a Chromium (``/usr/bin/chromium`` when there is one); without them the render is skipped with a
sentence saying so.
"""

from __future__ import annotations

import inspect
from pathlib import Path

from .authoring import Finding, _label

__all__ = ["render_findings", "CHROMIUM"]

CHROMIUM = Path("/usr/bin/chromium")


def _animation_line(cls: type) -> tuple[str, int]:
    try:
        file = inspect.getsourcefile(cls) or "?"
        lines, start = inspect.getsourcelines(cls)
    except (OSError, TypeError):
        return "?", 1
    for i, text in enumerate(lines):
        if text.lstrip().startswith("animation"):
            return file, start + i
    return file, start


def render_findings(plants: list[tuple[type, Path]], timeout: float = 60.0
                    ) -> tuple[list[Finding], str | None]:
    """Draw each plant's animation; (the findings, why the render was skipped or None).

    ``plants``: each class with the module file (or package folder) it came from.
    """
    with_animation = [(c, m) for c, m in plants if getattr(c, "animation", None)]
    if not with_animation:
        return [], None
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return [], "the animation was not drawn: playwright is not installed (pip install " \
            "'vcl[test]')"
    from .launch import launch

    findings: list[Finding] = []
    folders = sorted({m.parent for _, m in with_animation})
    with sync_playwright() as pw:
        kw = {"executable_path": str(CHROMIUM)} if CHROMIUM.exists() else {}
        try:
            browser = pw.chromium.launch(headless=True, args=["--no-sandbox"], **kw)
        except Exception as exc:  # noqa: BLE001 - no browser here: say so, skip the render
            return [], f"the animation was not drawn: Chromium cannot start ({exc})"
        try:
            with launch(folders, timeout=150.0) as server:
                for cls, _module in with_animation:
                    problem = _draw(browser, server.url, cls.name, timeout)
                    if problem:
                        file, line = _animation_line(cls)
                        findings.append(Finding(file, line, _label(cls), problem))
        finally:
            browser.close()
    return findings, None


def _draw(browser: object, url: str, name: str, timeout: float) -> str | None:
    """Mount ``name``'s animation on a fresh page and run it for a second; the failure."""
    page = browser.new_page(viewport={"width": 1280, "height": 720})  # type: ignore[attr-defined]
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text)
            if m.type in ("error", "warning") and "animation" in m.text else None)
    try:
        page.goto(url + "/")
        page.wait_for_function("() => window.VCL?.app?.state", timeout=timeout * 1000)
        page.evaluate("(n) => window.VCL.app.send({type: 'set_plant', name: n})", name)
        page.wait_for_selector(f"#animation-root[data-plant='{name}'][data-ready=true]",
                               timeout=timeout * 1000)
        page.evaluate("() => window.VCL.app.send({type: 'run'})")
        page.wait_for_timeout(1500)
    except Exception as exc:  # noqa: BLE001 - the page never got there: say where it stopped
        errors.append(f"the page did not show it ({str(exc).splitlines()[0]})")
    finally:
        page.close()
    if errors:
        return f"the animation fails in Chromium: {errors[0].splitlines()[0]}"
    return None
