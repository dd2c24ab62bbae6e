"""The page (GET /, GET /lab/NAME/), the start page of a folder of labs, plotly.js from the
installed plotly package, and plant animations."""

from __future__ import annotations

import asyncio
import importlib
from typing import Any

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from fastapi.templating import Jinja2Templates

from ..labs import FREE, Lab
from ..settings import Settings
from .assets import asset_response, gzip_page
from .deps import CatalogDep, ManagerDep, RegistryDep, SettingsDep
from .paths import asset_folder, plotly_js
from .qr import qr_svg

__all__ = ["router"]

router = APIRouter(tags=["page"])
_templates = Jinja2Templates(directory=str(asset_folder("templates")))

# Shown when the page's template is missing (a broken install): says what is wrong, in one line.
_FALLBACK = """<!doctype html><html lang="en"><head><meta charset="utf-8"><title>VCL</title></head>
<body><h1>VCL</h1><p>The page template (templates/index.html) is missing from this
installation; the websocket at /ws and the API at /api/catalog still work.</p></body></html>"""


def _page_context(settings: Settings) -> dict[str, Any]:
    """Template variables that come from files (the experiments), if docs_render is there."""
    try:
        mod = importlib.import_module("vcl.docs_render")
    except ImportError:
        return {"experiments": []}
    fn = getattr(mod, "page_context", None)
    return dict(fn(list(settings.plugins))) if fn is not None else {"experiments": []}


def _lab_page(request: Request, catalog: dict[str, Any], settings: Settings, lab: Lab,
              follow: str | None = None) -> Response:
    """The lab's page: its hidden tabs are left out of the page (and of its keyboard order).
    ``follow``: a lecture's join code, for the page that follows it."""
    if not (asset_folder("templates") / "index.html").exists():
        return HTMLResponse(_FALLBACK)
    # A lab file's own experiment replaces the built-in ones (a homework shows its task only).
    files = (_page_context(settings) if lab.name == FREE or not lab.html
             else {"experiments": []})
    context = {"catalog": catalog, "lab": lab.summary(), "hidden_tabs": list(lab.file.hide.tabs),
               "follow": follow, **files}
    return _send(request, "index.html", context)


def _send(request: Request, template: str, context: dict[str, Any], status: int = 200) -> Response:
    page = _templates.TemplateResponse(request, template, context, status_code=status)
    body, headers = gzip_page(bytes(page.body), request.headers)  # some 45 kB, 10 kB gzipped
    return HTMLResponse(body, status_code=status,
                        headers={**headers, "cache-control": "no-cache"})


@router.get("/", response_class=HTMLResponse, include_in_schema=False)
async def index(request: Request, catalog: CatalogDep, settings: SettingsDep,
                manager: ManagerDep) -> Response:
    """The lab of the server, or with ``--labs DIR`` the start page that lists the labs."""
    if manager.labs is None:
        return _lab_page(request, catalog, settings, manager.default_lab)
    # Reading the folder may parse changed files: in a worker.
    entries = await asyncio.get_running_loop().run_in_executor(manager.workers.threads,
                                                               manager.labs.entries)
    return _send(request, "labs.html", {"entries": entries})


@router.get("/lecture/{code}/", response_class=HTMLResponse, include_in_schema=False)
def lecture_page(code: str, request: Request, catalog: CatalogDep, settings: SettingsDep,
                 manager: ManagerDep) -> Response:
    """The page that follows a lecture (its join code upper-cased: typed off a projector)."""
    lecture = manager.lectures.get(code.upper())
    if lecture is None:
        raise HTTPException(404, f"there is no lecture {code!r} (it may have ended; check the "
                            "code on the instructor's screen)")
    return _lab_page(request, catalog, settings, lecture.session.lab, follow=lecture.code)


@router.get("/lecture/{code}/qr.svg", include_in_schema=False)
async def lecture_qr(code: str, request: Request, manager: ManagerDep) -> Response:
    """The lecture's address as a QR code (SVG, made here by segno: nothing from the internet),
    for the instructor's page to show beside the join code. The address is the one the page
    was opened at, so a phone in the room reaches the same server."""
    lecture = manager.lectures.get(code.upper())
    if lecture is None:
        raise HTTPException(404, f"there is no lecture {code!r}")
    url = f"{str(request.base_url).rstrip('/')}/lecture/{lecture.code}/"
    svg = await asyncio.to_thread(qr_svg, url, f"QR code of {url}")
    return Response(svg, media_type="image/svg+xml", headers={"Cache-Control": "no-store"})


@router.get("/lab/{name}", include_in_schema=False)
def lab_no_slash(name: str) -> Response:
    return RedirectResponse(f"/lab/{name}/", status_code=308)


@router.get("/lab/{name}/", response_class=HTMLResponse, include_in_schema=False)
async def lab_page(name: str, request: Request, catalog: CatalogDep, settings: SettingsDep,
                   manager: ManagerDep) -> Response:
    """One lab of ``--labs DIR``, as its file says now."""
    lab = None
    if manager.labs is not None:
        lab = await asyncio.get_running_loop().run_in_executor(manager.workers.threads,
                                                               manager.labs.get, name)
    if lab is None:
        raise HTTPException(404, f"there is no lab {name!r} on this server (or its file has a "
                            "problem: the start page at / lists them)")
    return _lab_page(request, catalog, settings, lab)


@router.get("/vendor/plotly.min.js", include_in_schema=False)
async def plotly(request: Request) -> Response:
    path = plotly_js()
    if path is None:
        raise HTTPException(404, "plotly is not installed")
    # A day in the cache, then revalidated (304) against the installed file's ETag.
    return await asset_response(path, request.headers, "text/javascript",
                                "public, max-age=86400")


@router.get("/modules/plant/{name}/animation.js", include_in_schema=False)
def animation(name: str, request: Request, registry: RegistryDep) -> Response:
    cls = registry.plants.get(name)
    if cls is None:
        raise HTTPException(404, f"unknown plant {name!r}")
    if cls.animation is None:
        raise HTTPException(404, f"the plant {name!r} has no animation (the page draws its "
                            "generic gauges)")
    body, headers = gzip_page(cls.animation.encode("utf-8"), request.headers)
    return Response(body, media_type="text/javascript", headers=headers)
