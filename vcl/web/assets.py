"""Static assets compressed once and revalidated cheaply (issue 11, "light on the network").

plotly.js is 4.8 MB and every student's browser fetches it: gzip brings it to about 1.4 MB. An
asset is compressed once per file version (in a worker thread, so the event loop keeps pacing the
sessions) and kept in memory; every answer carries ``ETag`` and ``Last-Modified``, and a request
that presents them gets 304 with no body. Compressing per request (Starlette's GZipMiddleware)
would cost some 0.2 s of CPU on the event loop for every student who loads plotly.js.
"""

from __future__ import annotations

import gzip
import os
from collections import OrderedDict
from pathlib import Path
from typing import Any

import anyio.to_thread
from starlette.datastructures import Headers
from starlette.responses import FileResponse, Response
from starlette.staticfiles import NotModifiedResponse, StaticFiles

__all__ = ["Assets", "asset_response", "compressed", "gzip_page", "accepts_gzip"]

#: Types worth compressing (images other than SVG and fonts are compressed already).
_COMPRESSIBLE = ("text/", "application/javascript", "application/json", "image/svg+xml")
#: Below this, gzip's header and the CPU cost more than they save.
_MIN_SIZE = 1024
_LEVEL = 6  # level 9 takes twice the time for 2 % less on plotly.min.js
_MAX_CACHED = 64
_cache: OrderedDict[tuple[str, int, int], bytes] = OrderedDict()


def accepts_gzip(headers: Headers) -> bool:
    """Whether the request's ``Accept-Encoding`` takes gzip (and does not refuse it, ``q=0``)."""
    for item in headers.get("accept-encoding", "").split(","):
        name, *params = (p.strip() for p in item.split(";"))
        if name.lower() not in ("gzip", "*"):
            continue
        q = next((p[2:] for p in params if p.startswith("q=")), "1")
        try:
            return float(q) > 0
        except ValueError:
            return False
    return False


def _gzip_file(path: str) -> bytes:
    # mtime=0: the same file gives the same bytes, whichever worker compressed it.
    return gzip.compress(Path(path).read_bytes(), compresslevel=_LEVEL, mtime=0)


async def _gzipped(path: str, stat: os.stat_result) -> bytes:
    key = (path, stat.st_mtime_ns, stat.st_size)
    body = _cache.get(key)
    if body is None:
        body = await anyio.to_thread.run_sync(_gzip_file, path)
        _cache[key] = body
        while len(_cache) > _MAX_CACHED:
            _cache.popitem(last=False)
    else:
        _cache.move_to_end(key)
    return body


async def compressed(response: Response, request_headers: Headers) -> Response:
    """``response`` gzip-encoded when it is a whole file the client takes compressed.

    The compressed answer's ``ETag`` is the file's, marked weak (``W/``): its bytes differ from
    the file's, and a weak tag still revalidates the cached copy (If-None-Match compares weakly).
    """
    if not isinstance(response, FileResponse) or response.status_code != 200:
        return response
    ctype = response.headers.get("content-type", "")
    stat = response.stat_result
    if (stat is None or stat.st_size < _MIN_SIZE or not ctype.startswith(_COMPRESSIBLE)
            or "range" in request_headers):
        return response
    response.headers["vary"] = "Accept-Encoding"
    if not accepts_gzip(request_headers):
        return response
    body = await _gzipped(str(response.path), stat)
    headers = {k: v for k, v in response.headers.items()
               if k not in ("content-length", "accept-ranges", "etag")}
    headers["etag"] = "W/" + response.headers["etag"]
    headers["content-encoding"] = "gzip"
    return Response(body, status_code=200, headers=headers)


def _not_modified(response_headers: Headers, request_headers: Headers) -> bool:
    # Starlette's rule (StaticFiles.is_not_modified) for a response built outside StaticFiles.
    return StaticFiles.is_not_modified(None, response_headers, request_headers)  # type: ignore[arg-type]


async def asset_response(path: Path, request_headers: Headers, media_type: str,
                         cache_control: str) -> Response:
    """One file as an asset: 304 when the client's copy is current, else gzip when taken."""
    response = FileResponse(path, media_type=media_type, stat_result=os.stat(path),
                            headers={"cache-control": cache_control})
    if _not_modified(response.headers, request_headers):
        return NotModifiedResponse(response.headers)
    return await compressed(response, request_headers)


class Assets(StaticFiles):
    """`StaticFiles` whose answers are compressed once and revalidated on every page load.

    ``Cache-Control: no-cache``: the file names carry no version, so the browser asks each time
    whether its copy is current and gets 304 (a few hundred bytes) until the files change.
    """

    async def get_response(self, path: str, scope: Any) -> Response:
        response = await super().get_response(path, scope)
        response.headers.setdefault("cache-control", "no-cache")
        return await compressed(response, Headers(scope=scope))


def gzip_page(body: bytes, request_headers: Headers) -> tuple[bytes, dict[str, str]]:
    """A generated page's body and the headers to add: gzip when the client takes it."""
    if len(body) < _MIN_SIZE:
        return body, {}
    if not accepts_gzip(request_headers):
        return body, {"vary": "Accept-Encoding"}
    return gzip.compress(body, compresslevel=_LEVEL), {"content-encoding": "gzip",
                                                       "vary": "Accept-Encoding"}
