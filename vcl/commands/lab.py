"""``vcl lab``: write an example lab file (``vcl lab new``), or check one (``vcl lab check``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ._common import CommandError, add_plugins_option, registry_from_args

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "lab", help="write or check a lab file (docs/instructors.md)",
        description="Lab files fix what students start with and may change; serve a folder of "
        "them with `vcl serve --labs DIR`.")
    sub = p.add_subparsers(dest="lab_command", metavar="ACTION", required=True)
    new = sub.add_parser("new", help="write a commented example lab file",
                         description="Write a commented example lab (a PI² homework on a "
                         "plant with dead time) to FILE, to edit.")
    new.add_argument("file", type=Path, metavar="FILE", help="where to write it (*.toml)")
    new.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    check = sub.add_parser("check", help="check lab files as the server would",
                           description="Check lab files against the registered modules; "
                           "each problem is printed with its file, line and key.")
    check.add_argument("files", type=Path, nargs="+", metavar="FILE")
    add_plugins_option(check)


def run(args: argparse.Namespace) -> int:
    if args.lab_command == "new":
        from ..labs.example import EXAMPLE

        path: Path = args.file
        if path.suffix != ".toml":
            raise CommandError(f"{path}: a lab file's name ends in .toml (its stem is its "
                               "address: /lab/<stem>/)")
        if path.exists() and not args.force:
            raise CommandError(f"{path} exists already; give --force to overwrite it")
        path.write_text(EXAMPLE, encoding="utf-8")
        print(f"wrote {path}: edit it, then `vcl serve --labs {path.parent}` serves it at "
              f"/lab/{path.stem}/")
        return 0
    from ..labs import LabError, load_lab

    registry = registry_from_args(args)
    bad = 0
    for path in args.files:
        try:
            lab = load_lab(path, registry)
        except LabError as exc:
            bad += 1
            for problem in exc.problems:
                print(problem, file=sys.stderr)
            continue
        print(f"{path}: ok ({lab.title!r}, served at /lab/{lab.name}/)")
    return 1 if bad else 0
