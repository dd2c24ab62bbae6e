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

import array
import asyncio
import base64
import contextlib
import json
import multiprocessing
import os
import socket
import statistics
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
import orjson

from .bench_docs import machine
from .engine import EngineSettings, Simulation
from .launch import launch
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
    "SoakResult",
    "soak",
    "format_soak",
    "AbuseScenario",
    "AbuseResult",
    "ABUSES",
    "abuse",
    "format_abuse",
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
    compile_clients
        The same while one more compiles new structures.
    soak_sessions, soak_minutes, soak_warmup, soak_sample
        The soak (`soak`): sessions, minutes measured after a warm-up of ``soak_warmup``
        seconds, and seconds between samples of the server's memory.
    abuse_victims, abuse_window, abuse_prefill, abuse_settle
        The abuse mode (`abuse`): sessions at real time, seconds each scenario is measured,
        seconds an abuser runs as fast as possible beforehand to have a long record, and seconds
        of quiet between scenarios.
    churn_connections
        Connections the churn abuser opens and closes.
    workers
        Worker processes of the server (``vcl serve --workers N``, behind HAProxy) for the
        ladder and the figures measured with it; 1: the single process.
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
    soak_sessions: int = 100
    soak_minutes: float = 10.0
    soak_warmup: float = 20.0
    soak_sample: float = 5.0
    workers: int = 1
    abuse_victims: int = 50
    abuse_window: float = 10.0
    abuse_prefill: float = 8.0
    abuse_settle: float = 3.0
    churn_connections: int = 1000

    @classmethod
    def quick(cls) -> BenchConfig:
        return cls(repeats=3, periods=60, ladder=(10, 50), warmup=0.8, window=1.5,
                   delay_trials=5, analyse_trials=2, stall_clients=20,
                   compile_clients=20, soak_warmup=3.0, soak_sample=1.0, abuse_window=3.0,
                   abuse_prefill=2.0, abuse_settle=1.0)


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
        """CPU seconds of the server: with ``--workers``, of its workers and HAProxy too."""
        own = process_cpu_seconds(self.pid)
        if own is None:
            return None
        return own + sum(process_cpu_seconds(p) or 0.0 for p in descendants(self.pid))

    def rss(self) -> int | None:
        return process_rss(self.pid)


@contextlib.contextmanager
def running_server(extra_env: dict[str, str] | None = None,
                   timeout: float = 150.0, workers: int = 1) -> Iterator[Server]:
    """Start ``vcl serve`` on a free loopback port in a subprocess (`vcl.launch`, the tests'
    launcher too), with ``workers`` worker processes behind HAProxy; yield it."""
    # No grace period and no session cap: each ladder point starts from an empty server.
    env = {"VCL_GRACE_PERIOD": "0", "VCL_MAX_SESSIONS": "100000", "VCL_LOG_LEVEL": "warning",
           "VCL_RATE": "1000", "VCL_BURST": "1000", **(extra_env or {})}
    with launch(env=env, timeout=max(timeout, 180.0 * (workers > 1)),
                workers=workers) as server:
        yield Server(server.ws_url, server.proc.pid)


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
    gap_p99_ms: float | None = None  # frame interval over all clients, 99th percentile
    fps: float | None = None  # frames a second a client receives, median over the clients

    @property
    def ok(self) -> bool:
        return self.p10 >= THRESHOLD


async def _ladder_point(server: Server, n: int, cfg: BenchConfig) -> LadderPoint:
    # Clients that decode only a frame's time: hundreds of them share the cores with the server.
    clients = [_LightClient(server.url) for _ in range(n)]
    try:
        await _open_all(clients, AUTO_SETUP)
        await asyncio.sleep(cfg.warmup)
        c0, p0, t0 = server.cpu(), time.process_time(), time.perf_counter()
        await asyncio.sleep(cfg.window)
        c1, p1, t1 = server.cpu(), time.process_time(), time.perf_counter()
        rates = np.array([c.rate(t0, t1) for c in clients])
        cpu = None if c0 is None or c1 is None else (c1 - c0) / (t1 - t0)
        _, gap_p99, _ = _figures(clients, t0, t1)
        fps = float(np.median([(j - i) / (t1 - t0)
                               for i, j in (c._span(t0, t1) for c in clients)]))
    finally:
        await asyncio.gather(*(c.close() for c in clients))
    await asyncio.sleep(0.5)  # let the server drop the sessions
    return LadderPoint(n, float(np.median(rates)), float(np.percentile(rates, 10)),
                       float(rates.min()), sum(len(c.errors) for c in clients), cpu,
                       (p1 - p0) / (t1 - t0), gap_p99, fps)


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


