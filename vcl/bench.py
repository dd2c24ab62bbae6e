"""Benchmarks of the lab (``vcl bench``): step cost, real-time factor, sessions per process, delay.

Speed is measured here, never in timed tests. Every figure is for DC motor + PID in Auto with the
default engine settings (1 ms RK4 steps, periods of 50 steps = 20 frames a second):

(a) ``step_us``: wall-clock cost of one RK4 step, median over several runs of many periods, both
    through `Simulation.advance` (what a session pays) and for the compiled kernel alone;
(b) ``realtime_factor``: simulated seconds per wall-clock second of one session, as fast as it goes;
(c) ``sessions``: the largest number of websocket clients one real server process (started in a
    subprocess) keeps at >= 0.95 of real time, each client measuring the simulated-time rate of
    the frames it receives; and the server's CPU time per session-second, whose inverse is the
    number of sessions a core would hold with nothing else running on it;
(d) ``delay_ms``: from sending a ``set_params`` message to receiving the first frame whose rows
    show the new gain (P-only control, so MV = Kc * e exactly on every row);
(e) ``analyse_ms``: the median time of ``vcl.analysis.analyse(sim)``, when that module exists.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .engine import EngineSettings, Simulation
from .registry import Registry
from .signals import Signal

__all__ = [
    "BenchConfig",
    "StepCost",
    "LadderPoint",
    "bench_simulation",
    "step_cost",
    "server_capacity",
    "param_delay",
    "analyse_cost",
    "run_all",
    "format_report",
]

THRESHOLD = 0.95  # fraction of real time a session must keep


@dataclass(frozen=True)
class BenchConfig:
    """How long and how hard to measure.

    Attributes
    ----------
    repeats, periods
        Runs of the step benchmark (the median is reported) and periods of 50 steps per run.
    ladder
        Numbers of concurrent websocket clients tried, in order, until one falls behind.
    warmup, window
        Seconds each ladder point runs before measuring, and seconds it is measured over.
    delay_trials
        set_params round trips whose median is reported.
    analyse_trials
        Analyses of DC motor + PID timed (cache cleared each time).
    stall_clients
        Users kept running while one more triggers analyses (`StallPoint`).
    """

    repeats: int = 7
    periods: int = 200
    ladder: tuple[int, ...] = (25, 50, 100, 150, 200, 250, 300, 400, 500)
    warmup: float = 1.5
    window: float = 4.0
    delay_trials: int = 15
    analyse_trials: int = 5
    stall_clients: int = 100
    compile_clients: int = 50

    @classmethod
    def quick(cls) -> BenchConfig:
        return cls(repeats=3, periods=60, ladder=(10, 50), warmup=0.8, window=1.5,
                   delay_trials=5, analyse_trials=2, stall_clients=20,
                   compile_clients=20)


def bench_simulation(reg: Registry | None = None) -> Simulation:
    """DC motor + PID (Kc = 2, tau_i = 0.5) in Auto, following a unit step of omega."""
    reg = reg or Registry.discover(entry_points=False)
    sim = Simulation(reg.plant("dc_motor")(), reg.controller("pid")({"Kc": 2.0, "tau_i": 0.5}),
                     EngineSettings())
    sim.set_mode("auto")
    sim.set_signal("setpoint:omega", Signal("step", amplitude=1.0))
    return sim


# ---------------------------------------------------------------------------- (a) and (b)
@dataclass(frozen=True)
class StepCost:
    """Microseconds per RK4 step (median of the runs) and the resulting real-time factor."""

    engine_us: float
    kernel_us: float
    engine_runs_us: list[float]
    realtime_factor: float


def step_cost(cfg: BenchConfig, reg: Registry | None = None) -> StepCost:
    """Cost of one step of DC motor + PID inside a period of ``period_steps`` steps."""
    sim = bench_simulation(reg)
    n = sim.settings.period_steps
    sim.advance(5 * n)  # compile and warm the caches
    runs = []
    for _ in range(cfg.repeats):
        sim.clear()
        t0 = time.perf_counter()
        for _ in range(cfg.periods):
            sim.advance(n)
        runs.append((time.perf_counter() - t0) / (cfg.periods * n) * 1e6)
    # The compiled kernel alone: the same call the engine makes once per period.
    prog = sim._program()
    lay = prog.layout
    z = np.zeros(lay.nx + lay.nxc)
    G = np.zeros((lay.width, prog.sub * n + 1))
    G[0, :] = 1.0  # a unit set point
    p = sim._params()
    b = sim._bias_vector()
    kern = []
    for _ in range(cfg.repeats):
        t0 = time.perf_counter()
        for _ in range(cfg.periods):
            prog.run(z, 0.0, G, p, b)
        kern.append((time.perf_counter() - t0) / (cfg.periods * n) * 1e6)
    engine_us = statistics.median(runs)
    return StepCost(engine_us, statistics.median(kern), runs,
                    sim.settings.dt / (engine_us * 1e-6))


# ---------------------------------------------------------------------------- the server
def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def process_cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a process (Linux ``/proc``), or None elsewhere."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


@dataclass(frozen=True)
class Server:
    """A running server subprocess: its websocket URL and a clock of its CPU time."""

    url: str
    pid: int

    def cpu(self) -> float | None:
        return process_cpu_seconds(self.pid)


@contextlib.contextmanager
def running_server(extra_env: dict[str, str] | None = None,
                   timeout: float = 30.0) -> Iterator[Server]:
    """Start ``vcl serve`` on a free loopback port in a subprocess; yield it."""
    port = free_port()
    env = dict(os.environ)
    # No grace period and no session cap: each ladder point starts from an empty server.
    env.update({"VCL_GRACE_PERIOD": "0", "VCL_MAX_SESSIONS": "100000",
                "VCL_LOG_LEVEL": "warning", "VCL_RATE": "1000", "VCL_BURST": "1000"})
    env.update(extra_env or {})
    # The server's log goes to a file: an unread pipe fills up and then blocks the server.
    log = tempfile.TemporaryFile(mode="w+")
    proc = subprocess.Popen(
        [sys.executable, "-m", "vcl.cli", "serve", "--host", "127.0.0.1", "--port", str(port)],
        env=env, stdout=subprocess.DEVNULL, stderr=log, text=True,
    )
    try:
        deadline = time.monotonic() + timeout
        while True:
            if proc.poll() is not None:
                log.seek(0)
                err = log.read()
                raise RuntimeError(f"the server exited with {proc.returncode}: {err.strip()}")
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=1):
                    break
            except OSError:
                if time.monotonic() > deadline:
                    raise RuntimeError("the server did not answer within "
                                       f"{timeout:g} s") from None
                time.sleep(0.1)
        yield Server(f"ws://127.0.0.1:{port}/ws", proc.pid)
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


class _Client:
    """One websocket user: hello, then the given setup messages, then it records frames."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.ws: Any = None
        self.frames: list[tuple[float, float]] = []  # (wall clock, simulated t)
        self.errors: list[str] = []
        self.analyses = 0  # "analysis" messages received
        self.states = 0  # "state" messages received, but those saying it is still preparing
        self._reader: asyncio.Task | None = None
        self.on_frame: Callable[[float, dict], None] | None = None

    async def open(self, setup: Sequence[dict]) -> None:
        from websockets.asyncio.client import connect

        self.ws = await connect(self.url, max_size=2**24, open_timeout=30)
        await self.ws.send(json.dumps({"type": "hello", "session": None}))
        while True:
            msg = json.loads(await self.ws.recv())
            if msg.get("type") == "welcome":
                break
        for m in setup:
            await self.ws.send(json.dumps(m))
        self._reader = asyncio.create_task(self._read())

    async def _read(self) -> None:
        with contextlib.suppress(Exception):
            async for raw in self.ws:
                now = time.perf_counter()
                msg = json.loads(raw)
                kind = msg.get("type")
                if kind == "frame":
                    t = msg.get("t")
                    if t is None and msg.get("rows"):
                        t = msg["rows"][-1][0]
                    if t is not None:
                        self.frames.append((now, float(t)))
                    if self.on_frame is not None:
                        self.on_frame(now, msg)
                elif kind == "error":
                    self.errors.append(f"{msg.get('field')}: {msg.get('message')}")
                elif kind == "analysis":
                    self.analyses += 1
                elif kind == "state" and not msg.get("preparing"):
                    self.states += 1

    def gaps(self, t0: float, t1: float) -> np.ndarray:
        """Wall-clock intervals in seconds between the frames received in [t0, t1]."""
        return np.diff([w for w, _ in self.frames if t0 <= w <= t1])

    def rate(self, t0: float, t1: float) -> float:
        """Simulated seconds per wall second over the frames received in [t0, t1]."""
        pts = [(w, t) for w, t in self.frames if t0 <= w <= t1]
        if len(pts) < 2 or pts[-1][0] == pts[0][0]:
            return 0.0
        return (pts[-1][1] - pts[0][1]) / (pts[-1][0] - pts[0][0])

    async def close(self) -> None:
        with contextlib.suppress(Exception):
            await self.ws.send(json.dumps({"type": "stop"}))
            await self.ws.close()
        if self._reader is not None:
            self._reader.cancel()
            with contextlib.suppress(BaseException):
                await self._reader


