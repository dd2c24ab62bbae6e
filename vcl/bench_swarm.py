"""The swarm's speed (issue 9): compile and step figures of the engine, and the arena's frames in
headless Chromium. ``vcl bench --swarm [--swarm-n 10,50,100] [--swarm-runs 3] [--swarm-browser N]
[--json]`` (each ``--swarm-X`` is ``python -m vcl.bench_swarm --X``).

Engine: for each number of robots, the time to build the flocking law and compile the RK4 step,
the time to warm every chunk shape, and the real-time factor of one session at dt = 1 ms
(simulated seconds per wall-clock second, and per CPU second of the process, which a loaded
machine does not change much), after ``--settle`` simulated seconds (default 1), with the
default smooth avoidance and without avoidance: medians of ``--runs`` stretches of 3 s, and the
largest N measured that kept real time. The pairwise push acts for every pair, but only the
pairs on the neighbour lists made before each chunk are computed, the others' terms being exactly
0 (controllers/flocking/pairs.py): how many those are depends on the formation and how fast its
robots move (``--shape``, ``--fixed``, ``--settle``).

Browser: the real page on a real server, the swarm of N robots on a grid in Manual (frames come
at the server's 20 a second whatever the real-time factor; the arena redraws every robot, zone,
trail and readout on each, moving or not), every call of the arena's `update` timed in the page
(``performance.now()``), the frames drawn per second and the main thread's busy time per second
(Chrome's ``TaskDuration``).

The figures depend on the machine and its load: they are measured, never asserted by a test.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import time
from dataclasses import asdict, dataclass
from typing import Any

from .bench_redraw import main_thread_ms

CHROMIUM = os.environ.get("VCL_CHROMIUM", "/usr/bin/chromium")
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]


@dataclass
class EngineFigure:
    n: int
    avoid: int
    build_s: float
    warm_s: float
    realtime: float
    #: Simulated seconds per CPU second of this process: what a core to itself would give.
    realtime_cpu: float
    instructions_per_step: int
    max_rss_mib: float


def engine_figure(n: int, avoid: int, seconds: float = 3.0, runs: int = 1,
                  law: dict[str, float] | None = None, settle: float = 1.0) -> EngineFigure:
    """Build and warm once, then ``runs`` measured stretches of ``seconds`` each (a fresh
    session each, the compiled program shared): the real-time factors are their medians.
    ``law``: flocking parameters beyond ``avoid`` (a formation's shape...); ``settle``: the
    simulated seconds run before each stretch is measured (the robots close on their formation
    from the start's grid meanwhile, some at hundreds of m/s: the neighbour lists then hold
    more robots, or every pair is summed)."""
    from .engine import Simulation
    from .registry import default_registry

    reg = default_registry()

    def session() -> Simulation:
        sim = Simulation(reg.plant("swarm")({"N": n}),
                         reg.controller("flocking")({"avoid": avoid, **(law or {})}))
        sim.set_mode("auto")
        return sim

    t0 = time.perf_counter()
    sim = session()
    prog = sim.wiring().program
    t1 = time.perf_counter()
    sim.prepare()
    t2 = time.perf_counter()
    wall, cpu = [], []
    for k in range(max(1, runs)):
        if k:
            sim = session()
            sim.prepare()
        sim.advance(round(settle * 1000))
        t3, c3 = time.perf_counter(), time.process_time()
        sim.advance(round(seconds * 1000))
        t4, c4 = time.perf_counter(), time.process_time()
        wall.append(seconds / (t4 - t3))
        cpu.append(seconds / (c4 - c3))
    return EngineFigure(n, avoid, round(t1 - t0, 2), round(t2 - t1, 2),
                        round(statistics.median(wall), 2), round(statistics.median(cpu), 2),
                        int(prog.step.n_instructions()),
                        round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024))


def largest_realtime(figures: list[EngineFigure], per_cpu: bool = False) -> int | None:
    """The largest N measured whose session kept real time (None: none did)."""
    ok = [f.n for f in figures if (f.realtime_cpu if per_cpu else f.realtime) >= 1.0]
    return max(ok) if ok else None


def format_engine(figures: list[EngineFigure]) -> str:
    lines = [f"N = {f.n:3d}, avoid {f.avoid}: build {f.build_s:6.1f} s, warm {f.warm_s:6.1f} s, "
             f"{f.instructions_per_step:7d} instructions/step, {f.realtime:6.2f}x real time "
             f"({f.realtime_cpu:.2f}x per CPU second), max RSS {f.max_rss_mib:.0f} MiB"
             for f in figures]
    for avoid in sorted({f.avoid for f in figures}):
        mine = [f for f in figures if f.avoid == avoid]
        lines.append(f"avoid {avoid}: the largest N measured at real time: "
                     f"{largest_realtime(mine)} (per CPU second: "
                     f"{largest_realtime(mine, per_cpu=True)})")
    return "\n".join(lines)


_TIME_UPDATES = """() => {
  const a = window.VCL.app.animation;
  const inst = a.instance;
  const update = inst.update.bind(inst);
  window.__updates = [];
  inst.update = (values, state) => {
    const t0 = performance.now();
    update(values, state);
    window.__updates.push([performance.now() - t0, values.t]);
  };
}"""


@dataclass
class ArenaFigure:
    n: int
    updates: int
    frames_per_s: float
    median_ms: float
    p90_ms: float
    main_thread_ms_per_s: float
    robots_drawn: int
    tab: str | None = None


def arena_figure(n: int, seconds: float = 8.0, tab: str | None = None) -> ArenaFigure:
    """``tab``: the page's tab shown while measuring (the Simulation tab's live chart shares the
    main thread with the arena; another tab shows what the arena alone allows)."""
    from playwright.sync_api import sync_playwright

    from .launch import launch

    with launch() as server, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 720})
            page.goto(server.url + "/")
            page.wait_for_selector("#animation-root[data-ready=true]", timeout=30000)
            page.wait_for_function("() => window.VCL && window.VCL.app && window.VCL.app.state")
            page.evaluate("() => window.VCL.send({type: 'set_plant', name: 'swarm'})")
            page.wait_for_function("() => window.VCL.app.state.plant === 'swarm'")
            page.evaluate(f"() => window.VCL.send({{type: 'set_params', target: 'plant', "
                          f"values: {{N: {n}, start: 1}}}})")
            page.wait_for_function(f"() => window.VCL.app.state.plant_params.N === {n}"
                                   " && !window.VCL.app.state.preparing", timeout=900000)
            page.evaluate("() => window.VCL.send({type: 'run'})")
            page.wait_for_function("() => (window.VCL.app.animation.values.t ?? 0) > 0.5",
                                   timeout=120000)
            if tab:
                page.get_by_role("tab", name=tab, exact=True).click()
            page.evaluate(_TIME_UPDATES)
            main = main_thread_ms(page, seconds)
            timed = page.evaluate("() => window.__updates")
            drawn = page.evaluate("() => [...document.querySelectorAll('svg.swarm g.robot')]"
                                  ".filter(g => g.getAttribute('display') !== 'none').length")
        finally:
            browser.close()
    if not timed:
        raise RuntimeError("the arena did not update while it was measured")
    ms = sorted(m for m, _ in timed)
    frames = len({t for _, t in timed})
    return ArenaFigure(n, len(ms), round(frames / seconds, 1), round(statistics.median(ms), 2),
                       round(ms[int(0.9 * len(ms))], 2), round(main), drawn, tab)


def parser() -> argparse.ArgumentParser:
    """The options of ``python -m vcl.bench_swarm`` (``vcl bench --swarm`` maps its own
    ``--swarm-*`` options onto them)."""
    ap = argparse.ArgumentParser(prog="python -m vcl.bench_swarm", description=__doc__)
    ap.add_argument("--n", default="10,50,100", help="numbers of robots for the engine")
    ap.add_argument("--avoid", default="2,0", help="avoidance switches (flocking's 'avoid')")
    ap.add_argument("--browser", type=int, default=0, metavar="N",
                    help="also time the arena with N robots in headless Chromium")
    ap.add_argument("--tab", default=None, help="the page's tab shown while the arena is timed")
    ap.add_argument("--runs", type=int, default=3, help="measured stretches per N (medians)")
    ap.add_argument("--shape", type=int, default=None,
                    help="the formation's shape (flocking's 'shape': 0 V, 1 abreast, 2 grid, "
                         "3 ring; default the law's, the V)")
    ap.add_argument("--settle", type=float, default=1.0,
                    help="simulated seconds before each measured stretch (default 1)")
    ap.add_argument("--fixed", action="store_true",
                    help="a non-rotating formation (default the law's: turned by robot 1's "
                         "heading, so that a robot d m from the leader moves at 2d m/s on "
                         "Table 5-1's circle)")
    ap.add_argument("--json", action="store_true")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    law: dict[str, float] = {}
    if args.shape is not None:
        law["shape"] = args.shape
    if args.fixed:
        law["formation"] = 0
    out: dict[str, Any] = {"engine": [], "law": law, "runs": args.runs, "settle": args.settle}
    figures = []
    for n in (int(k) for k in args.n.split(",") if k):
        for avoid in (int(a) for a in args.avoid.split(",") if a):
            fig = engine_figure(n, avoid, runs=args.runs, law=law, settle=args.settle)
            figures.append(fig)
            out["engine"].append(asdict(fig))
            if not args.json:
                print(format_engine([fig]).splitlines()[0], flush=True)
    if figures and not args.json:
        print("\n".join(format_engine(figures).splitlines()[len(figures):]))
    if args.browser:
        fig = arena_figure(args.browser, tab=args.tab)
        out["arena"] = asdict(fig)
        if not args.json:
            tab = fig.tab or "as opened"
            print(f"arena, {fig.n} robots ({fig.robots_drawn} drawn, tab {tab}): "
                  f"{fig.frames_per_s} "
                  f"frames/s drawn, update median {fig.median_ms} ms, p90 {fig.p90_ms} ms, "
                  f"main thread busy {fig.main_thread_ms_per_s:.0f} ms/s")
    if args.json:
        from .bench_docs import machine

        out["machine"] = machine()
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
