"""Shared helpers of the unit tests (a module, not a conftest, so it is imported explicitly)."""

from __future__ import annotations

import json
import urllib.error
import urllib.request
from pathlib import Path

from vcl.registry import Registry

PLUGINS = Path(__file__).parent / "plugins"


def test_registry() -> Registry:
    """Built-ins plus tests/plugins/good, without entry points: a fresh registry per call."""
    return Registry.discover([PLUGINS / "good"], entry_points=False)


test_registry.__test__ = False  # type: ignore[attr-defined]  # not a test despite its name


def http_get(url: str) -> tuple[int, str]:
    """Status and text of a GET (an HTTP error's too)."""
    try:
        with urllib.request.urlopen(url, timeout=30) as r:
            return r.status, r.read().decode()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read().decode()


def post_json(url: str, body: str) -> tuple[int, dict]:
    """Status and JSON answer of a POST of ``body`` as JSON (an HTTP error's too)."""
    req = urllib.request.Request(url, data=body.encode(), method="POST",
                                 headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())


def csv_rows(csv: str) -> list[str]:
    """The lines of an export that are not its ``#`` header."""
    return [line for line in csv.splitlines() if not line.startswith("#")]