AUTO_SETUP: tuple[dict, ...] = (
    {"type": "set_params", "target": "controller", "values": {"Kc": 2.0, "tau_i": 0.5}},
    {"type": "set_mode", "mode": "auto"},
    {"type": "set_signal", "target": "setpoint:omega",
     "signal": {"kind": "sine", "amplitude": 1.0, "period": 4.0}},
    {"type": "run"},
)


@dataclass(frozen=True)
class LadderPoint:
    """Simulated-time rates seen by ``clients`` concurrent clients (fractions of real time)."""

    clients: int
    median: float
    p10: float
    min: float
    errors: int
    server_cpu: float | None = None  # server CPU seconds per wall second during the window
    client_cpu: float | None = None  # the same for this process (all the clients)

    @property
    def ok(self) -> bool:
        return self.p10 >= THRESHOLD


async def _ladder_point(server: Server, n: int, cfg: BenchConfig) -> LadderPoint:
    clients = [_Client(server.url) for _ in range(n)]
    try:
        for i in range(0, n, 25):  # connect in batches: a connect storm is not the point
            await asyncio.gather(*(c.open(AUTO_SETUP) for c in clients[i : i + 25]))
        await asyncio.sleep(cfg.warmup)
        c0, p0, t0 = server.cpu(), time.process_time(), time.perf_counter()
        await asyncio.sleep(cfg.window)
        c1, p1, t1 = server.cpu(), time.process_time(), time.perf_counter()
        rates = np.array([c.rate(t0, t1) for c in clients])
        cpu = None if c0 is None or c1 is None else (c1 - c0) / (t1 - t0)
    finally:
        await asyncio.gather(*(c.close() for c in clients))
    await asyncio.sleep(0.5)  # let the server drop the sessions
    return LadderPoint(n, float(np.median(rates)), float(np.percentile(rates, 10)),
                       float(rates.min()), sum(len(c.errors) for c in clients), cpu,
                       (p1 - p0) / (t1 - t0))