def _figures(clients: Sequence[_Client], t0: float, t1: float) -> tuple[float, float, float]:
    """The clients' 10th-percentile real-time rate, and the p99 and largest frame interval (ms)
    over all of them, in the wall-clock window [t0, t1]."""
    rates = np.array([c.rate(t0, t1) for c in clients] or [0.0])
    gaps = np.concatenate([c.gaps(t0, t1) for c in clients] or [np.zeros(0)])
    if gaps.size == 0:
        gaps = np.zeros(1)
    return (float(np.percentile(rates, 10)), float(np.percentile(gaps, 99) * 1e3),
            float(gaps.max() * 1e3))


async def _stall(server: Server, n: int, cfg: BenchConfig, load: str) -> StallPoint:
    clients = [_Client(server.url) for _ in range(n)]
    busy = _Client(server.url)
    try:
        for i in range(0, n, 25):
            await asyncio.gather(*(c.open(AUTO_SETUP) for c in clients[i : i + 25]))
        await busy.open(AUTO_SETUP)
        await asyncio.sleep(cfg.warmup)

        def measure(t0: float, t1: float) -> tuple[float, float]:
            return _figures(clients, t0, t1)[:2]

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


# ---------------------------------------------------------------------------- (f) and (g)
#: What every soak and abuse session runs: DC motor + PID in Auto after a square-wave set point.
SOAK_SETUP: tuple[dict, ...] = (
    *AUTO_SETUP[:2],
    {"type": "set_signal", "target": "setpoint:omega",
     "signal": {"kind": "square", "amplitude": 1.0, "period": 4.0}},
    {"type": "run"},
)

#: Samples a session records per simulated second (1 ms steps, one row every 10 steps).
RECORD_RATE = 100.0

#: Bytes of one recorded number (float64).
CELL_BYTES = 8

#: What the page asks for at each move of its look-back slider (static/js/simulation.js).
PAGE_MAX_POINTS = 4000

#: The server's own limits, as `vcl serve` has them by default: the abuse is measured against
#: what a class would meet, not against the benchmark's relaxed server.
DEFAULT_LIMITS = {"VCL_GRACE_PERIOD": "60", "VCL_MAX_SESSIONS": "300", "VCL_RATE": "60",
                  "VCL_BURST": "120"}


def process_rss(pid: int) -> int | None:
    """Resident memory of a process in bytes (``VmRSS`` in Linux ``/proc``), or None elsewhere."""
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def descendants(pid: int) -> list[int]:
    """Process ids of the children of ``pid``, theirs, and so on (Linux ``/proc``)."""
    found: list[int] = []
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            tasks = os.listdir(f"/proc/{p}/task")
        except OSError:
            continue
        for tid in tasks:
            try:
                with open(f"/proc/{p}/task/{tid}/children", encoding="ascii") as f:
                    kids = [int(x) for x in f.read().split()]
            except (OSError, ValueError):
                continue
            found += kids
            todo += kids
    return found


def children_rss(pid: int) -> int:
    """Resident memory of every descendant of ``pid`` (the analysis worker), in bytes."""
    return sum(process_rss(k) or 0 for k in descendants(pid))


class _LightClient(_Client):
    """A load client that decodes only what it measures.

    A frame's simulated time is read from the end of its text (``"t":`` follows the rows in
    what the server writes) and stored in two float arrays; other messages are parsed with
    orjson. On a 2-core machine the clients share the cores with the server, and a client that
    decoded every row would be measuring itself.
    """

    def __init__(self, url: str) -> None:
        super().__init__(url)
        self.wall = array.array("d")
        self.sim_t = array.array("d")
        self.columns = 0  # of the first frame
        self.counts: dict[str, int] = {}  # messages received by type, frames aside
        self.received = 0  # bytes of text received

    async def _read(self) -> None:
        with contextlib.suppress(Exception):
            async for raw in self.ws:
                now = time.perf_counter()
                self.received += len(raw)
                if raw.startswith('{"type":"frame"'):
                    t = _frame_time(raw)
                    if t is None or not self.columns:
                        msg = orjson.loads(raw)
                        self.columns = self.columns or len(msg.get("columns") or ())
                        t = msg.get("t")
                    if t is not None:
                        self.wall.append(now)
                        self.sim_t.append(t)
                    continue
                kind = _message_type(raw)
                self.counts[kind] = self.counts.get(kind, 0) + 1
                if kind == "error":
                    msg = orjson.loads(raw)
                    self.errors.append(f"{msg.get('field')}: {msg.get('message')}")

    @property
    def last_t(self) -> float:
        return self.sim_t[-1] if self.sim_t else 0.0

    def _span(self, t0: float, t1: float) -> tuple[int, int]:
        w = np.frombuffer(self.wall, dtype=float)
        return int(np.searchsorted(w, t0, "left")), int(np.searchsorted(w, t1, "right"))

    def gaps(self, t0: float, t1: float) -> np.ndarray:
        i, j = self._span(t0, t1)
        return np.diff(np.frombuffer(self.wall, dtype=float)[i:j])

    def rate(self, t0: float, t1: float) -> float:
        i, j = self._span(t0, t1)
        if j - i < 2 or self.wall[j - 1] == self.wall[i]:
            return 0.0
        return (self.sim_t[j - 1] - self.sim_t[i]) / (self.wall[j - 1] - self.wall[i])

    def t_at(self, when: float) -> float:
        """Simulated time of the last frame received by ``when``."""
        i = int(np.searchsorted(np.frombuffer(self.wall, dtype=float), when, "right"))
        return self.sim_t[i - 1] if i else 0.0


