"""``vcl replicate pi2 [--out DIR]``: regenerate Table 3-1 from our own optimiser (seed 3.3)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

__all__ = ["add_parser", "out_dir", "run"]

TARGETS = ("pi2",)


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "replicate",
        help="regenerate a table of the seed from our own optimiser (pi2: Table 3-1)",
        description="Sweep theta/tau over log-spaced ratios in [0.1, 50], find the ITAE-optimal "
        "PI² tuning of each scheme at each ratio on all cores, fit the correlations as chapter 3 "
        "does, and write a report (coefficients.md, optimal.csv, figures) to DIR.",
    )
    p.add_argument("target", choices=TARGETS, help="what to replicate")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="report folder (default: ./replication-<target>, e.g. ./replication-pi2)")
    p.add_argument("--points", type=int, default=30, help="ratios per scheme (>= 25; default 30)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def out_dir(args: argparse.Namespace) -> Path:
    """``--out``, or ./replication-<target> in the working folder when it is not given."""
    return args.out if args.out is not None else Path(f"replication-{args.target}")


def run(args: argparse.Namespace) -> int:
    from ..controllers.pi2.replicate import run_sweep, write_report

    if args.points < 2:
        print("vcl replicate: --points must be at least 2", file=sys.stderr)
        return 2
    out = out_dir(args)
    t0 = time.perf_counter()
    points = run_sweep(n=args.points, workers=args.workers, progress=not args.no_progress)
    sweep = time.perf_counter() - t0
    write_report(points, out, sweep)
    total = time.perf_counter() - t0
    print(f"{len(points)} optimal tunings; report in {out}")
    print(f"sweep {sweep:.1f} s, total {total:.1f} s")
    return 0
