"""The figures docs/ quotes from `vcl bench`, kept as the JSON of the run that measured them.

A run is kept by ``vcl bench ... --json > docs/figures/NAME.json``; a Markdown file quotes it in
a block::

    <!-- figures NAME -->
    ...the table, written by `vcl bench --docs`...
    <!-- /figures -->

`render` turns a kept run into its table, `update_docs` rewrites every block from its file,
and tests/test_docs_figures.py fails when a block differs from what its file renders, so a
figure in the docs is always the figure a run measured, with the commit, date and load of
that run beside it.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["machine", "render", "blocks", "update_docs", "FIGURES", "DOCS"]

DOCS = Path(__file__).resolve().parent.parent / "docs"
FIGURES = DOCS / "figures"

_BLOCK = re.compile(r"(<!-- figures (?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- /figures -->)",
                    re.S)

MIB = 2**20


def machine() -> dict[str, Any]:
    """Where and when a run was measured: CPUs, Python, the commit, the date, the load."""
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).parent,
                                capture_output=True, text=True, timeout=5).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        commit = None
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = []
    return {"cpus": os.cpu_count(), "python": sys.version.split()[0], "commit": commit,
            "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d"), "load": load}


def _loads(xs: list[float] | None) -> str:
    return ", ".join(f"{x:g}" for x in xs or []) or "?"


def _stamp(d: dict[str, Any], what: str, before: list[float] | None = None) -> str:
    """Which run: the commit, the date, the CPUs and the load averages (1, 5, 15 min) when it
    ended (`machine` is taken as the JSON is written) and, where it was kept, before it."""
    m = d.get("machine", {})
    was = f"load {_loads(before)} before the run and " if before else "load "
    return (f"{what}, at commit {m.get('commit') or '?'} on {m.get('date') or '?'}: "
            f"{m.get('cpus', '?')} CPUs, {was}{_loads(m.get('load'))} at its end "
            "(1, 5, 15 min averages).")


def _table(head: tuple[str, ...], rows: list[tuple[str, ...]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _capacity(d: dict[str, Any]) -> str:
    workers = d.get("workers", 1)
    where = "one process" if workers == 1 else f"`vcl serve --workers {workers}` (HAProxy)"
    ladder = d.get("ladder") or []
    rows = [(str(p["clients"]), f"{p['median']:.3f}", f"{p['p10']:.3f}",
             f"{p['fps']:.1f}" if p.get("fps") is not None else "-",
             f"{p['gap_p99_ms']:.0f} ms" if p.get("gap_p99_ms") is not None else "-",
             f"{p['server_cpu']:.2f}" if p.get("server_cpu") is not None else "-",
             "yes" if p["ok"] else "**no**") for p in ladder]
    out = [_stamp(d, f"`vcl bench` against {where}"), "",
           _table(("sessions", "real time: median", "p10", "frames/s (median)",
                   "frame interval p99", "server CPU (s per s)", "p10 >= 0.95"), rows)]
    facts = [f"RK4 step of DC motor + PID through the engine: {d['step_us']['engine']:.2f} us "
             f"(compiled kernel alone {d['step_us']['kernel']:.2f} us); one session runs at "
             f"{d['realtime_factor']:.0f} x real time."]
    if d.get("sessions_at_realtime") is not None:
        facts.append(f"Sessions kept at real time: {d['sessions_at_realtime']} "
                     "(the largest step of the ladder whose 10th percentile kept 0.95).")
    if d.get("server_cpu_ms_per_session_second") is not None:
        facts.append(f"Server CPU per session-second: {d['server_cpu_ms_per_session_second']:.2f}"
                     f" ms, so a core to itself would hold about "
                     f"{d['sessions_per_dedicated_core']} sessions.")
    delay = d.get("delay_ms") or {}
    if delay.get("median") is not None:
        facts.append(f"From `set_params` to the first frame showing it: {delay['median']:.0f} ms "
                     f"median, {delay['max']:.0f} ms at most.")
    if d.get("server_error"):
        facts.append(f"The server part stopped early: {d['server_error']}.")
    return "\n".join(out) + "\n\n" + "\n".join(f"- {f}" for f in facts)


def _soak(d: dict[str, Any]) -> str:
    s = d["soak"]
    rows = [
        ("server RSS at start -> end", f"{s['rss_start'] / MIB:.1f} -> {s['rss_end'] / MIB:.1f}"
         f" MiB ({(s['rss_end'] - s['rss_start']) / MIB:+.1f})", ""),
        ("history recorded at start -> end", f"{s['history_start'] / MIB:.1f} -> "
         f"{s['history_end'] / MIB:.1f} MiB", ""),
        ("growth beyond the history", f"{s['excess_bytes'] / MIB:+.1f} MiB, "
         f"{s['growth_percent']:+.1f} % of the start", "< 5 %"),
        ("frame interval: largest, p99", f"{s['gap_max_ms']:.0f} ms, {s['gap_p99_ms']:.0f} ms",
         "none > 250 ms"),
        ("frame intervals over 250 ms", f"{s['gaps_over_250ms']}", ""),
        ("real-time factor: p10, median", f"{s['p10']:.3f}, {s['median']:.3f}", ">= 0.95"),
        ("server CPU", "-" if s["server_cpu"] is None else
         f"{s['server_cpu']:.2f} s per s "
         f"({s['server_cpu'] / (s['sessions'] * s['median']) * 1e3:.1f} ms per simulated "
         "session-second)", ""),
    ]
    what = f"`vcl bench --soak`: {s['sessions']} sessions for {s['seconds'] / 60:.1f} min"
    return (_stamp(d, what, s["load_before"]) + "\n\n"
            + _table(("figure", "measured", "target"), rows))


def _abuse(d: dict[str, Any]) -> str:
    a = d["abuse"]
    rows = []
    for name, s in a["scenarios"].items():
        rows.append((name.replace("_", " "), f"{s['p10']:.3f}" if s["ok"] or s["p10"] >= 0.95
                     else f"**{s['p10']:.3f}**", f"{s['gap_p99_ms']:.0f} ms",
                     f"{s['gap_max_ms']:.0f} ms", str(s["gaps_over_250ms"]),
                     f"{s['rss_before'] / MIB:.0f} -> {s['rss_peak'] / MIB:.0f} MiB"))
    what = f"`vcl bench --abuse`: {a['victims']} victims"
    return _stamp(d, what, a["load_before"]) + "\n\n" + _table(
        ("scenario", "victims p10", "gap p99", "gap max", "gaps > 250 ms",
         "server RSS before -> peak"), rows)


def _mpc(d: dict[str, Any]) -> str:
    m = d["mpc"]
    cpu = m.get("cpu_us") or [None] * 3
    rows = [(what, f"{m[key]:.0f} µs", "-" if c is None else f"{c:.0f} µs", target)
            for (what, key, target), c in zip((
                ("one unconstrained sample", "unconstrained_us", "<= 20 µs"),
                (f"one constrained sample ({m['active_bounds']} bounds active, "
                 f"{m['solver']})", "constrained_us", "<= 100 µs"),
                ("one sample with soft output bounds", "soft_outputs_us", ""),
            ), cpu, strict=True)]
    if m.get("replication_s") is not None:
        rows.append((f"the 48 x 2 x 2 replication on {m['workers']} processes",
                     f"{m['replication_s']:.1f} s", "", "< 2 min"))
    return _stamp(d, "`vcl bench --mpc` (CSTR, Np = 12, Nc = 3)") + "\n\n" + _table(
        ("figure", "median (wall clock)", "median (CPU)", "target"), rows)


def _engine(d: dict[str, Any]) -> str:
    e = d["engine"]
    n = e["sessions"]
    same = "the same numbers to the last bit"
    rows = [
        (f"a period of {e['steps']} steps (`Simulation.advance`)", f"{e['period_cpu_us']:.0f} µs",
         f"{e['period_us']:.0f} µs wall clock"),
        ("its compiled function, through its buffer (`vcl.compile.Evaluation`)",
         f"{e['buffer_us']:.0f} µs", f"{100 * e['casadi_share']:.0f} % of the period"),
        ("the same function through DM", f"{e['dm_us']:.0f} µs",
         same if e["identical"] else "DIFFERENT numbers"),
        (f"{n} sessions, a buffered call each", f"{e['per_session_us']:.0f} µs a session", ""),
        (f"{n} sessions, one call of CasADi's `map`", f"{e['mapped_us']:.0f} µs a session",
         (same if e["mapped_identical"] else "DIFFERENT numbers")
         + f"; {100 * (1 - e['mapped_us'] / e['per_session_us']):.0f} % less"),
    ]
    if e.get("together_us"):  # runs kept before batched stepping lack these
        rows += [
            (f"{n} sessions, a whole period each by itself", f"{e['alone_us']:.0f} µs a session",
             ""),
            (f"{n} sessions, a whole period together (`advance_together`)",
             f"{e['together_us']:.0f} µs a session",
             (same if e["together_identical"] else "DIFFERENT numbers")
             + f"; {e['alone_us'] / e['together_us']:.1f} x less"),
        ]
    if e.get("native_us"):  # runs kept before native code lack these
        rows += [
            ("the period's compiled function as native code (`vcl.native`)",
             f"{e['native_us']:.0f} µs", f"{e['buffer_us'] / e['native_us']:.1f} x less"),
            (f"{n} sessions, a whole period together on native code",
             f"{e['native_together_us']:.0f} µs a session",
             (same if e["native_identical"] else "DIFFERENT numbers")
             + f"; {e['alone_us'] / e['native_together_us']:.1f} x less than alone"),
        ]
    what = (f"`vcl bench --engine` (DC motor + PID in Auto, sine set point; CPU time, medians "
            f"of {e['repeats']}, compared figures timed in turn)")
    return _stamp(d, what) + "\n\n" + _table(("figure", "CPU", "note"), rows)


def _swarm(d: dict[str, Any]) -> str:
    law = d.get("law") or {}
    shape = ("V", "line abreast", "grid", "ring")[int(law.get("shape", 0))]
    turning = "non-rotating" if law.get("formation") == 0 else "turned by robot 1's heading"
    what = (f"`vcl bench --swarm` (flocking, {shape} formation {turning}, dt = 1 ms, measured "
            f"from t = {d.get('settle', 1.0):g} s, medians of {d.get('runs', 1)} stretches of 3 s)")
    avoid = ("none", "nonsmooth", "smooth", "hard switch")
    figs = d["engine"]
    rows = [(str(f["n"]), avoid[f["avoid"]], f"{f['realtime']:.2f}x", f"{f['realtime_cpu']:.2f}x",
             f"{f['instructions_per_step']:,}", f"{f['build_s']:.1f} s", f"{f['warm_s']:.1f} s")
            for f in figs]
    lines = [_stamp(d, what), "", _table(("robots", "avoidance", "real time (wall clock)",
                                          "per CPU second", "instructions a step", "build",
                                          "warm-up"), rows), ""]
    for a in sorted({f["avoid"] for f in figs}):
        mine = [f for f in figs if f["avoid"] == a]
        wall = [f["n"] for f in mine if f["realtime"] >= 1.0]
        cpu = [f["n"] for f in mine if f["realtime_cpu"] >= 1.0]
        lines.append(f"- Avoidance {avoid[a]}: the largest number of robots measured at real "
                     f"time: {max(wall) if wall else 'none'} (per CPU second: "
                     f"{max(cpu) if cpu else 'none'}).")
    return "\n".join(lines)


_RENDER: dict[str, Callable[[dict[str, Any]], str]] = {
    "capacity": _capacity, "soak": _soak, "abuse": _abuse, "mpc": _mpc, "swarm": _swarm,
    "engine": _engine}


def render(name: str, folder: Path = FIGURES) -> str:
    """The block of the kept run ``name`` (``docs/figures/NAME.json``): its table."""
    d = json.loads((folder / f"{name}.json").read_text(encoding="utf-8"))
    kind = next((k for k in _RENDER if name == k or name.startswith(k + "-")), None)
    if kind is None:
        raise ValueError(f"no table for figures {name!r}: the name starts with one of "
                         f"{', '.join(_RENDER)}")
    return _RENDER[kind](d) + "\n"


def blocks(text: str) -> list[tuple[str, str]]:
    """(name, body) of every figures block of a Markdown text."""
    return [(m["name"], m["body"]) for m in _BLOCK.finditer(text)]


def update_docs(docs: Path = DOCS, folder: Path = FIGURES) -> list[Path]:
    """Rewrite every figures block of ``docs/*.md`` from its kept run; the files changed."""
    changed = []
    for path in sorted(docs.glob("*.md")):
        text = path.read_text(encoding="utf-8")
        new = _BLOCK.sub(lambda m: m[1] + render(m["name"], folder) + m[4], text)
        if new != text:
            path.write_text(new, encoding="utf-8")
            changed.append(path)
    return changed