async def _capacity(server: Server, cfg: BenchConfig,
                    report: Callable[[LadderPoint], None]) -> list[LadderPoint]:
    points = []
    for n in cfg.ladder:
        pt = await _ladder_point(server, n, cfg)
        points.append(pt)
        report(pt)
        if not pt.ok:
            break
    return points


def server_capacity(server: Server, cfg: BenchConfig,
                    report: Callable[[LadderPoint], None] = lambda p: None) -> list[LadderPoint]:
    """Run the client ladder against ``server``."""
    return asyncio.run(_capacity(server, cfg, report))


@dataclass(frozen=True)
class StallPoint:
    """What one user's heavy work costs the others: ``clients`` sessions at real time,
    measured quiet and then while one more user does ``load`` ("analyses": changes Kc ten
    times a second, each change recomputing the analysis in a worker thread; "compiles":
    switches a tank cascade between sizes of 300 to 500 tanks, each a new structure that
    compiles for a second or more in the compile worker)."""

    clients: int
    p10_quiet: float
    p10_busy: float
    gap_p99_quiet_ms: float
    gap_p99_busy_ms: float
    answers: int  # analyses or rebuilt states the busy user received during the window
    window: float
    load: str = "analyses"


async def _analyses(busy: _Client, window: float) -> None:
    for i in range(int(window * 10)):
        await busy.ws.send(json.dumps({"type": "set_params", "target": "controller",
                                       "values": {"Kc": 2.0 + 0.5 * (i % 2)}}))
        await asyncio.sleep(0.1)


