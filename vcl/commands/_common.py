"""Helpers shared by the CLI commands (not a command: the name starts with ``_``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..registry import Registry

__all__ = ["CommandError", "add_plugins_option", "registry_from_args"]


class CommandError(Exception):
    """Bad input to a command; ``vcl.cli.main`` prints it on one line and exits with status 2."""


def add_configuration_options(parser: argparse.ArgumentParser, mode_help: str,
                              bias_help: str) -> None:
    """--plant, --controller, --mode, --pv, --set, --bias and --dt, shared by `vcl run` and
    `vcl analyse` so that one configuration means the same to both (read by
    `vcl.commands.run.build_simulation`)."""
    from ..engine import EngineSettings

    parser.add_argument("--plant", default="dc_motor", help="plant module (default dc_motor)")
    parser.add_argument("--controller", default="pid", help="controller module (default pid)")
    parser.add_argument("--mode", choices=("manual", "auto"), default="manual", help=mode_help)
    parser.add_argument("--pv", action="append", default=[], metavar="[MV=]PV",
                        help="process variable each MV controls, e.g. omega or q1=h2")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="sets",
                        help="set a plant or controller parameter (plant.NAME or "
                        "controller.NAME when both have it); repeatable")
    parser.add_argument("--bias", action="append", default=[], metavar="[MV=]VALUE",
                        help=bias_help)
    parser.add_argument("--dt", type=float, default=EngineSettings.dt,
                        help=f"RK step in seconds (default {EngineSettings.dt:g}); the PID's "
                        "derivative filter is never faster than two steps")


def write_out(text: str, out: Path | None) -> None:
    """``text`` to the file ``out`` (an ``--out`` option), or to stdout without one."""
    if out is None:
        sys.stdout.write(text)
        return
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise CommandError(f"--out {out}: {exc.strerror}") from None


def add_plugins_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--plugins",
        metavar="DIR",
        action="append",
        default=[],
        type=Path,
        help="also load plant and controller modules from DIR (repeatable)",
    )


def registry_from_args(args: argparse.Namespace) -> Registry:
    """A fresh registry: built-ins, entry points and the ``--plugins`` folders."""
    return Registry.discover(getattr(args, "plugins", []) or [])
