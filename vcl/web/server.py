"""Run the app under uvicorn: ``serve(settings)`` (``vcl serve``; ``python -m vcl.web.server``).

The socket is bound here, before uvicorn starts, so a port already in use is one line on stderr
and exit status 1 instead of a traceback, and ``--port 0`` prints the port the system chose.
"""

from __future__ import annotations

import argparse
import errno
import faulthandler
import logging
import secrets
import signal
import socket
import sys
from pathlib import Path
from typing import Any

__all__ = ["serve", "add_serve_arguments", "settings_from_args", "main"]


def _bind(host: str, port: int) -> socket.socket:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError:
        sock.close()
        raise
    sock.listen(2048)  # uvicorn's own backlog: a class that connects at once is not refused
    sock.set_inheritable(True)
    return sock


def _http_protocol(request_timeout: float) -> type:
    """uvicorn's h11 protocol, closing a connection that sends no request in ``request_timeout``.

    uvicorn arms its keep-alive timer only after a first response, so a socket that connects and
    sends nothing (or a header a byte at a time) is otherwise held for ever. h11 rather than
    httptools: only h11 bounds the buffered request head (``h11_max_incomplete_event_size``).
    """
    from uvicorn.protocols.http.h11_impl import H11Protocol

    class Protocol(H11Protocol):
        def connection_made(self, transport: Any) -> None:
            super().connection_made(transport)
            self._vcl_deadline = self.loop.call_later(request_timeout, self._vcl_no_request)

        def _vcl_no_request(self) -> None:
            # After a websocket upgrade the transport belongs to the websocket protocol.
            if (self.cycle is None and self.transport.get_protocol() is self
                    and not self.transport.is_closing()):
                self.transport.close()

        def connection_lost(self, exc: Exception | None) -> None:
            self._vcl_deadline.cancel()
            super().connection_lost(exc)

    return Protocol


def serve(settings: object | None = None) -> int:
    """Start the lab and block until it is stopped; return the exit status.

    Prints ``VCL is running at http://HOST:PORT`` once the port is bound.
    """
    import uvicorn

    from ..settings import Settings, get_settings
    from .app import create_app
    from .security import RedactSessions

    s: Settings = settings if isinstance(settings, Settings) else get_settings()
    try:
        sock = _bind(s.host, s.port)
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            print(f"vcl: port {s.port} on {s.host} is already in use; choose another with "
                  "--port", file=sys.stderr)
        else:
            print(f"vcl: cannot listen on {s.host}:{s.port}: {exc.strerror}", file=sys.stderr)
        return 1
    port = sock.getsockname()[1]
    if s.instructor_token is None:  # the instructor's link of this run (VCL_INSTRUCTOR_TOKEN)
        s = s.model_copy(update={"instructor_token": secrets.token_urlsafe(18)})
    app = create_app(s)
    shown = f"[{s.host}]" if ":" in s.host else s.host
    print(f"VCL is running at http://{shown}:{port}", flush=True)
    token = s.instructor_token
    if s.labs is None:
        print(f"Instructor page (it may broadcast to the class; keep the link to yourself): "
              f"http://{shown}:{port}/?instructor={token}", flush=True)
    else:
        print(f"Instructor token: {token} (open a lab's address with ?instructor={token} to "
              "broadcast it; keep it to yourself)", flush=True)
    # Frames are a few hundred bytes sent 20 times a second per session: per-message deflate
    # would cost more CPU than it saves on a classroom network, so it is off.
    # The application refuses messages over max_message_bytes with an error reply; the
    # transport limit sits far above it (1 MiB) only to bound memory, and closes with 1009.
    config = uvicorn.Config(app, log_level=s.log_level, ws_max_size=max(
        s.max_message_bytes * 64, 1 << 20), ws_per_message_deflate=False,
        http=_http_protocol(s.hello_timeout), h11_max_incomplete_event_size=s.max_header_bytes)
    # Session ids are bearer tokens: the export URL holds one, the access log must not.
    for name in ("uvicorn.access", "uvicorn.error"):
        logging.getLogger(name).addFilter(RedactSessions())
    _log_to_stderr(s.log_level)
    server = uvicorn.Server(config)
    try:
        server.run(sockets=[sock])
    except KeyboardInterrupt:
        pass
    finally:
        sock.close()
    return 0