async def _compiles(busy: _Client, window: float) -> None:
    await busy.ws.send(json.dumps({"type": "set_plant", "name": "tank_cascade"}))
    end = time.perf_counter() + window
    k = 0
    while time.perf_counter() < end:
        # A new size each time (never a cached program): 300 to 500 tanks.
        n = 300 + (7 * k) % 201
        before = busy.states
        await busy.ws.send(json.dumps({"type": "set_params", "target": "plant",
                                       "values": {"n": n}}))
        while busy.states == before and time.perf_counter() < end:
            await asyncio.sleep(0.01)
        k += 1


_LOADS = {"analyses": _analyses, "compiles": _compiles}


async def _stall(server: Server, n: int, cfg: BenchConfig, load: str) -> StallPoint:
    clients = [_Client(server.url) for _ in range(n)]
    busy = _Client(server.url)
    try:
        for i in range(0, n, 25):
            await asyncio.gather(*(c.open(AUTO_SETUP) for c in clients[i : i + 25]))
        await busy.open(AUTO_SETUP)
        await asyncio.sleep(cfg.warmup)

        def measure(t0: float, t1: float) -> tuple[float, float]:
            rates = np.array([c.rate(t0, t1) for c in clients])
            gaps = np.concatenate([c.gaps(t0, t1) for c in clients] or [np.zeros(1)])
            return float(np.percentile(rates, 10)), float(np.percentile(gaps, 99) * 1e3)

        t0 = time.perf_counter()
        await asyncio.sleep(cfg.window)
        t1 = time.perf_counter()
        before = busy.analyses + busy.states
        await _LOADS[load](busy, cfg.window)
        t2 = time.perf_counter()
        await asyncio.sleep(0.3)  # the last answer arrives
        quiet, loaded = measure(t0, t1), measure(t1, t2)
        return StallPoint(n, quiet[0], loaded[0], quiet[1], loaded[1],
                          busy.analyses + busy.states - before, t2 - t1, load)
    finally:
        await asyncio.gather(*(c.close() for c in [*clients, busy]))
        await asyncio.sleep(0.5)


def analysis_stall(server: Server, n: int, cfg: BenchConfig, load: str = "analyses"
                   ) -> StallPoint:
    """Run `_stall` with ``n`` other users and one doing ``load``."""
    return asyncio.run(_stall(server, n, cfg, load))


def cpu_per_session(ladder: Sequence[LadderPoint]) -> float | None:
    """Server CPU seconds per session-second, from the ladder points that kept real time.

    Its inverse is the number of sessions one core would hold if the server had it to itself:
    a figure that does not depend on what else the machine is running, unlike the ladder.
    """
    ok = [p for p in ladder if p.ok and p.server_cpu]
    if not ok:
        return None
    best = max(ok, key=lambda p: p.clients)
    return best.server_cpu / best.clients  # type: ignore[operator]


# ---------------------------------------------------------------------------- (d)
async def _delay(url: str, trials: int) -> list[float]:
    client = _Client(url)
    state: dict[str, Any] = {"want": None, "sent": 0.0, "got": None}

    def on_frame(now: float, msg: dict) -> None:
        want = state["want"]
        if want is None or state["got"] is not None:
            return
        cols = msg.get("columns") or []
        if "V" not in cols or "e" not in cols:
            return
        iv, ie = cols.index("V"), cols.index("e")
        for row in msg.get("rows", []):
            v, e = row[iv], row[ie]
            if v is None or e is None or abs(e) < 1e-6:
                continue
            if abs(v / e - want) < 1e-6 * abs(want):
                state["got"] = now
                return

    # P only, bias 0: on every recorded row MV = Kc * e, so a row shows which gain made it.
    setup = (
        {"type": "set_params", "target": "controller",
         "values": {"Kc": 1.0, "integral": 0, "derivative": 0}},
        {"type": "set_mode", "mode": "auto"},
        {"type": "set_signal", "target": "setpoint:omega",
         "signal": {"kind": "constant", "offset": 1.0}},
        {"type": "run"},
    )
    await client.open(setup)
    client.on_frame = on_frame
    delays = []
    rng = np.random.default_rng(1)
    try:
        await asyncio.sleep(0.5)
        for k in range(trials):
            kc = 2.0 + k % 2  # alternate so that every trial changes the gain
            state.update(want=kc, got=None, sent=time.perf_counter())
            await client.ws.send(json.dumps(
                {"type": "set_params", "target": "controller", "values": {"Kc": kc}}))
            deadline = state["sent"] + 5.0
            while state["got"] is None and time.perf_counter() < deadline:
                await asyncio.sleep(0.001)
            if state["got"] is None:
                raise RuntimeError("no frame showed the new gain within 5 s "
                                   f"(errors: {client.errors[-3:]})")
            delays.append((state["got"] - state["sent"]) * 1e3)
            await asyncio.sleep(0.1 + 0.1 * rng.random())  # sample every phase of a period
    finally:
        await client.close()
    return delays