def _frame_time(raw: str) -> float | None:
    i = raw.rfind('"t":')
    j = raw.find(",", i)
    if i < 0 or j < 0:
        return None
    try:
        return float(raw[i + 4 : j])
    except ValueError:
        return None


def _message_type(raw: str) -> str:
    # Every message the server writes starts with its type: {"type":"...".
    if raw.startswith('{"type":"'):
        end = raw.find('"', 9)
        if end > 0:
            return raw[9:end]
    return str(orjson.loads(raw).get("type"))


async def _open_all(clients: Sequence[_Client], setup: Sequence[dict]) -> None:
    for i in range(0, len(clients), 25):  # in batches: a connect storm is not the point
        await asyncio.gather(*(c.open(setup) for c in clients[i : i + 25]))


def history_bytes(clients: Sequence[_LightClient], when: float | None = None) -> int:
    """Bytes the clients' sessions have recorded: rows (100 a simulated second, and the first
    at t = 0) x columns x 8."""
    total = 0
    for c in clients:
        t = c.last_t if when is None else c.t_at(when)
        total += (int(round(t * RECORD_RATE)) + 1) * (c.columns or 0) * CELL_BYTES
    return total


def _load() -> list[float]:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


STALL_S = 0.25  # a frame interval longer than this is a stall (the bound)


def stalls(clients: Sequence[_LightClient], t0: float, t1: float, lag: LoopLag | None = None,
           top: int = 5) -> tuple[int, list[dict[str, float]]]:
    """Frame intervals over `STALL_S` in [t0, t1]: their number, and the ``top`` longest
    episodes (overlapping intervals of any clients merged).

    An episode that most clients saw at once is the server or the host pausing; one client
    alone is that session. ``client_lag_ms``, from ``lag``, is how late this process's own
    event loop was then: a late client loop makes a stall of its own.
    """
    events = []
    for k, c in enumerate(clients):
        i, j = c._span(t0, t1)
        w = np.frombuffer(c.wall, dtype=float)[i:j]
        for m in np.flatnonzero(np.diff(w) > STALL_S):
            events.append((float(w[m]), float(w[m + 1]), k))
    events.sort()
    merged: list[list[Any]] = []
    for a, b, k in events:
        if merged and a <= merged[-1][1]:
            last = merged[-1]
            last[1] = max(last[1], b)
            last[2].add(k)
            last[3] = max(last[3], b - a)
        else:
            merged.append([a, b, {k}, b - a])
    merged.sort(key=lambda e: -e[3])
    return len(events), [
        {"at_s": round(a - t0, 2), "clients": len(ks), "longest_ms": round(g * 1e3, 1),
         "client_lag_ms": None if lag is None else round(lag.worst(a, b) * 1e3, 1)}
        for a, b, ks, g in merged[:top]]


class LoopLag:
    """How late this process's event loop wakes up: a task that sleeps 20 ms at a time and
    keeps the times it overslept by more than 20 ms more."""

    def __init__(self) -> None:
        self.late: list[tuple[float, float]] = []  # (wall clock, seconds late)
        self.worst_s = 0.0
        self._task: asyncio.Task | None = None

    def start(self) -> None:
        self._task = asyncio.create_task(self._run())

    async def _run(self) -> None:
        while True:
            t = time.perf_counter()
            await asyncio.sleep(0.02)
            late = time.perf_counter() - t - 0.02
            self.worst_s = max(self.worst_s, late)
            if late > 0.02:
                self.late.append((time.perf_counter(), late))

    def worst(self, a: float, b: float) -> float:
        """Seconds late at worst between a and b (a wake-up after b may cover them)."""
        return max((x for w, x in self.late if a <= w <= b + 1.0), default=0.0)

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(BaseException):
                await self._task


