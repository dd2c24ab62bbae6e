"""``vcl haproxy --bind :80 --server 10.0.0.2:8000 --server 10.0.0.3:8000``: the HAProxy
configuration that puts several ``vcl serve`` hosts behind one address (docs/deploy.md)."""

from __future__ import annotations

import argparse

from ._common import CommandError

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "haproxy",
        help="print the HAProxy configuration for several vcl serve hosts",
        description="Print haproxy.cfg for a class spread over several hosts: each runs "
        "`vcl serve --host 0.0.0.0 --port PORT --redis URL` with the same Redis, HAProxy "
        "listens on --bind, sticks each browser to one host by a cookie, and sends the "
        "students of a host that is down to another, where Redis brings their sessions back.",
    )
    p.add_argument("--bind", default="0.0.0.0:80", metavar="HOST:PORT",
                   help="where HAProxy listens (default 0.0.0.0:80)")
    p.add_argument("--server", action="append", default=[], metavar="HOST:PORT",
                   required=True, help="a vcl serve host (repeat for each)")
    p.add_argument("--maxconn", type=int, default=4096,
                   help="connections HAProxy accepts at once (default 4096)")
    p.add_argument("--daemon", action="store_true",
                   help="HAProxy runs in the background (a service manager usually wants not)")


def run(args: argparse.Namespace) -> int:
    from ..cluster.haproxy import render_config

    try:
        print(render_config(args.bind, args.server, args.maxconn, foreground=not args.daemon),
              end="")
    except ValueError as exc:
        raise CommandError(str(exc)) from None
    return 0
