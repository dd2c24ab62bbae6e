"""``vcl check``'s render: each plant's animation drawn in headless Chromium (issue 10).

A `Renderer` starts Chromium in a thread of its own as soon as it is made, so the browser
starts while the modules are imported and run; it then draws each plant on a tiny page of its
own (no server): the page's own animation loader (``static/js/animation.js``, the code that
mounts an animation in the lab) under the lab's Content-Security-Policy, given the plant's
declaration, the page's state of the check's simulation, and its last recorded rows as
frames. A module that fails to load or to mount (the lab's page then falls back to bar gauges
and says so on its console), and any error the page raises while it draws, is a `Finding` at
the line of the plant's ``animation``. One Renderer serves every plant of a check, and every
round of ``vcl check --watch``.

Needs playwright and a Chromium (`find_chromium`); without them the render is skipped with a
sentence saying why.
"""

from __future__ import annotations

import inspect
import json
import os
import queue
import shutil
import threading
from concurrent.futures import Future
from pathlib import Path
from typing import Any

from .authoring import Finding, _label

__all__ = ["Renderer", "find_chromium", "page_state", "render_findings", "CHROMIUM"]

CHROMIUM = Path("/usr/bin/chromium")

#: Nothing the check needs: no GPU, no network of the browser's own (a quicker start).
_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run"]
#: The tiny page's made-up origin: every request to it is answered by the Renderer itself.
_ORIGIN = "http://vcl-check.invalid"
_HARNESS = """<!doctype html><html><head><meta charset="utf-8">
<link rel="stylesheet" href="/static/css/vcl.css"></head><body>
<div id="animation-root" class="animation-root" style="width:360px"></div>
<script type="module" src="/check.js"></script></body></html>"""
_SCRIPT = """import { Animation } from "/static/js/animation.js";
window.vclAnimation = new Animation(document.getElementById("animation-root"), () => {});
"""
#: Mount the plant, then show one frame per animation frame of the browser (as frames arrive
#: in the lab) and wait two more, so an error of a drawing loop of the module's own shows too.
_DRAW = """async ([plant, state, columns, rows]) => {
  const a = window.vclAnimation;
  await a.setPlant(plant);
  a.setState(state);
  const tick = () => new Promise((r) => requestAnimationFrame(() => r()));
  for (const row of rows) {
    a.setValues(Object.fromEntries(columns.map((c, j) => [c, row[j]])));
    await tick();
  }
  await tick();
  await tick();
  return document.getElementById("animation-root").dataset.ready === "true";
}"""


def find_chromium() -> Path | None:
    """A Chromium to draw with: ``/usr/bin/chromium``, one on the PATH, or playwright's own."""
    if CHROMIUM.exists():
        return CHROMIUM
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        found = shutil.which(name)
        if found:
            return Path(found)
    cache = Path(os.environ.get("PLAYWRIGHT_BROWSERS_PATH") or Path.home() / ".cache" /
                 "ms-playwright")
    for exe in sorted(cache.glob("chromium*/chrome-*/chrome"), reverse=True):
        if exe.is_file():
            return exe
    return None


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


def page_state(sim: Any) -> dict[str, Any]:
    """The lab page's state message (`vcl.messages.State`) for ``sim``, running, as a session
    shows it: what an animation's ``update(values, state)`` is given."""
    from .export import column_info

    st = sim.settings
    d = sim.describe()
    d.update(
        type="state", session="check", plant_title=sim.plant.title,
        controller_title=sim.controller.title,
        loop="closed" if sim.mode == "auto" else "open", running=True, speed=1.0,
        columns=column_info(sim), transfer_functions=None, locks={}, rows=sim.history.rows,
        epoch=0, period=st.period_steps * st.dt, record_dt=st.record_every * st.dt,
        action=None, stopped_reason=None, dead_time=sim.dead_time(), controller_notes=[],
        plant_info=type(sim.plant).info(sim.plant),
        controller_info=type(sim.controller).info(sim.controller), preparing=None,
        overruns={"count": 0, "worst": 0.0}, replay=None)
    return d


