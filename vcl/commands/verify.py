"""``vcl verify EXPORT``: did a handed-in export come unmodified from this server?"""

from __future__ import annotations

import argparse
from pathlib import Path

from ._common import CommandError

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "verify", help="check the signature of exported runs (docs/instructors.md)",
        description="Check that each export was written by the VCL server whose secret is "
        "in this user's configuration folder (VCL_SECRET_FILE elsewhere) and not changed "
        "since. Exit status 0 when every file is, 1 otherwise.")
    p.add_argument("files", type=Path, nargs="+", metavar="EXPORT")


def run(args: argparse.Namespace) -> int:
    from ..labs.signing import load_secret, secret_path, verify

    path = secret_path()
    try:
        secret = load_secret(path, create=False)
    except FileNotFoundError:
        raise CommandError(f"no server secret at {path}: run vcl verify as the user (and on "
                           "the machine) that ran vcl serve, or set VCL_SECRET_FILE") from None
    bad = 0
    for file in args.files:
        try:
            text = file.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            print(f"{file}: cannot be read ({exc})")
            bad += 1
            continue
        v = verify(text, secret)
        lab = f"; lab {v.lab}" + (f", file sha256 {v.lab_sha256}" if v.lab_sha256 else "") \
            if v.lab else ""
        who = f"; student {v.student}" if v.student else ""
        print(f"{file}: {'OK' if v.ok else 'NOT VERIFIED'}: {v.reason}{lab}{who}")
        bad += not v.ok
    return 1 if bad else 0