def param_delay(url: str, trials: int) -> list[float]:
    """Milliseconds from each set_params message to the first frame that reflects it."""
    return asyncio.run(_delay(url, trials))


# ---------------------------------------------------------------------------- (e)
def analyse_cost(trials: int, reg: Registry | None = None) -> list[float] | None:
    """Milliseconds per ``vcl.analysis.analyse(sim)``, or None when that module does not exist."""
    try:
        from . import analysis  # type: ignore[attr-defined]
    except ImportError:
        return None
    fn = getattr(analysis, "analyse", None)
    if fn is None:
        return None
    clear = getattr(analysis, "clear_cache", lambda: None)
    sim = bench_simulation(reg)
    sim.advance(500)
    fn(sim)  # warm up (compiles the linearisation)
    out = []
    for _ in range(trials):
        clear()  # time the computation, not the look-up of a cached result
        t0 = time.perf_counter()
        fn(sim)
        out.append((time.perf_counter() - t0) * 1e3)
    return out


# ---------------------------------------------------------------------------- all of it
@dataclass
class Report:
    step: StepCost
    ladder: list[LadderPoint] = field(default_factory=list)
    sessions: int | None = None
    delay_ms: list[float] = field(default_factory=list)
    analyse_ms: list[float] | None = None
    stall: StallPoint | None = None
    compile_stall: StallPoint | None = None
    server_error: str | None = None

    @property
    def cpu_per_session(self) -> float | None:
        return cpu_per_session(self.ladder)

    def as_dict(self) -> dict[str, Any]:
        return {
            "step_us": {"engine": self.step.engine_us, "kernel": self.step.kernel_us,
                        "runs": self.step.engine_runs_us},
            "realtime_factor": self.step.realtime_factor,
            "sessions_at_realtime": self.sessions,
            "server_cpu_ms_per_session_second": None if self.cpu_per_session is None else
            self.cpu_per_session * 1e3,
            "sessions_per_dedicated_core": None if not self.cpu_per_session else
            int(THRESHOLD / self.cpu_per_session),
            "ladder": [asdict(p) | {"ok": p.ok} for p in self.ladder],
            "delay_ms": {"median": _median(self.delay_ms), "max": max(self.delay_ms, default=None),
                         "trials": self.delay_ms},
            "analyse_ms": None if self.analyse_ms is None else
            {"median": _median(self.analyse_ms), "trials": self.analyse_ms},
            "analysis_stall": None if self.stall is None else asdict(self.stall),
            "compile_stall": None if self.compile_stall is None else asdict(self.compile_stall),
            "server_error": self.server_error,
            "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]},
        }


def _median(xs: Sequence[float]) -> float | None:
    return statistics.median(xs) if xs else None