@dataclass(frozen=True)
class SoakResult:
    """``sessions`` at real time for ``seconds``: the server's memory and the frames' pace.

    ``rss_*`` are bytes of the server process (the analysis worker's are ``children_*``);
    ``history_*`` the bytes the sessions had recorded at the start and at the end. ``growth``
    is what the server grew beyond what was recorded in between, a fraction of ``rss_start``.
    Gaps are wall-clock intervals between consecutive frames of one client, over all clients.
    """

    sessions: int
    seconds: float
    rss_start: int
    rss_end: int
    rss_peak: int
    children_start: int
    children_end: int
    history_start: int
    history_end: int
    growth: float
    gap_max_ms: float
    gap_p99_ms: float
    p10: float
    median: float
    frames: int
    errors: int
    server_cpu: float | None  # server CPU seconds per wall second
    client_cpu: float  # the same for this process (all the clients)
    samples: list[tuple[float, int, int]]  # (seconds from the start, RSS, history bytes)
    load_before: list[float]
    load_after: list[float]
    gaps_over_250ms: int = 0
    stalls: list[dict[str, float]] = field(default_factory=list)  # see `stalls`
    client_lag_max_ms: float = 0.0  # the load clients' own event loop, at its latest

    @property
    def excess(self) -> int:
        """Bytes the server grew by beyond what its sessions recorded in the window."""
        return (self.rss_end - self.rss_start) - (self.history_end - self.history_start)

    @property
    def ok(self) -> bool:
        return self.growth < 0.05 and self.gap_max_ms <= 250.0

    def as_dict(self) -> dict[str, Any]:
        return asdict(self) | {"ok": self.ok, "excess_bytes": self.excess,
                               "growth_percent": self.growth * 100}


async def _soak(server: Server, cfg: BenchConfig,
                progress: Callable[[str], None]) -> SoakResult:
    n = cfg.soak_sessions
    load_before = _load()
    clients = [_LightClient(server.url) for _ in range(n)]
    lag = LoopLag()
    try:
        await _open_all(clients, SOAK_SETUP)
        lag.start()
        await asyncio.sleep(cfg.soak_warmup)  # compiles, caches and the allocator settle
        t0, c0, p0 = time.perf_counter(), server.cpu(), time.process_time()
        rss0, kids0, hist0 = server.rss() or 0, children_rss(server.pid), history_bytes(clients)
        samples = [(0.0, rss0, hist0)]
        end = t0 + cfg.soak_minutes * 60
        while (now := time.perf_counter()) < end:
            await asyncio.sleep(min(cfg.soak_sample, end - now))
            samples.append((time.perf_counter() - t0, server.rss() or 0,
                            history_bytes(clients)))
            if len(samples) % 12 == 0:
                s = samples[-1]
                progress(f"  {s[0]:5.0f} s: RSS {s[1] / 2**20:.0f} MB, "
                         f"history {s[2] / 2**20:.0f} MB")
        t1, c1, p1 = time.perf_counter(), server.cpu(), time.process_time()
        rss1, kids1 = server.rss() or 0, children_rss(server.pid)
        hist1 = history_bytes(clients, t1)
        samples.append((t1 - t0, rss1, hist1))
        p10, p99, gmax = _figures(clients, t0, t1)
        rates = [c.rate(t0, t1) for c in clients]
        frames = sum(j - i for i, j in (c._span(t0, t1) for c in clients))
        errors = sum(len(c.errors) for c in clients)
        over, worst = stalls(clients, t0, t1, lag)
    finally:
        await lag.stop()
        await asyncio.gather(*(c.close() for c in clients))
    # Recording is what a session is allowed to grow by (the user guide's figure); the rest is
    # what the issue asks to keep under 5 % of the start.
    growth = ((rss1 - rss0) - (hist1 - hist0)) / rss0 if rss0 else float("nan")
    return SoakResult(n, t1 - t0, rss0, rss1, max(s[1] for s in samples), kids0, kids1,
                      hist0, hist1, growth, gmax, p99, p10, float(np.median(rates)), frames,
                      errors, None if c0 is None or c1 is None else (c1 - c0) / (t1 - t0),
                      (p1 - p0) / (t1 - t0), samples, load_before, _load(), over, worst,
                      lag.worst_s * 1e3)


