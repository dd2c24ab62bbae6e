"""The catalog: every registered plant and controller as the page needs it, built once."""

from __future__ import annotations

import importlib
import importlib.util
import logging
from collections.abc import Callable
from typing import Any

from ..protocol import json_safe
from ..registry import Registry
from ..settings import Settings

__all__ = ["build_catalog"]

log = logging.getLogger("vcl.web")


def _renderer() -> Callable[[str], str] | None:
    """`vcl.docs_render` (Markdown with $...$ math to HTML) when it is installed."""
    try:
        mod = importlib.import_module("vcl.docs_render")
    except ImportError:
        return None
    fn = getattr(mod, "render", None) or getattr(mod, "render_markdown", None)
    return fn if callable(fn) else None


def _doc(entry: dict[str, Any], text: str, render: Callable[[str], str] | None) -> None:
    entry["doc"] = text
    if render is not None:
        try:
            entry["doc_html"] = render(text)
        except Exception as exc:  # one module's bad Markdown must not hide the others
            log.warning("rendering the documentation of %s failed: %r", entry.get("name"), exc)


def _entries(kind: str, table: dict[str, Any], render: Any) -> list[dict[str, Any]]:
    """``info()`` and rendered docs of every module in ``table``; a failing one is skipped."""
    out = []
    for name, cls in table.items():
        try:
            entry = dict(cls.info())
        except Exception as exc:
            log.warning("%s %s: info() failed: %r", kind, name, exc)
            continue
        _doc(entry, cls.doc, render)
        out.append(entry)
    return out


def build_catalog(registry: Registry, settings: Settings) -> dict[str, Any]:
    """Plants and controllers (their ``info()``, docs, animation URL) and load problems."""
    render = _renderer()
    plants = _entries("plant", registry.plants, render)
    for entry in plants:
        cls = registry.plants[entry["name"]]
        entry["animation_url"] = (f"/modules/plant/{cls.name}/animation.js"
                                  if cls.animation is not None else None)
    controllers = _entries("controller", registry.controllers, render)
    return json_safe({
        "plants": plants,
        "controllers": controllers,
        "problems": [{"origin": p.origin, "message": p.message} for p in registry.problems],
        "limits": {"max_message_bytes": settings.max_message_bytes, "rate": settings.rate,
                   "burst": settings.burst, "grace_period": settings.grace_period},
        "analysis": importlib.util.find_spec("vcl.analysis") is not None,
    })
