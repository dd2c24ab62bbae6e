"""The FastAPI application: page, static files, catalog, export and the websocket.

One router per concern (FastAPI's "bigger applications" layout): `pages` (the page, plotly.js,
module animations), `api` (catalog, export), `websocket` (the live sessions). `create_app` wires
them to one `SessionManager`; `server.serve` runs it under uvicorn.
"""

from __future__ import annotations

from typing import Any

__all__ = ["create_app"]


def __getattr__(name: str) -> Any:
    # Imported on first use: `vcl check` reads `vcl.web.security` and `vcl.web.paths` without
    # paying for FastAPI and the sessions (a second of imports).
    if name == "create_app":
        from .app import create_app

        return create_app
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