def run_all(cfg: BenchConfig, server: bool = True,
            progress: Callable[[str], None] = lambda s: None) -> Report:
    """Every benchmark in turn; the server part is skipped with ``server=False``."""
    progress("step cost ...")
    rep = Report(step_cost(cfg))
    progress(f"  {rep.step.engine_us:.2f} us per step")
    if server:
        try:
            with running_server() as server:
                def said(p: LadderPoint) -> None:
                    progress(f"  {p.clients:4d} clients: median {p.median:.3f}, "
                             f"p10 {p.p10:.3f} of real time")
                progress("sessions per process ...")
                rep.ladder = server_capacity(server, cfg, said)
                ok = [p.clients for p in rep.ladder if p.ok]
                rep.sessions = max(ok) if ok else 0
                progress("set_params -> frame delay ...")
                rep.delay_ms = param_delay(server.url, cfg.delay_trials)
                progress("analyses of one user against the others' real time ...")
                rep.stall = analysis_stall(server, cfg.stall_clients, cfg)
                progress("compiles of one user against the others' real time ...")
                rep.compile_stall = analysis_stall(server, cfg.compile_clients, cfg,
                                                   "compiles")
        except Exception as exc:  # report what was measured; say why the rest is missing
            rep.server_error = f"{type(exc).__name__}: {exc}"
    progress("analysis ...")
    rep.analyse_ms = analyse_cost(cfg.analyse_trials)
    return rep


def format_report(rep: Report, cfg: BenchConfig) -> str:
    """The human-readable table."""
    d = rep.as_dict()
    rows: list[tuple[str, str]] = [
        ("RK4 step, DC motor + PID (engine, period of 50)",
         f"{rep.step.engine_us:.2f} us  (median of {len(rep.step.engine_runs_us)} runs)"),
        ("RK4 step, compiled kernel alone", f"{rep.step.kernel_us:.2f} us"),
        ("real-time factor of one session", f"{rep.step.realtime_factor:.0f} x"),
    ]
    if rep.sessions is not None:
        top = rep.ladder[-1]
        beyond = "" if not rep.ladder or top.ok else f"; {top.clients} fell to p10 {top.p10:.2f}"
        more = " (ladder ended; more may fit)" if rep.ladder and top.ok else ""
        rows.append(("sessions per process at >= 0.95 real time",
                     f"{rep.sessions}{beyond}{more}"))
        if rep.cpu_per_session:
            rows.append(("server CPU per session",
                         f"{rep.cpu_per_session * 1e3:.1f} ms per second -> "
                         f"{d['sessions_per_dedicated_core']} sessions on a core of its own"))
    if rep.delay_ms:
        rows.append(("set_params -> first frame reflecting it",
                     f"{d['delay_ms']['median']:.1f} ms median, {d['delay_ms']['max']:.1f} ms max "
                     f"({len(rep.delay_ms)} trials)"))
    for st, what, unit in ((rep.stall, "changes Kc 10x/s", "analyses"),
                           (rep.compile_stall, "rebuilds a 300-500 tank cascade",
                            "structures compiled")):
        if st is None:
            continue
        rows.append((f"{st.clients} users while one {what}",
                     f"p10 real time {st.p10_quiet:.3f} -> {st.p10_busy:.3f}; frame interval "
                     f"p99 {st.gap_p99_quiet_ms:.0f} -> {st.gap_p99_busy_ms:.0f} ms "
                     f"({st.answers} {unit} in {st.window:.1f} s)"))
    if rep.server_error:
        rows.append(("server benchmarks", f"not measured: {rep.server_error}"))
    rows.append(("analyse(sim), DC motor + PID in Auto",
                 "vcl.analysis not available" if rep.analyse_ms is None else
                 f"{d['analyse_ms']['median']:.1f} ms median ({len(rep.analyse_ms)} trials)"))
    w = max(len(k) for k, _ in rows)
    lines = [f"{k.ljust(w)}  {v}" for k, v in rows]
    if rep.ladder:
        lines += ["", "clients  median  p10    min    server CPU  client CPU",
                  f"         (simulated s per wall s over {cfg.window:g} s)  (CPU s per s)"]
        lines += [f"{p.clients:7d}  {p.median:.3f}   {p.p10:.3f}  {p.min:.3f}  "
                  + ("   -  " if p.server_cpu is None else f"{p.server_cpu:6.2f}")
                  + f"      {p.client_cpu or 0:6.2f}"
                  + ("" if p.ok else "  < 0.95") for p in rep.ladder]
    lines += ["", f"machine: {os.cpu_count()} CPUs, Python {sys.version.split()[0]}"]
    return "\n".join(lines)
