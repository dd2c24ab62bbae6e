"""``vcl bench``: how fast the lab is (see `vcl.bench` for what each figure means)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from typing import Any

from ..bench_docs import machine

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "bench",
        help="measure step cost, real-time factor, sessions per process and update delay",
        description="Benchmark DC motor + PID: the cost of one RK4 step, the real-time factor "
        "of one session, how many websocket sessions one server process keeps at real time "
        "(1 ms steps, 20 frames a second), the delay from a parameter change to the first "
        "frame showing it, and the time of one analysis.",
    )
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--quick", action="store_true", help="a short run (less precise)")
    p.add_argument("--no-server", action="store_true",
                   help="skip the benchmarks that start a server")
    p.add_argument("--ladder", metavar="N,N,...", default=None,
                   help="numbers of concurrent clients to try (default 25,50,100,150,...)")
    p.add_argument("--docs", action="store_true",
                   help="rewrite the figures blocks of docs/*.md from the runs kept in "
                   "docs/figures/*.json (`vcl bench ... --json > docs/figures/NAME.json`)")
    p.add_argument("--workers", type=_positive(int), default=1, metavar="N",
                   help="measure `vcl serve --workers N` (HAProxy in front of N processes) "
                   "instead of one process; needs haproxy")
    m = p.add_argument_group(
        "memory and fair shares",
        "Either mode runs on its own (not with the figures above), on a new server.")
    m.add_argument("--soak", action="store_true",
                   help="sessions at real time for minutes: the server's memory growth beyond "
                   "the recorded history, frame gaps, real-time factor")
    m.add_argument("--soak-sessions", type=_positive(int), default=None, metavar="N",
                   help="sessions of the soak (default 100)")
    m.add_argument("--soak-minutes", type=_positive(float), default=None, metavar="M",
                   help="minutes the soak is measured, after its warm-up (default 10)")
    m.add_argument("--abuse", action="store_true",
                   help="victims' real-time factor and frame gaps while one abuser floods "
                   "history requests, reads nothing, churns connections or runs six sessions "
                   "as fast as possible")
    m.add_argument("--abuse-victims", type=_positive(int), default=None, metavar="N",
                   help="sessions at real time during the abuse (default 50)")
    m.add_argument("--abuse-seconds", type=_positive(float), default=None, metavar="S",
                   help="seconds each abuse scenario is measured (default 10)")
    m.add_argument("--abuse-scenarios", metavar="NAME,...", default=None,
                   help="only these of flood, slow_reader, churn, fast (default: all)")
    m.add_argument("--lecture", action="store_true",
                   help="one broadcast followed by a class beside other sessions: frame "
                   "rates, the followers' delay behind the instructor, the others' real-time "
                   "factor (docs/user-guide.md)")
    m.add_argument("--lecture-followers", type=_positive(int), default=300, metavar="N",
                   help="followers of the lecture (default 300)")
    m.add_argument("--lecture-others", type=int, default=50, metavar="N",
                   help="other sessions running meanwhile (default 50)")
    m.add_argument("--lecture-seconds", type=_positive(float), default=10.0, metavar="S",
                   help="seconds measured (default 10)")
    m.add_argument("--redraw", action="store_true",
                   help="the live chart's redraw time with a full 20 000-row buffer, in "
                   "headless Chromium (needs playwright: pip install 'vcl[test]')")
    m.add_argument("--redraw-runs", type=_positive(int), default=5, metavar="N",
                   help="fresh pages the redraw is measured on (default 5)")
    m.add_argument("--churn-connections", type=_positive(int), default=None, metavar="N",
                   help="connections the churn scenario opens and closes (default 1000)")
    m.add_argument("--swarm", action="store_true",
                   help="the robot swarm's build time, instructions per step and real-time "
                   "factor per number of robots, and the largest number kept at real time "
                   "(each --swarm-X is python -m vcl.bench_swarm's --X)")
    m.add_argument("--swarm-n", default="10,50,100", metavar="N,...",
                   help="with --swarm: numbers of robots (default 10,50,100)")
    m.add_argument("--swarm-avoid", default="2,0", metavar="K,...",
                   help="with --swarm: avoidance switches (flocking's avoid; default 2,0: "
                   "smooth, none)")
    m.add_argument("--swarm-shape", type=int, default=None, metavar="K",
                   help="with --swarm: the formation (0 V, 1 abreast, 2 grid, 3 ring; default "
                   "the law's V)")
    m.add_argument("--swarm-fixed", action="store_true",
                   help="with --swarm: a non-rotating formation")
    m.add_argument("--swarm-settle", type=float, default=1.0, metavar="S",
                   help="with --swarm: simulated seconds run before each measured stretch "
                   "(default 1)")
    m.add_argument("--swarm-runs", type=_positive(int), default=3, metavar="N",
                   help="with --swarm: measured stretches per number of robots (default 3)")
    m.add_argument("--swarm-browser", type=int, default=0, metavar="N",
                   help="with --swarm: also the arena's frames per second with N robots in "
                   "headless Chromium (needs playwright)")
    m.add_argument("--swarm-tab", default=None, metavar="TAB",
                   help="with --swarm-browser: the page's tab shown while the arena is timed")
    m.add_argument("--engine", action="store_true",
                   help="one period of DC motor + PID in the engine: the whole period, its "
                   "compiled function through the buffer and through DM, and a call per "
                   "session against one mapped call over 100 sessions (no server)")
    m.add_argument("--mpc", action="store_true",
                   help="one MPC sample on the CSTR (unconstrained, constrained, with soft "
                   "output bounds) and the Table 4-1 replication's time")
    m.add_argument("--mpc-no-replication", action="store_true",
                   help="with --mpc: skip the replication (about a minute)")


def _positive(kind: type) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, not {text!r}") from None
        if not value > 0:
            raise argparse.ArgumentTypeError(f"must be positive, not {text}")
        return value
    return parse


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from ..bench import BenchConfig, format_report, run_all
    from ._common import CommandError

    cfg = BenchConfig.quick() if args.quick else BenchConfig()
    if args.ladder:
        try:
            ladder = tuple(int(x) for x in args.ladder.split(","))
        except ValueError:
            raise CommandError(f"--ladder {args.ladder!r}: expected numbers such as 25,50,100"
                               ) from None
        if not ladder or min(ladder) < 1:
            raise CommandError("--ladder: numbers of clients must be at least 1")
        cfg = replace(cfg, ladder=ladder)
    cfg = replace(cfg, workers=args.workers)

    def progress(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    if args.docs:
        from ..bench_docs import update_docs

        for path in update_docs():
            print(f"rewrote the figures of {path}")
        return 0
    if args.mpc:
        return _mpc(args, progress)
    if args.engine:
        from ..bench_engine import engine_bench, format_engine

        res = engine_bench(repeats=3 if args.quick else 7, progress=progress)
        out = {"engine": res.as_dict(), "machine": machine()}
        print(json.dumps(out, indent=2) if args.json else format_engine(res))
        return 0
    if args.swarm:
        from ..bench_swarm import main as swarm_main

        return swarm_main(swarm_argv(args))
    if args.redraw:
        return _redraw(args, progress)
    if args.lecture:
        from ..bench_lecture import format_lecture, lecture_bench

        res = lecture_bench(args.lecture_followers, max(args.lecture_others, 0),
                            args.lecture_seconds, progress=progress)
        out = {"lecture": res.as_dict(), "machine": machine()}
        print(json.dumps(out, indent=2) if args.json else format_lecture(res))
        return 0
    if args.soak or args.abuse:
        return _modes(args, cfg, progress)
    rep = run_all(cfg, server=not args.no_server, progress=progress)
    if args.json:
        print(json.dumps(rep.as_dict() | {"workers": cfg.workers}, indent=2))
    else:
        print(format_report(rep, cfg))
    return 0


def swarm_argv(args: argparse.Namespace) -> list[str]:
    """``python -m vcl.bench_swarm``'s arguments for ``vcl bench --swarm``'s ``--swarm-*``."""
    out = ["--n", args.swarm_n, "--avoid", args.swarm_avoid, "--settle", repr(args.swarm_settle),
           "--runs", str(args.swarm_runs), "--browser", str(args.swarm_browser)]
    if args.swarm_shape is not None:
        out += ["--shape", str(args.swarm_shape)]
    if args.swarm_fixed:
        out.append("--fixed")
    if args.swarm_tab:
        out += ["--tab", args.swarm_tab]
    return out + (["--json"] if args.json else [])


def _mpc(args: argparse.Namespace, progress: Callable[[str], None]) -> int:
    from ..controllers.mpc.bench import format_mpc, mpc_bench

    res = mpc_bench(replication=not args.mpc_no_replication, quick=args.quick,
                    progress=progress)
    out = {"mpc": res.as_dict(), "machine": machine()}
    print(json.dumps(out, indent=2) if args.json else format_mpc(res))
    return 0


def _redraw(args: argparse.Namespace, progress: Callable[[str], None]) -> int:
    from ._common import CommandError

    try:
        from ..bench_redraw import format_redraw, redraw

        res = redraw(runs=args.redraw_runs, progress=progress)
    except ImportError as exc:
        raise CommandError(f"--redraw needs playwright ({exc}): pip install 'vcl[test]'"
                           ) from None
    out = {"redraw": res.as_dict(), "machine": machine()}
    print(json.dumps(out, indent=2) if args.json else format_redraw(res))
    return 0


def _modes(args: argparse.Namespace, cfg: Any, progress: Callable[[str], None]) -> int:
    from dataclasses import replace

    from ..bench import ABUSES, abuse, format_abuse, format_soak, soak
    from ._common import CommandError

    given = {"soak_sessions": args.soak_sessions, "soak_minutes": args.soak_minutes,
             "abuse_victims": args.abuse_victims, "abuse_window": args.abuse_seconds,
             "churn_connections": args.churn_connections}
    cfg = replace(cfg, **{k: v for k, v in given.items() if v is not None})
    out: dict[str, Any] = {}
    text = []
    if args.soak:
        progress(f"soak: {cfg.soak_sessions} sessions for {cfg.soak_minutes:g} min ...")
        res = soak(cfg, progress)
        out["soak"] = res.as_dict()
        text.append(format_soak(res))
    if args.abuse:
        names = tuple(ABUSES)
        if args.abuse_scenarios:
            names = tuple(x.strip() for x in args.abuse_scenarios.split(",") if x.strip())
            bad = [x for x in names if x not in ABUSES]
            if bad or not names:
                raise CommandError(f"--abuse-scenarios: unknown {', '.join(bad) or 'none'}; "
                                   f"known: {', '.join(ABUSES)}")
        progress(f"abuse: {cfg.abuse_victims} victims, {cfg.abuse_window:g} s a scenario ...")
        ab = abuse(cfg, progress, names)
        out["abuse"] = ab.as_dict()
        text.append(format_abuse(ab))
    out["machine"] = machine()
    print(json.dumps(out, indent=2) if args.json else "\n\n".join(text))
    return 0