def soak(cfg: BenchConfig, progress: Callable[[str], None] = lambda s: None) -> SoakResult:
    """Run ``cfg.soak_sessions`` sessions at real time for ``cfg.soak_minutes`` on a new server."""
    with running_server() as server:
        return asyncio.run(_soak(server, cfg, progress))


def format_soak(res: SoakResult) -> str:
    """The soak's figures, one a line."""
    mb = 2**20
    rows = [
        ("sessions at real time, measured for", f"{res.sessions}, {res.seconds / 60:.1f} min "
         f"(after the warm-up)"),
        ("server RSS at start -> end (peak)", f"{res.rss_start / mb:.1f} -> "
         f"{res.rss_end / mb:.1f} MiB ({res.rss_peak / mb:.1f} MiB)"),
        ("history recorded at start -> end", f"{res.history_start / mb:.1f} -> "
         f"{res.history_end / mb:.1f} MiB (rows x columns x 8 bytes)"),
        ("growth beyond the history", f"{res.excess / mb:+.1f} MiB = {res.growth * 100:+.2f} % "
         "of the start  (target < 5 %)"),
        ("frame interval max / p99", f"{res.gap_max_ms:.0f} / {res.gap_p99_ms:.0f} ms  "
         "(target: none over 250 ms)"),
        ("real-time factor p10 / median", f"{res.p10:.3f} / {res.median:.3f}"),
        ("analysis worker RSS start -> end", f"{res.children_start / mb:.0f} -> "
         f"{res.children_end / mb:.0f} MiB"),
        ("CPU server / clients", ("-" if res.server_cpu is None else f"{res.server_cpu:.2f}")
         + f" / {res.client_cpu:.2f} s per s"),
        ("frame intervals over 250 ms", f"{res.gaps_over_250ms}; longest episodes: "
         + ("none" if not res.stalls else "; ".join(
             f"{e['longest_ms']:.0f} ms at {e['at_s']:.0f} s, {e['clients']} clients "
             f"(client loop {e['client_lag_ms']:.0f} ms late)" for e in res.stalls[:3]))),
        ("frames, errors", f"{res.frames}, {res.errors}"),
        ("load average before -> after", f"{res.load_before} -> {res.load_after}"),
        ("verdict", "ok" if res.ok else "over target"),
    ]
    w = max(len(k) for k, _ in rows)
    return "\n".join(f"{k.ljust(w)}  {v}" for k, v in rows)


# ---- abuse: victims at real time while one abuser misbehaves (in a process of its own)
@dataclass(frozen=True)
class AbuseScenario:
    """The victims' figures while ``name`` ran (``"quiet"``: nobody abusing).

    ``p10`` is the 10th-percentile real-time rate of the victims, ``gap_*_ms`` the wall-clock
    intervals between their frames; ``rss_*`` the server's resident bytes before the scenario
    and its peak during it; ``abuser`` what the abuser counted (requests, answers, refusals).
    """

    name: str
    p10: float
    gap_p99_ms: float
    gap_max_ms: float
    window: float
    rss_before: int
    rss_peak: int
    errors: int
    abuser: dict[str, Any] = field(default_factory=dict)
    gaps_over_250ms: int = 0
    stalls: list[dict[str, float]] = field(default_factory=list)  # see `stalls`
    rss_after: int = 0  # after the scenario and the quiet that follows it

    @property
    def ok(self) -> bool:
        return self.p10 >= THRESHOLD and self.gap_max_ms <= 250.0


@dataclass(frozen=True)
class AbuseResult:
    victims: int
    scenarios: list[AbuseScenario]
    load_before: list[float]
    load_after: list[float]
    client_lag_max_ms: float = 0.0  # the victims' own event loop, at its latest

    def as_dict(self) -> dict[str, Any]:
        return {"victims": self.victims, "load_before": self.load_before,
                "load_after": self.load_after, "client_lag_max_ms": self.client_lag_max_ms,
                "scenarios": {s.name: asdict(s) | {"ok": s.ok} for s in self.scenarios}}


ABUSES: dict[str, str] = {
    "flood": "50 history requests a second over the whole record",
    "slow_reader": "a raw socket that asks for history and never reads",
    "churn": "opens and closes connections as fast as it can",
    "fast": "six sessions at 'as fast as possible'",
}


