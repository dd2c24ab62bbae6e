"""``vcl replicate pi2 [--out DIR]``: regenerate Table 3-1 from our own optimiser (seed 3.3);
``vcl replicate mpc [--plant FILE.toml] [--json]``: classify the 48 variants of Table 4-1;
``vcl replicate swarm [--json]``: Table 5-1's scenario in the four avoidance cases and with a
stopped follower (seed 5.4)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

__all__ = ["add_parser", "out_dir", "run"]

TARGETS = ("pi2", "mpc", "swarm")


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "replicate",
        help="regenerate a table of the seed (pi2: Table 3-1; mpc: Table 4-1; swarm: "
        "Table 5-1's scenario)",
        description="pi2: sweep theta/tau over log-spaced ratios in [0.1, 50], find the "
        "ITAE-optimal PI² tuning of each scheme at each ratio on all cores, fit the correlations "
        "as chapter 3 does, and write a report (coefficients.md, optimal.csv, figures) to DIR. "
        "mpc: simulate the 48 variants of Table 4-1 on the seed's CSTR and Rawlings plant C "
        "(or --plant FILE.toml), each with an exact model and a 20 %% input-gain mismatch, "
        "classify tracking and disturbance rejection, and write a report beside the table. "
        "swarm: run Table 5-1's three robots without avoidance, with the switches (5-72), "
        "(5-74) and a hard switch at R, and with robot 2 stopped for 3 s at t = 5 s; write the "
        "distance and control graphs and the claims, case by case.",
    )
    p.add_argument("target", choices=TARGETS, help="what to replicate")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="report folder (default: ./replication-<target>, e.g. ./replication-pi2)")
    p.add_argument("--points", type=int, default=30, help="ratios per scheme (>= 25; default 30)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--plant", type=Path, action="append", default=None, metavar="FILE.toml",
                   help="mpc: a discrete linear plant file instead of the CSTR and plant C "
                   "(repeatable)")
    p.add_argument("--json", action="store_true",
                   help="mpc: print one JSON object per row and model on stdout; swarm: per "
                   "case the closest approach (distance, pair, time), whether it fell below r, "
                   "and the peak abs(v2) and abs(dv2/dt) per robot")


def out_dir(args: argparse.Namespace) -> Path:
    """``--out``, or ./replication-<target> in the working folder when it is not given."""
    return args.out if args.out is not None else Path(f"replication-{args.target}")


def run(args: argparse.Namespace) -> int:
    if args.target == "mpc":
        return run_mpc(args)
    if args.target == "swarm":
        return run_swarm(args)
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


def run_mpc(args: argparse.Namespace) -> int:
    """Table 4-1: every variant x (exact, mismatch) x plant, then the report."""
    import json

    from ..controllers.mpc.replicate import case_from_toml, run_all, write_report

    try:
        cases = [case_from_toml(p) for p in args.plant] if args.plant else ["cstr", "plant_c"]
    except ValueError as exc:  # a malformed or continuous plant file, named with its line
        print(f"vcl replicate: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    verdicts = run_all(cases, workers=args.workers, progress=not args.no_progress)
    seconds = time.perf_counter() - t0
    if args.json:
        for v in verdicts:
            print(json.dumps({"row": v.row, "method": v.method, "state": v.state,
                              "output": v.output, "estimator": v.estimator, "plant": v.plant,
                              "model": v.model, "tracking": v.tracking,
                              "disturbances": v.disturbances, "stable": v.stable,
                              "table": [v.table_tracking, v.table_disturbances],
                              "agrees": v.agrees}))
    out = out_dir(args)
    custom = {c.name: c for c in cases if not isinstance(c, str)}
    report = write_report(verdicts, out, seconds, custom or None)
    agree = sum(v.agrees for v in verdicts)
    print(f"{len(verdicts)} classifications ({agree} as in Table 4-1) in {seconds:.1f} s; "
          f"report {report}", file=sys.stderr if args.json else sys.stdout)
    return 0


def run_swarm(args: argparse.Namespace) -> int:
    """Table 5-1's scenario, five cases, then the report."""
    import json

    from ..controllers.flocking.replicate import run_all, summary, write_report

    t0 = time.perf_counter()
    results = run_all()
    seconds = time.perf_counter() - t0
    if args.json:
        for r in results:
            print(json.dumps(summary(r)))
    out = out_dir(args)
    write_report(results, out)
    print(f"{len(results)} cases in {seconds:.1f} s; report in {out}",
          file=sys.stderr if args.json else sys.stdout)
    return 0
