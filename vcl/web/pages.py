"""The page (GET /), plotly.js from the installed plotly package, and plant animations."""

from __future__ import annotations

import importlib
from typing import Any

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import HTMLResponse, Response
from fastapi.templating import Jinja2Templates

from ..settings import Settings
from .assets import asset_response, gzip_page
from .deps import CatalogDep, RegistryDep, SettingsDep
from .paths import asset_folder, plotly_js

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


@router.get("/", response_class=HTMLResponse, include_in_schema=False)
def index(request: Request, catalog: CatalogDep, settings: SettingsDep) -> Response:
    if not (asset_folder("templates") / "index.html").exists():
        return HTMLResponse(_FALLBACK)
    context = {"catalog": catalog, "locks": settings.locks.active(),
               **_page_context(settings)}
    page = _templates.TemplateResponse(request, "index.html", context)
    body, headers = gzip_page(bytes(page.body), request.headers)  # some 45 kB, 10 kB gzipped
    return HTMLResponse(body, headers={**headers, "cache-control": "no-cache"})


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