async def _prefill(c: _LightClient, seconds: float, until: float = 1800.0) -> None:
    """Run ``c`` as fast as possible for a while, so that its record is long (a class's
    record after half an hour, up to 180,000 rows), then back at real time."""
    await c.ws.send(json.dumps({"type": "set_speed", "factor": 0}))
    end = time.perf_counter() + seconds
    while c.last_t < until and time.perf_counter() < end:
        await asyncio.sleep(0.1)
    await c.ws.send(json.dumps({"type": "set_speed", "factor": 1}))


async def _flood(url: str, cfg: BenchConfig, ready: Callable[[], None]) -> dict[str, Any]:
    c = _LightClient(url)
    await c.open(SOAK_SETUP)
    try:
        await _prefill(c, cfg.abuse_prefill)
        rows = int(c.last_t * RECORD_RATE) + 1
        ready()
        sent, end = 0, time.perf_counter() + cfg.abuse_window
        while time.perf_counter() < end:
            await c.ws.send(json.dumps({"type": "history", "t0": 0.0, "t1": c.last_t + 1.0,
                                        "max_points": PAGE_MAX_POINTS}))
            sent += 1
            await asyncio.sleep(0.02)
        await asyncio.sleep(0.5)  # the answers on their way
        return {"rows": rows, "requests": sent, "answers": c.counts.get("history", 0),
                "answer_mb": round(c.received / 2**20, 1), "errors": len(c.errors)}
    finally:
        await c.close()


def _ws_frame(text: str) -> bytes:
    """One masked websocket text frame, as a client must send it (RFC 6455)."""
    data = text.encode()
    mask = os.urandom(4)
    n = len(data)
    head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else
                            bytes([0x80 | 126]) + n.to_bytes(2, "big"))
    masked = bytes(b ^ mask[i % 4] for i, b in enumerate(data))
    return head + mask + masked


async def _slow_reader(url: str, cfg: BenchConfig, ready: Callable[[], None]
                       ) -> dict[str, Any]:
    # A bare socket: a websocket library reads (and buffers) what arrives whether or not it is
    # asked, which would move the pile-up into this process instead of the server.
    host, port = url.split("//", 1)[1].split("/", 1)[0].rsplit(":", 1)
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect((host, int(port)))
    sock.setblocking(False)
    reader, writer = await asyncio.open_connection(sock=sock)
    try:
        key = base64.b64encode(os.urandom(16)).decode()
        writer.write((f"GET /ws HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
                      "Connection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
                      f"Sec-WebSocket-Key: {key}\r\n\r\n").encode())
        head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), 10)
        if b" 101 " not in head.split(b"\r\n", 1)[0]:
            raise RuntimeError(f"the slow reader was refused: {head[:80]!r}")
        for m in ({"type": "hello", "session": None}, *SOAK_SETUP,
                  {"type": "set_speed", "factor": 0}):
            writer.write(_ws_frame(json.dumps(m)))

        async def drain_for(seconds: float) -> None:
            # Read and discard: until the record is long and the server has seen it back at
            # real time (a server holding a full queue reads no requests, set_speed included).
            end = time.perf_counter() + seconds
            while (left := end - time.perf_counter()) > 0:
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(reader.read(1 << 16), left)

        await drain_for(cfg.abuse_prefill)
        writer.write(_ws_frame(json.dumps({"type": "set_speed", "factor": 1})))
        await drain_for(1.0)
        ready()  # from here on nothing is read, ever
        sent, written, end = 0, 0, time.perf_counter() + cfg.abuse_window
        req = _ws_frame(json.dumps({"type": "history", "t0": 0.0, "t1": 1e9,
                                    "max_points": 20000}))
        while time.perf_counter() < end:
            writer.write(req)
            sent += 1
            # The server stops reading a connection whose answers are not taken: then this
            # socket's buffers fill and the writes wait, which is the point.
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(writer.drain(), max(end - time.perf_counter(), 0.01))
                written += 1
            await asyncio.sleep(0.05)
        return {"requests": sent, "requests_written": written,
                "unsent_bytes": writer.transport.get_write_buffer_size()}
    finally:
        writer.transport.abort()


