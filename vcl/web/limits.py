"""Limits on what a client may send: request heads (`HeaderLimit`), and per websocket
connection a token bucket on its messages (`TokenBucket`)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

__all__ = ["TokenBucket", "HeaderLimit", "MAX_HEADERS"]

#: Header lines a request may have; a browser sends some 20.
MAX_HEADERS = 100


@dataclass
class TokenBucket:
    """``rate`` tokens per second, at most ``burst`` saved; one message costs one token.

    Parameters
    ----------
    rate
        Sustained messages per second.
    burst
        Messages that may arrive at once after a quiet spell.
    """

    rate: float
    burst: int
    clock: object = time.monotonic
    tokens: float = field(init=False)
    _last: float = field(init=False)

    def __post_init__(self) -> None:
        self.tokens = float(self.burst)
        self._last = self.clock()  # type: ignore[operator]

    def take(self) -> bool:
        """Spend one token; False when the bucket is empty (the message is refused)."""
        now = self.clock()  # type: ignore[operator]
        self.tokens = min(float(self.burst), self.tokens + (now - self._last) * self.rate)
        self._last = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


class HeaderLimit:
    """ASGI middleware: a request whose head is over ``max_bytes`` or `MAX_HEADERS` is refused.

    The h11 parser bounds what it buffers of an unfinished head, but a head that arrives in one
    read passes it whole; this is the exact bound, for every protocol uvicorn may run. HTTP gets
    431, a websocket handshake 403 (the close before accept).
    """

    def __init__(self, app: Any, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] in ("http", "websocket"):
            headers = scope.get("headers") or []
            size = len(scope.get("raw_path") or b"") + len(scope.get("query_string") or b"")
            size += sum(len(k) + len(v) + 4 for k, v in headers)  # ": " and CRLF
            if len(headers) > MAX_HEADERS or size > self.max_bytes:
                if scope["type"] == "websocket":
                    await send({"type": "websocket.close", "code": 1008})
                    return
                body = (f"request headers too large: {len(headers)} lines, {size} bytes (the "
                        f"limits are {MAX_HEADERS} lines and {self.max_bytes} bytes)").encode()
                await send({"type": "http.response.start", "status": 431,
                            "headers": [(b"content-type", b"text/plain; charset=utf-8"),
                                        (b"content-length", str(len(body)).encode()),
                                        (b"connection", b"close")]})
                await send({"type": "http.response.body", "body": body})
                return
        await self.app(scope, receive, send)