def _log_to_stderr(level: str) -> None:
    """The lab's own log ("session #12 created", modules skipped, checkpoints) beside uvicorn's:
    without a handler, Python drops everything under a warning."""
    from .security import RedactSessions

    log = logging.getLogger("vcl")
    if not log.handlers:
        handler = logging.StreamHandler()
        handler.setFormatter(logging.Formatter("%(levelname)s:     %(name)s: %(message)s"))
        handler.addFilter(RedactSessions())
        log.addHandler(handler)
        log.propagate = False
    log.setLevel(level.upper())


def add_serve_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``python -m vcl.web.server`` (tests start the server this way)."""
    parser.add_argument("--host", default=None, help="default: VCL_HOST, else 127.0.0.1")
    parser.add_argument("--port", type=int, default=None,
                        help="default: VCL_PORT, else 8000; 0 lets the system choose")
    parser.add_argument("--plugins", metavar="DIR", action="append", default=[], type=Path)
    parser.add_argument("--grace-period", type=float, default=None, metavar="SECONDS")
    parser.add_argument("--lock", metavar="KEY=VALUE", action="append", default=[],
                        help="mode=manual, plant=NAME, controller=NAME, plant_params=true, ...")
    parser.add_argument("--labs", metavar="DIR", type=Path, default=None,
                        help="serve every lab file (*.toml) of DIR at /lab/NAME/")
    parser.add_argument("--redis", metavar="URL", default=None,
                        help="checkpoint sessions in Redis (default: VCL_REDIS, else none)")


def settings_from_args(args: argparse.Namespace, locks: object | None = None) -> object:
    """A `Settings` from the options; anything not given comes from ``VCL_*`` variables.

    ``locks``: the `Locks` already parsed from ``--lock`` (``vcl serve`` explains a bad one in
    its own words); else ``--lock`` is read here.
    """
    from ..settings import Locks, Settings

    fields: dict[str, object] = {}
    if args.host is not None:
        fields["host"] = args.host
    if args.port is not None:
        fields["port"] = args.port
    if args.plugins:
        fields["plugins"] = list(args.plugins)
    if args.grace_period is not None:
        fields["grace_period"] = args.grace_period
    if getattr(args, "labs", None) is not None:
        fields["labs"] = args.labs
    if getattr(args, "redis", None) is not None:
        fields["redis"] = args.redis
    if locks is not None:
        fields["locks"] = locks
    elif args.lock:
        locks = {}
        for item in args.lock:
            key, _, value = item.partition("=")
            locks[key.strip()] = value.strip() or "true"
        fields["locks"] = Locks.model_validate(locks)
    return Settings(**fields)


def main(argv: list[str] | None = None) -> int:
    # SIGUSR1 writes every thread's stack to stderr: how a hung server is diagnosed
    # (vcl.launch sends it to a server that does not answer).
    if hasattr(signal, "SIGUSR1"):
        faulthandler.register(signal.SIGUSR1, all_threads=True)
    parser = argparse.ArgumentParser(prog="python -m vcl.web.server", description=__doc__)
    add_serve_arguments(parser)
    args = parser.parse_args(argv)
    try:
        settings = settings_from_args(args)
    except ValueError as exc:  # pydantic's ValidationError is a ValueError
        print(f"vcl: {exc}".splitlines()[0] + " " + str(exc).splitlines()[-1].strip(),
              file=sys.stderr)
        return 2
    return serve(settings)


if __name__ == "__main__":
    sys.exit(main())
