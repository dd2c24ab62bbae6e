"""``vcl serve``: start the lab in the browser (the server is `vcl.web.server.serve`)."""

from __future__ import annotations

import argparse
import errno
import os
import socket
from pathlib import Path

from ._common import CommandError, add_plugins_option

__all__ = ["add_parser", "run", "parse_locks"]

LOCK_HELP = (
    "fix part of the lab for students (repeatable): mode=manual|auto, plant=NAME, "
    "controller=NAME, plant_params=true, controller_params=true, pairing=true"
)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "serve",
        help="start the lab at http://HOST:PORT",
        description="Start the virtual control lab. Open the printed address in a browser; "
        "each browser tab gets its own live simulation.",
    )
    # No argparse defaults: an option not given leaves the setting to VCL_HOST / VCL_PORT.
    p.add_argument("--host", default=None,
                   help="address to listen on (default: VCL_HOST, else 127.0.0.1)")
    p.add_argument("--port", type=int, default=None,
                   help="port to listen on (default: VCL_PORT, else 8000; 0 picks a free one)")
    add_plugins_option(p)
    p.add_argument("--lock", metavar="KEY=VALUE", action="append", default=[], help=LOCK_HELP)
    p.add_argument("--labs", metavar="DIR", type=Path, default=None,
                   help="serve every lab file (*.toml) of DIR at /lab/NAME/, with a start "
                   "page at / that lists them (see docs/instructors.md; `vcl lab new` writes "
                   "an example)")
    p.add_argument("--grace-period", type=float, default=None, metavar="SECONDS",
                   help="how long a closed tab's session is kept for a reload (default 60)")
    p.add_argument("--workers", metavar="N", nargs="?", default="1", const="auto",
                   type=_workers,
                   help="worker processes behind HAProxy on the one port (an integer; "
                   "'auto', or the option alone: one per core); without it one process, "
                   "no other service needed; see docs/deploy.md")
    p.add_argument("--redis", metavar="URL", default=None,
                   help="checkpoint every session in Redis (redis://HOST:PORT/DB), so that a "
                   "reload finds it on any worker or host (docs/deploy.md; default: VCL_REDIS, "
                   "else none)")


def _workers(text: str) -> int:
    if text == "auto":
        return os.cpu_count() or 1
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: a number of workers, or 'auto'") from None
    if not 1 <= n <= 64:
        raise argparse.ArgumentTypeError(f"{n}: between 1 and 64 workers")
    return n


def _forwarded(args: argparse.Namespace) -> list[str]:
    """The options every worker of ``--workers N`` gets (all but the address and N)."""
    out: list[str] = []
    for folder in args.plugins:
        out += ["--plugins", str(folder)]
    for item in args.lock:
        out += ["--lock", item]
    for flag, value in (("--labs", args.labs), ("--grace-period", args.grace_period),
                        ("--redis", args.redis)):
        if value is not None:
            out += [flag, str(value)]
    return out


def parse_locks(items: list[str]) -> dict[str, str]:
    """``["mode=manual", ...]`` -> ``{"mode": "manual"}``; the server's `Locks` validates it."""
    out: dict[str, str] = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not key.strip():
            raise CommandError(f"--lock {item!r}: expected KEY=VALUE ({LOCK_HELP})")
        out[key.strip()] = value.strip() if eq else "true"  # a bare KEY switches a lock on
    return out


def _locks(model: type, values: dict[str, str]) -> object:
    """Validate ``--lock`` items; an unknown key is named as a --lock with the valid keys."""
    from pydantic import ValidationError

    unknown = [k for k in values if k not in model.model_fields]
    if unknown:
        raise CommandError(f"--lock {unknown[0]}={values[unknown[0]]}: unknown lock "
                           f"{unknown[0]!r}; valid keys: {', '.join(model.model_fields)}")
    try:
        return model.model_validate(values)
    except ValidationError as exc:
        err = exc.errors()[0]
        key = ".".join(str(p) for p in err["loc"])
        item = f"{key}={values.get(key, '')}"
        raise CommandError(f"--lock {item}: {err['msg']} ({LOCK_HELP})") from None


def _check_port_free(host: str, port: int) -> None:
    # uvicorn reports a busy port with a traceback-like log; say it in one line first.
    if port == 0:
        return
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        # As the server binds: a port whose last server was killed a moment ago (connections in
        # TIME_WAIT) is free for it, while one that another process listens on is not.
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise CommandError(f"port {port} on {host} is already in use; "
                                   "choose another with --port") from None
            raise CommandError(f"cannot listen on {host}:{port}: {exc.strerror}") from None


def run(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from ..settings import Locks

    if args.port is not None and not 0 <= args.port <= 65535:
        raise CommandError(f"--port {args.port}: must lie in 0..65535")
    for folder in args.plugins:
        if not folder.is_dir():
            raise CommandError(f"--plugins {folder}: no such folder")
    if args.labs is not None and not args.labs.is_dir():
        raise CommandError(f"--labs {args.labs}: no such folder")
    if args.labs is not None and args.lock:
        # One way of fixing a lab, not two: a --lock is a lab of its own.
        raise CommandError("--lock and --labs do not go together: write the locks into the "
                           "lab files (docs/instructors.md)")
    from ..web.server import serve, settings_from_args

    try:
        # Only what was given on the command line: the rest comes from VCL_* variables.
        locks = _locks(Locks, parse_locks(args.lock)) if args.lock else None
        settings = settings_from_args(args, locks)
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err["loc"])
        flag = "--lock " if where.startswith(tuple(Locks.model_fields)) else "--"
        raise CommandError(f"{flag}{where}: {err['msg']}") from None
    _check_port_free(settings.host, settings.port)  # type: ignore[attr-defined]
    if args.workers > 1:
        from ..cluster.haproxy import find_haproxy
        from ..cluster.workers import serve_workers

        if find_haproxy() is None:
            raise CommandError(f"--workers {args.workers} runs the workers behind HAProxy, "
                               "which is not installed (Debian: apt-get install haproxy); "
                               "or leave --workers out for one process")
        if settings.port == 0:  # type: ignore[attr-defined]
            raise CommandError("--workers needs a fixed --port (HAProxy listens on it)")
        return serve_workers(settings.host, settings.port, args.workers,  # type: ignore[attr-defined]
                             _forwarded(args), settings.redis)  # type: ignore[attr-defined]
    result = serve(settings)
    return int(result or 0)
