"""What the page's browser is allowed to do, who may open the websocket, and what reaches a log.

- `SecurityHeaders`: a Content-Security-Policy on every response. Scripts come only from this
  server (no inline script, no ``eval``); see `CSP` for why styles may be inline.
- `origin_allowed`: the websocket is opened only from the page's own origin (or one the
  instructor lists for a proxy), so another site's page cannot drive a student's session
  (cross-site websocket hijacking).
- `RedactSessions`: session ids are bearer tokens (whoever holds one may export the run), so
  the access log prints ``/api/sessions/…/export`` instead of the id.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterable
from typing import Any
from urllib.parse import urlsplit

__all__ = ["CSP", "SecurityHeaders", "origin_allowed", "RedactSessions", "redact"]

#: The page's policy. ``script-src 'self'``: every script is a file of this server (plotly.js
#: 4 runs without ``eval``: its few ``Function(...)`` calls are fallbacks for old browsers and its
#: ``eval`` belongs to the map traces, which the lab does not use). ``style-src 'unsafe-inline'``:
#: plotly.js writes its chart styles into a ``<style>`` element it creates and sets ``style``
#: attributes on its SVG, and the page's gauges do the same; a style cannot run script. The
#: websocket and every fetch go to this server only (``connect-src 'self'`` covers ws: of the
#: same host); images may be data: or blob: URLs (plotly's "download plot" button).
CSP = "; ".join([
    "default-src 'self'",
    "script-src 'self'",
    "style-src 'self' 'unsafe-inline'",
    "img-src 'self' data: blob:",
    "font-src 'self' data:",
    "connect-src 'self'",
    "object-src 'none'",
    "base-uri 'none'",
    "form-action 'self'",
    "frame-ancestors 'none'",
])

_HEADERS = [
    (b"content-security-policy", CSP.encode()),
    (b"x-content-type-options", b"nosniff"),
    # The export URL holds the session id: never hand it to another site as a referrer.
    (b"referrer-policy", b"no-referrer"),
]


class SecurityHeaders:
    """ASGI middleware adding `CSP` and its companions to every HTTP response."""

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def send_with_headers(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start":
                present = {k.lower() for k, _ in message.get("headers", [])}
                extra = [(k, v) for k, v in _HEADERS if k not in present]
                message = {**message, "headers": [*message.get("headers", []), *extra]}
            await send(message)

        await self.app(scope, receive, send_with_headers)


def origin_allowed(origin: str | None, host: str | None, allowed: Iterable[str]) -> bool:
    """Whether a websocket handshake with this ``Origin`` header may proceed.

    No Origin: not a browser (a script or a test client), which no other site can drive, so it
    is allowed. Otherwise the origin's host and port must be the ``Host`` the request was sent
    to, or the origin must be one of ``allowed`` (``scheme://host[:port]``, or ``*``).
    """
    if origin is None:
        return True
    allowed = list(allowed)
    if "*" in allowed or origin.rstrip("/") in (a.rstrip("/") for a in allowed):
        return True
    if origin == "null" or not host:
        return False
    parts = urlsplit(origin)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        return False
    default = 443 if parts.scheme == "https" else 80
    want = urlsplit("//" + host)
    try:
        return (parts.hostname == want.hostname
                and (parts.port or default) == (want.port or default))
    except ValueError:  # a malformed port in either header
        return False


_SESSION_IN_PATH = re.compile(r"(/sessions/)[^/?#\s]+")
#: The instructor link's token (``?instructor=TOKEN``) is a bearer token too.
_INSTRUCTOR_IN_QUERY = re.compile(r"([?&]instructor=)[^&#\s]+")


def redact(text: str) -> str:
    """``text`` with every session id of an API path, and the instructor's token, replaced by
    an ellipsis."""
    return _INSTRUCTOR_IN_QUERY.sub(r"\1…", _SESSION_IN_PATH.sub(r"\1…", text))


class RedactSessions(logging.Filter):
    """A log filter that removes session ids from request lines (uvicorn's access log)."""

    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.args, tuple):
            record.args = tuple(redact(a) if isinstance(a, str) else a for a in record.args)
        elif isinstance(record.msg, str):
            record.msg = redact(record.msg)
        return True