async def _churn(url: str, cfg: BenchConfig, ready: Callable[[], None]) -> dict[str, Any]:
    from websockets.asyncio.client import connect

    counts = {"welcome": 0, "refused": 0, "failed": 0}
    retry: list[float] = []
    hello = json.dumps({"type": "hello", "session": None})

    async def one() -> None:
        try:
            async with asyncio.timeout(10):
                async with connect(url, max_size=2**24, open_timeout=10) as ws:
                    await ws.send(hello)
                    msg = orjson.loads(await ws.recv())
                    if msg.get("type") == "welcome":
                        counts["welcome"] += 1
                    else:
                        counts["refused"] += 1
                        if msg.get("retry_after") is not None:
                            retry.append(float(msg["retry_after"]))
        except Exception:  # noqa: BLE001  (a refused or reset connection is counted, not fatal)
            counts["failed"] += 1

    ready()
    t0 = time.perf_counter()
    sem = asyncio.Semaphore(20)

    async def bounded() -> None:
        async with sem:
            await one()

    await asyncio.gather(*(bounded() for _ in range(cfg.churn_connections)))
    spent = time.perf_counter() - t0
    # A new student now: admitted at once, or told when to retry, and admitted then.
    admitted, tries, t1 = None, 0, time.perf_counter()
    while admitted is None and time.perf_counter() - t1 < 90 and tries < 30:
        tries += 1
        wait = 1.0
        try:
            async with connect(url, max_size=2**24, open_timeout=10) as ws:
                await ws.send(hello)
                msg = orjson.loads(await ws.recv())
                if msg.get("type") == "welcome":
                    admitted = time.perf_counter() - t1
                else:
                    wait = float(msg.get("retry_after") or 1.0)
        except Exception:  # noqa: BLE001
            pass
        if admitted is None:
            await asyncio.sleep(min(wait, 10.0))
    # What the churn left behind (sessions in their grace period, their analyses) is measured
    # for the whole window, however fast the churn itself went.
    await asyncio.sleep(max(t0 + cfg.abuse_window - time.perf_counter(), 0.0))
    return counts | {"connections": cfg.churn_connections, "seconds": round(spent, 2),
                     "retry_after_max": max(retry, default=None),
                     "newcomer_admitted_after_s": None if admitted is None else
                     round(admitted, 2), "newcomer_tries": tries}


async def _fast(url: str, cfg: BenchConfig, ready: Callable[[], None]) -> dict[str, Any]:
    cs = [_LightClient(url) for _ in range(6)]
    await _open_all(cs, SOAK_SETUP)
    try:
        for c in cs:
            await c.ws.send(json.dumps({"type": "set_speed", "factor": 0}))
        await asyncio.sleep(0.5)
        ready()
        t0 = time.perf_counter()
        await asyncio.sleep(cfg.abuse_window)
        t1 = time.perf_counter()
        return {"rates": [round(c.rate(t0, t1), 1) for c in cs]}
    finally:
        await asyncio.gather(*(c.close() for c in cs))


_ABUSERS: dict[str, Callable[..., Any]] = {
    "flood": _flood, "slow_reader": _slow_reader, "churn": _churn, "fast": _fast}


def _abuser_main(url: str, name: str, cfg: BenchConfig, conn: Any) -> None:
    """Entry point of the abuser's process: its own interpreter and event loop, so that its
    work does not delay the victims' clients in theirs."""
    try:
        stats = asyncio.run(_ABUSERS[name](url, cfg, lambda: conn.send("ready")))
        conn.send(stats)
    except Exception as exc:  # noqa: BLE001  (said to the parent, which reports it)
        conn.send({"error": f"{type(exc).__name__}: {exc}"})
    finally:
        conn.close()


def _recv(conn: Any, timeout: float) -> Any:
    if not conn.poll(timeout):
        raise TimeoutError(f"the abuser said nothing in {timeout:g} s")
    return conn.recv()


async def _watch_rss(server: Server, peak: list[int], stop: asyncio.Event) -> None:
    while not stop.is_set():
        peak[0] = max(peak[0], server.rss() or 0)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), 0.25)


async def _scenario(server: Server, victims: Sequence[_LightClient], name: str,
                    cfg: BenchConfig, lag: LoopLag | None = None) -> AbuseScenario:
    rss0 = server.rss() or 0
    peak, stop = [rss0], asyncio.Event()
    watch = asyncio.create_task(_watch_rss(server, peak, stop))
    errors0 = sum(len(c.errors) for c in victims)
    loop = asyncio.get_running_loop()
    stats: dict[str, Any] = {}
    try:
        if name == "quiet":
            t0 = time.perf_counter()
            await asyncio.sleep(cfg.abuse_window)
        else:
            ctx = multiprocessing.get_context("spawn")
            mine, theirs = ctx.Pipe()
            proc = ctx.Process(target=_abuser_main, args=(server.url, name, cfg, theirs),
                               daemon=True)
            proc.start()
            try:
                first = await loop.run_in_executor(None, _recv, mine,
                                                   60 + cfg.abuse_prefill)
                t0 = time.perf_counter()
                stats = first if isinstance(first, dict) else await loop.run_in_executor(
                    None, _recv, mine, cfg.abuse_window + 150)
            finally:
                proc.join(10)
                if proc.is_alive():
                    proc.kill()
                    proc.join()
                mine.close()
        t1 = time.perf_counter()
    finally:
        stop.set()
        await watch
    p10, p99, gmax = _figures(victims, t0, t1)
    over, worst = stalls(victims, t0, t1, lag, top=3)
    return AbuseScenario(name, p10, p99, gmax, t1 - t0, rss0, peak[0],
                         sum(len(c.errors) for c in victims) - errors0, stats, over, worst)