def _frames(sim: Any, n: int = 8) -> tuple[list[str], list[list[float]]]:
    """The columns and the last ``n`` recorded rows of ``sim`` (a short run when it has
    none: ``--steps 0``)."""
    import numpy as np

    if sim.history.rows == 0:
        sim.advance(n * sim.settings.record_every)
    columns, rows = sim.history.since(max(sim.history.rows - n, 0))[-1]
    # The lab never sends a non-finite number (it stops the run first): neither does this.
    return list(columns), [[float(v) if np.isfinite(v) else 0.0 for v in r] for r in rows]


class Renderer:
    """Chromium in a thread of its own, started at once; `draw` one plant at a time.

    ``timeout``: seconds a plant may take to mount and draw.
    """

    def __init__(self, timeout: float = 30.0) -> None:
        self.timeout = timeout
        self._jobs: queue.Queue[tuple[Future, tuple] | None] = queue.Queue()
        #: Why the render is skipped (a sentence), or None once the browser is up.
        self._started: Future[str | None] = Future()
        self._thread = threading.Thread(target=self._serve, name="vcl-check-render",
                                        daemon=True)
        self._thread.start()

    def skipped(self) -> str | None:
        """Why nothing can be drawn (waits for the browser's start), or None."""
        return self._started.result()

    def draw(self, cls: type, sim: Any) -> str | None:
        """Draw ``cls``'s animation with ``sim``'s state and last rows; the failure, or None
        (also when the render is skipped: see `skipped`)."""
        if self.skipped() is not None:
            return None
        done: Future[str | None] = Future()
        self._jobs.put((done, (cls, sim)))
        return done.result()

    def close(self) -> None:
        self._jobs.put(None)
        self._thread.join(timeout=30)

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ the browser's thread
    def _serve(self) -> None:
        exe = find_chromium()
        if exe is None:
            self._started.set_result("the animation was not drawn: no Chromium was found "
                                     f"({CHROMIUM}, the PATH, playwright's browsers)")
            return
        try:
            from playwright.sync_api import sync_playwright
        except ImportError:
            self._started.set_result("the animation was not drawn: playwright is not "
                                     "installed (pip install 'vcl[test]')")
            return
        try:
            with sync_playwright() as pw:
                try:
                    browser = pw.chromium.launch(headless=True, executable_path=str(exe),
                                                 args=_ARGS)
                except Exception as exc:  # noqa: BLE001 - no browser here: say so, skip
                    first = str(exc).strip().splitlines()[0] if str(exc).strip() else exc
                    self._started.set_result(f"the animation was not drawn: Chromium "
                                             f"({exe}) cannot start ({first})")
                    return
                context = browser.new_context(viewport={"width": 1280, "height": 720})
                self._route(context)
                self._started.set_result(None)
                # While the modules are checked: the page opened, and what `page_state`
                # imports, so that a draw is only the drawing.
                spare = self._open(context)
                from . import export  # noqa: F401
                self._loop(context, spare)
                browser.close()
        except Exception as exc:  # noqa: BLE001 - the driver itself failed
            if not self._started.done():
                self._started.set_result(f"the animation was not drawn: playwright failed "
                                         f"({exc})")
            self._fail_pending(exc)

    def _loop(self, context: Any, spare: Any) -> None:
        while True:
            try:
                # With no page ready, a moment's wait for the next plant, else one is opened
                # for it (a check that is over says so within that moment).
                job = self._jobs.get(timeout=None if spare is not None else 0.05)
            except queue.Empty:
                spare = self._open(context)
                continue
            if job is None:
                return
            done, (cls, sim) = job
            page, spare = spare or self._open(context), None
            try:
                done.set_result(self._draw(page, cls, sim))
            except Exception as exc:  # noqa: BLE001 - handed to the caller
                done.set_exception(exc)
            finally:
                page.close()

    def _open(self, context: Any) -> Any:
        """A new page at the tiny page, its animation loader ready, noting what it says."""
        page = context.new_page()
        page.vcl_errors = errors = []  # type: ignore[attr-defined]
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("console", lambda m: errors.append(m.text)
                if m.type in ("error", "warning") and "animation" in m.text else None)
        try:
            page.goto(_ORIGIN + "/", timeout=self.timeout * 1000)
            page.wait_for_function("() => window.vclAnimation", timeout=self.timeout * 1000)
        except Exception as exc:  # noqa: BLE001 - said by the draw that uses this page
            errors.append(f"the page did not load ({str(exc).splitlines()[0]})")
        return page

    def _fail_pending(self, exc: BaseException) -> None:
        while True:
            try:
                job = self._jobs.get_nowait()
            except queue.Empty:
                return
            if job is not None:
                job[0].set_exception(exc)

    def _route(self, context: Any) -> None:
        from urllib.parse import unquote

        from .web.paths import asset_folder
        from .web.security import CSP

        static = asset_folder("static").resolve()
        self._animations: dict[str, str] = {}

        def answer(route: Any) -> None:
            path = route.request.url[len(_ORIGIN):].split("?")[0]
            headers = {"content-security-policy": CSP, "cache-control": "no-store"}
            if path == "/":
                return route.fulfill(body=_HARNESS, content_type="text/html", headers=headers)
            if path == "/check.js":
                return route.fulfill(body=_SCRIPT, content_type="text/javascript",
                                     headers=headers)
            if path.startswith("/modules/plant/") and path.endswith("/animation.js"):
                name = unquote(path.split("/")[3])
                if name in self._animations:
                    return route.fulfill(body=self._animations[name],
                                         content_type="text/javascript", headers=headers)
            if path.startswith("/static/"):
                file = (static / path[len("/static/"):]).resolve()
                if static in file.parents and file.is_file():
                    kind = {".js": "text/javascript", ".css": "text/css",
                            ".svg": "image/svg+xml"}.get(file.suffix, "application/octet-stream")
                    return route.fulfill(body=file.read_bytes(), content_type=kind,
                                         headers=headers)
            return route.fulfill(status=404, body="not found", headers=headers)

        context.route(f"{_ORIGIN}/**", answer)

    def _draw(self, page: Any, cls: type, sim: Any) -> str | None:
        self._animations[cls.name] = cls.animation
        columns, rows = _frames(sim)
        state = page_state(sim)
        errors: list[str] = page.vcl_errors
        if not errors:
            try:
                # JSON first: a value the page's JSON would not carry fails here.
                args = json.loads(json.dumps([state["plant_info"], state, columns, rows]))
                if not page.evaluate(_DRAW, args):
                    errors.append("the page did not mount it")
            except Exception as exc:  # noqa: BLE001 - the page never got there: say where
                errors.append(f"the page did not show it ({str(exc).splitlines()[0]})")
        if errors:
            return f"the animation fails in Chromium: {errors[0].splitlines()[0]}"
        return None


def render_findings(plants: list[tuple[type, Any]], renderer: Renderer | None = None
                    ) -> tuple[list[Finding], str | None]:
    """Draw each plant's animation; (the findings, why the render was skipped or None).

    ``plants``: each class with its checked simulation (`vcl.engine.Simulation`);
    ``renderer``: a running one to reuse, else one is started and closed here.
    """
    with_animation = [(c, s) for c, s in plants if getattr(c, "animation", None)]
    if not with_animation:
        return [], None
    own = renderer is None
    r = renderer or Renderer()
    try:
        skipped = r.skipped()
        if skipped is not None:
            return [], skipped
        findings: list[Finding] = []
        for cls, sim in with_animation:
            problem = r.draw(cls, sim)
            if problem:
                file, line = _animation_line(cls)
                findings.append(Finding(file, line, _label(cls), problem))
        return findings, None
    finally:
        if own:
            r.close()
