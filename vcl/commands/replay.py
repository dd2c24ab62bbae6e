"""``vcl replay RUN``: a run file (or an export, which carries one) replayed headless.

The run's start and every recorded change are made again at their steps (`vcl.recording`), so
the samples written by ``--out`` are the original export's.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ._common import CommandError, add_plugins_option, registry_from_args, write_out

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "replay", help="replay a run file or an export, write its samples (docs/user-guide.md)",
        description="Replay a run saved from the page (Save run, a JSON run file) or an "
        "export (CSV or ASCII: it carries its run file): the same start and the same changes "
        "at the same steps, so the samples are the original's. Writes the export as vcl run "
        "does.")
    p.add_argument("file", type=Path, metavar="RUN", help="a run file (.json) or an export")
    p.add_argument("--format", choices=("csv", "ascii"), default="csv",
                   help="csv (default) or ascii (fixed-width text columns)")
    p.add_argument("--out", "-o", type=Path, default=None,
                   help="write the export here (default: standard output)")
    p.add_argument("--list", action="store_true",
                   help="list the run's changes instead of replaying it")
    add_plugins_option(p)


def run(args: argparse.Namespace) -> int:
    from .. import export
    from ..engine import Diverged
    from ..recording import Player, RunFileError, load_run

    try:
        text = args.file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CommandError(f"{args.file}: cannot be read ({exc})") from None
    try:
        rf = load_run(text, str(args.file))
    except RunFileError as exc:
        raise CommandError(str(exc)) from None
    if args.list:
        print(f"{args.file}: {rf.start.plant} with {rf.start.controller}, "
              f"{len(rf.events)} changes, ends at t = {rf.end_t:.6g} s")
        for ev in rf.events:
            what = ev.model_dump(exclude={"k", "t", "kind", "after_sample"})
            print(f"  t = {ev.t:.6g} s (step {ev.k}): {ev.kind} {what}")
        return 0
    try:
        player = Player(rf, registry_from_args(args))
        player.finish()
    except RunFileError as exc:
        raise CommandError(str(exc)) from None
    except Diverged as exc:
        # The recorded run stopped there too: its samples before the blow-up are the export.
        print(f"vcl replay: the run diverged, as the recorded one did: {exc}", file=sys.stderr)
    sim = player.sim
    out = export.to_ascii(sim) if args.format == "ascii" else export.to_csv(sim)
    write_out(out, args.out)
    if args.out is not None:
        print(f"replayed {len(rf.events)} changes to t = {sim.t:.6g} s: "
              f"{sim.history.rows} samples written to {args.out}", file=sys.stderr)
    return 0
