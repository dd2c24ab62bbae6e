"""Static assets compressed and revalidated (issue 11, "light on the network")."""

from __future__ import annotations

import gzip
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from conftest import ROOT, start_server

from vcl.web.paths import plotly_js


@pytest.fixture(scope="module")
def server():
    with start_server() as url:
        yield url


def _get(url: str, **headers: str) -> tuple[int, dict[str, str], bytes]:
    req = urllib.request.Request(url, headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, {k.lower(): v for k, v in r.headers.items()}, r.read()
    except urllib.error.HTTPError as exc:  # 304 arrives as an "error"
        return exc.code, {k.lower(): v for k, v in exc.headers.items()}, exc.read()


ASSETS = [("/vendor/plotly.min.js", plotly_js()), ("/static/js/main.js",
                                                    ROOT / "static" / "js" / "main.js")]


@pytest.mark.parametrize(("path", "file"), ASSETS, ids=["plotly", "main.js"])
def test_assets_are_gzipped_and_revalidated(server: str, path: str, file: Path) -> None:
    raw = file.read_bytes()
    status, head, body = _get(server + path, **{"Accept-Encoding": "gzip"})
    assert status == 200 and head["content-encoding"] == "gzip"
    assert gzip.decompress(body) == raw
    assert head["vary"] == "Accept-Encoding" and head["etag"].startswith('W/"')
    print(f"{path}: {len(raw)} bytes, {len(body)} gzipped ({len(body) / len(raw):.0%})")
    assert len(body) < 0.4 * len(raw)
    # The copy the browser holds is current: 304, no body, by either validator.
    for validator in ({"If-None-Match": head["etag"]},
                      {"If-Modified-Since": head["last-modified"]}):
        status, _, body = _get(server + path, **{"Accept-Encoding": "gzip", **validator})
        assert status == 304 and body == b""
    # A client without gzip gets the file itself, with a strong ETag, and may ask for ranges.
    status, head, body = _get(server + path)
    assert status == 200 and "content-encoding" not in head and body == raw
    assert head["etag"].startswith('"')
    status, _, body = _get(server + path, Range="bytes=0-9", **{"Accept-Encoding": "gzip"})
    assert status == 206 and body == raw[:10]


def test_plotly_is_compressed_once(server: str) -> None:
    _get(server + "/vendor/plotly.min.js", **{"Accept-Encoding": "gzip"})
    start = time.perf_counter()
    for _ in range(5):
        _get(server + "/vendor/plotly.min.js", **{"Accept-Encoding": "gzip"})
    each = (time.perf_counter() - start) / 5
    assert each < 0.1, f"{each * 1000:.0f} ms a request: compressed each time?"


def test_the_page_is_gzipped(server: str) -> None:
    status, head, body = _get(server + "/", **{"Accept-Encoding": "gzip, deflate"})
    assert status == 200 and head["content-encoding"] == "gzip"
    assert b"<!doctype html>" in gzip.decompress(body).lower()
    status, head, body = _get(server + "/", **{"Accept-Encoding": "gzip;q=0"})
    assert "content-encoding" not in head and b"<!doctype html>" in body.lower()