async def _abuse(server: Server, cfg: BenchConfig, progress: Callable[[str], None],
                 names: Sequence[str]) -> AbuseResult:
    load_before = _load()
    victims = [_LightClient(server.url) for _ in range(cfg.abuse_victims)]
    out = []
    lag = LoopLag()
    try:
        await _open_all(victims, SOAK_SETUP)
        lag.start()
        await asyncio.sleep(cfg.warmup)
        for name in ("quiet", *names):
            progress(f"  {name} ...")
            sc = await _scenario(server, victims, name, cfg, lag)
            progress(f"  {name}: p10 {sc.p10:.3f}, gaps p99 {sc.gap_p99_ms:.0f} ms, max "
                     f"{sc.gap_max_ms:.0f} ms; {sc.abuser}")
            await asyncio.sleep(cfg.abuse_settle)  # the next starts from a quiet server
            out.append(replace(sc, rss_after=server.rss() or 0))
    finally:
        await lag.stop()
        await asyncio.gather(*(c.close() for c in victims))
    return AbuseResult(len(victims), out, load_before, _load(), lag.worst_s * 1e3)


def abuse(cfg: BenchConfig, progress: Callable[[str], None] = lambda s: None,
          names: Sequence[str] = tuple(ABUSES)) -> AbuseResult:
    """The victims' real time and frame gaps, quiet and then under each of ``names`` (keys of
    `ABUSES`), on a new server with the default limits (`DEFAULT_LIMITS`)."""
    unknown = set(names) - set(ABUSES)
    if unknown:
        raise ValueError(f"unknown abuse {sorted(unknown)}; known: {', '.join(ABUSES)}")
    with running_server(DEFAULT_LIMITS) as server:
        return asyncio.run(_abuse(server, cfg, progress, names))


def format_abuse(res: AbuseResult) -> str:
    """The abuse table: one row a scenario, the quiet baseline first."""
    lines = [f"{res.victims} victims at real time; one abuser at a time",
             "scenario      p10 RT  gap p99  gap max  gaps    server RSS before/peak/after  abuser",
             "              factor     (ms)     (ms)  >250ms                         (MiB)"]
    for s in res.scenarios:
        ab = ", ".join(f"{k} {v}" for k, v in s.abuser.items())
        lines.append(f"{s.name:12s}  {s.p10:6.3f}  {s.gap_p99_ms:7.0f}  {s.gap_max_ms:7.0f}  "
                     f"{s.gaps_over_250ms:6d}  {s.rss_before / 2**20:14.0f} / "
                     f"{s.rss_peak / 2**20:4.0f} / {s.rss_after / 2**20:4.0f}   {ab}"
                     + ("" if s.ok else "   (below target)"))
    lines.append(f"victims' own event loop late by {res.client_lag_max_ms:.0f} ms at worst")
    lines.append(f"load average before -> after: {res.load_before} -> {res.load_after}")
    return "\n".join(lines)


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
            "machine": machine(),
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
            with running_server(workers=cfg.workers) as server:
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
        lines += ["", "clients  median  p10    min    server CPU  client CPU  frames/s  "
                  "interval p99",
                  f"         (simulated s per wall s over {cfg.window:g} s)  (CPU s per s)"]
        lines += [f"{p.clients:7d}  {p.median:.3f}   {p.p10:.3f}  {p.min:.3f}  "
                  + ("   -  " if p.server_cpu is None else f"{p.server_cpu:6.2f}")
                  + f"      {p.client_cpu or 0:6.2f}"
                  + f"      {p.fps or 0:5.1f}  {p.gap_p99_ms or 0:7.0f} ms"
                  + ("" if p.ok else "  < 0.95") for p in rep.ladder]
    lines += ["", f"machine: {os.cpu_count()} CPUs, Python {sys.version.split()[0]}"]
    return "\n".join(lines)
