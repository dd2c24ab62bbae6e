"""Sessions: one live simulation per connected user (seed 2.3.5), kept through a reload.

A `Session` owns a `Simulation` and an asyncio task that advances it in real time, one period
(50 steps of 1 ms) per 50 ms tick at speed 1. Everything runs on the server's event loop, and
`Simulation.advance` never yields, so an inbound message is always handled *between* two advance
calls: a change applies at the next period boundary without any locking. Slow work (the analysis,
controller actions such as tuning) runs in worker threads on copies of what it needs.

The `SessionManager` creates sessions with unguessable ids (`secrets`), keeps a disconnected one
for a grace period so that reloading the tab resumes it with its whole history, then removes it.
See docs/protocol.md for every message.
"""

from __future__ import annotations

import asyncio
import logging
import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import protocol as pm
from .controller import ControlStructure
from .engine import ConfigError, Diverged, Simulation
from .export import column_info
from .history import HistoryFull
from .model import ParameterError
from .protocol import dumps
from .registry import Registry, UnknownModule
from .settings import Settings
from .signals import Signal
from .workers import Workers

__all__ = [
    "Session",
    "SessionManager",
    "Locked",
    "SessionLimit",
    "snapshot",
    "dumps",
    "HANDLED_ERRORS",
    "describe_error",
]

log = logging.getLogger("vcl.sessions")

#: A connection with more queued frames than this is too slow: further frames are dropped
#: (the history keeps every sample; the page can ask for it) rather than piling up in memory.
MAX_QUEUED_FRAMES = 40
ANALYSIS_DEBOUNCE = 0.03
PROGRESS_INTERVAL = 0.1
#: Rows a resumed page gets back at full resolution: as many as its chart keeps (chart.js
#: MAX_ROWS); older rows come on request, thinned (``history`` with t0, t1, max_points).
RESUME_ROWS = 20_000
#: Seconds a structural change may take before the page is told that the session is preparing.
PREPARING_NOTICE = 0.1


class Locked(Exception):
    """A change the instructor has locked (settings.locks)."""

    def __init__(self, field: str, what: str) -> None:
        self.field = field
        self.message = f"{what} is locked by the instructor"
        super().__init__(self.message)


class SessionLimit(RuntimeError):
    """The server holds as many sessions as it accepts."""


def snapshot(sim: Simulation) -> Simulation:
    """A copy of ``sim`` a worker thread may read while the original goes on running."""
    return sim.snapshot()


def _tf_coefficients(sim: Simulation) -> list[dict[str, Any]] | None:
    """The controller's transfer function per loop as num/den lists (the Controller tab)."""
    ctrl = sim.controller
    try:
        dt = ctrl.sample_time(ctrl.params) if ctrl.sampled else sim.settings.dt
        tf = ctrl.transfer_function(ctrl.params, dt)
    except Exception as exc:  # a module bug must not break the state message
        log.warning("transfer_function of %s failed: %r", sim.controller.name, exc)
        return None
    if tf is None:
        return None
    num = np.atleast_1d(np.asarray(tf.num[0][0], dtype=float)).tolist()
    den = np.atleast_1d(np.asarray(tf.den[0][0], dtype=float)).tolist()
    # dt is None for a continuous TF (in s), the sample time for a discrete one (in z).
    ts = None if not tf.dt else (float(dt) if tf.dt is True else float(tf.dt))
    return [{"mv": mv, "pv": pv, "num": num, "den": den, "dt": ts} for mv, pv in sim.loops]




#: Seconds of wall time a session may fall behind before the lag is dropped.
MAX_LAG = 1.0
#: Periods a session may advance in one tick while it catches up.
CATCH_UP = 2


@dataclass
class _Analysis:
    handle: asyncio.TimerHandle | None = None
    busy: bool = False
    again: bool = False
    pv: str | None = None  # the loop shown, chosen by the page; None = the first


class Session:
    """One user's lab: a simulation, its pacing task, and the connection it talks to.

    Parameters
    ----------
    sid
        The session id (from `secrets`).
    sim
        The simulation.
    manager
        The owner (registry, settings, worker threads).
    """

    def __init__(self, sid: str, sim: Simulation, manager: SessionManager) -> None:
        self.id = sid
        self.sim = sim
        self.manager = manager
        self.running = False
        self.speed = 1.0
        self.epoch = 0  # counts Clear and plant swaps: the page restarts its chart on a new one
        self.stopped_reason: str | None = None
        self._halt: tuple[str, str] | None = None  # why the run must stop after this tick
        self.connected_at: float | None = None
        self.expires_at: float | None = None
        self._send: Callable[[str, bool], None] | None = None
        self._queued: Callable[[], int] = lambda: 0
        self._kick: Callable[[], None] | None = None
        self._wake = asyncio.Event()
        self._task: asyncio.Task[None] | None = None
        self._analysis = _Analysis()
        self.action: str | None = None
        #: What the session is preparing in a worker (a new structure compiling), or None.
        self.preparing: str | None = None
        self.closed = False

    # ------------------------------------------------------------------ connection
    def attach(
        self,
        send: Callable[[str, bool], None],
        queued: Callable[[], int],
        kick: Callable[[], None] | None = None,
    ) -> None:
        """Route outbound messages to a connection: ``send(text, is_frame)``.

        A connection already attached (the same session opened in a second tab) is told so and
        closed with ``kick``: one session, one page.
        """
        if self._send is not None and self._send != send:
            self.send({"type": "notice", "reason": "replaced", "message": "this session was "
                       "opened in another tab or window; this one is disconnected"})
            if self._kick is not None:
                self._kick()
        self._send, self._queued, self._kick = send, queued, kick
        self.expires_at = None

    def detach(self, send: Callable[[str, bool], None]) -> bool:
        """Forget ``send`` if it is still the current connection; True when it was."""
        if self._send == send:  # bound methods: equal, never identical
            self._send, self._queued, self._kick = None, lambda: 0, None
            return True
        return False

    @property
    def connected(self) -> bool:
        return self._send is not None

    def send(self, msg: dict[str, Any]) -> None:
        if self._send is not None:
            self._send(dumps(msg), False)

    def error(self, field: str, message: str, request: str | None = None, **extra: Any) -> None:
        self.send({"type": "error", "field": field, "message": message, "request": request,
                   **extra})

    # ------------------------------------------------------------------ state
    def locks(self) -> dict[str, object]:
        return self.manager.settings.locks.active()

    def state(self) -> dict[str, Any]:
        """The whole configuration as the page needs it (the "state" message)."""
        sim = self.sim
        d = sim.describe()
        try:  # a plugin's faulty notes() must not cost the page its state
            notes = [str(n) for n in sim.controller.notes()]
        except Exception as exc:  # noqa: BLE001
            notes = [f"{sim.controller.name}: notes() failed ({exc})"]
        d.update(
            type="state",
            session=self.id,
            plant_title=sim.plant.title,
            controller_title=sim.controller.title,
            loop="closed" if sim.mode == "auto" else "open",
            running=self.running,
            speed=self.speed,
            columns=column_info(sim),
            transfer_functions=_tf_coefficients(sim),
            locks=self.locks(),
            rows=sim.history.rows,
            epoch=self.epoch,
            period=sim.settings.period_steps * sim.settings.dt,
            record_dt=sim.settings.record_every * sim.settings.dt,
            action=self.action,
            stopped_reason=self.stopped_reason,
            dead_time=sim.dead_time(),
            controller_notes=notes,
            # The declarations of the modules as built (a plant's size, a controller's
            # parameters may follow structural parameters): the page builds its controls,
            # signal targets and traces from these, never from a default instance.
            plant_info=type(sim.plant).info(sim.plant),
            controller_info=type(sim.controller).info(sim.controller),
            preparing=self.preparing,
            overruns={"count": sim.overruns[0], "worst": sim.overruns[1]},
        )
        return d

    def send_state(self) -> None:
        self.send(self.state())

    def history_message(self, reason: str, t0: float | None = None, t1: float | None = None,
                        max_points: int | None = None) -> dict[str, Any]:
        """A window of the history (``t0`` None: the last `RESUME_ROWS` rows, whole).

        Costs what it returns, not what is recorded (`vcl.history.History.window`); reads a
        snapshot, so a worker thread may build it while the run goes on.
        """
        sim = self.sim
        h = sim.history.snapshot()
        if t0 is None:
            start = max(sim.t - RESUME_ROWS * sim.settings.record_every * sim.settings.dt, 0.0)
            cols, data = h.window(start, float("inf"), RESUME_ROWS)
        else:
            cols, data = h.window(t0, t1 if t1 is not None else sim.t, max_points or 2000)
        return {"type": "history", "reason": reason, "columns": cols, "rows": data,
                "t0": t0, "t1": t1, "t": sim.t, "epoch": self.epoch}

    # ------------------------------------------------------------------ the pacing task
    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._run(), name=f"vcl-{self.id[:6]}")

    async def close(self) -> None:
        self.closed = True
        self._wake.set()
        if self._analysis.handle is not None:
            self._analysis.handle.cancel()
        if self._task is not None:
            self._task.cancel()
            try:
                await self._task
            except asyncio.CancelledError:
                pass

    def set_running(self, running: bool) -> None:
        self.running = running
        if running:
            self.stopped_reason = None
            self._wake.set()

    async def _run(self) -> None:
        """Pace the simulation against the wall clock.

        Simulated time is anchored to the wall clock: each tick advances the steps owed since
        the anchor, so a late wake-up (a busy event loop) is made good at the next tick instead
        of being lost. Catching up is bounded (`CATCH_UP` periods per tick, so a hiccup never
        looks like fast-forward), and a lag beyond `MAX_LAG` seconds (a host that cannot keep
        up, a compile) is dropped by re-anchoring.
        """
        loop = asyncio.get_running_loop()
        st = self.sim.settings
        tick = st.period_steps * st.dt  # one period of simulated time per tick at speed 1
        budget = self.manager.settings.tick_budget
        anchor: tuple[float, int, float] | None = None  # (wall time, step count, speed)
        next_tick = loop.time()
        while not self.closed:
            if not self.running:
                self._wake.clear()
                await self._wake.wait()
                next_tick = loop.time()
                anchor = None
                continue
            now = loop.time()
            if self.speed == 0:
                rows = self._advance_for(budget)
                anchor = None
            else:
                steps_per_s = self.speed / st.dt
                if anchor is None or anchor[2] != self.speed or self.sim.k < anchor[1]:
                    # (Re)start, a new speed, or a Clear: owe one period now.
                    anchor = (now - tick, self.sim.k, self.speed)
                owed = anchor[1] + (now - anchor[0]) * steps_per_s - self.sim.k
                if owed > MAX_LAG * steps_per_s:
                    anchor = (now - tick, self.sim.k, self.speed)
                    owed = tick * steps_per_s
                cap = CATCH_UP * st.period_steps * max(self.speed, 1.0)
                n = int(min(max(owed, 0.0), cap))
                # Whole record intervals only (the rest is owed to the next tick): chunks then
                # keep to the few compiled shapes (vcl.engine.chunk_length).
                rows = self._advance_steps(n - n % st.record_every, budget)
            if rows is not None:
                try:
                    self._send_frame(rows)
                except Exception as exc:  # a bug here must stop this run, not kill the task
                    log.exception("session %s: sending a frame failed", self.id[:6])
                    self._halt = self._halt or (f"the server could not send a frame: {exc}",
                                                "error")
            if self._halt is not None:
                message, reason = self._halt
                self._halt = None
                self._stop(message, reason)
            next_tick += tick
            now = loop.time()
            if now - next_tick > tick:
                next_tick = now  # the cadence slips; the simulated time does not
            await asyncio.sleep(max(0.0, next_tick - now))

    def _advance_steps(self, n: int, budget: float) -> np.ndarray | None:
        """Advance ``n`` steps in periods, stopping early when the CPU budget is spent."""
        period = self.sim.settings.period_steps
        parts: list[np.ndarray] = []
        start = time.perf_counter()
        while n > 0 and self._halt is None:
            k = min(n, period)
            parts.append(self._advance(k))
            n -= k
            if time.perf_counter() - start > budget:
                break  # asked for more than one core can give: run slower, starve nobody
        return np.concatenate(parts) if parts else self._empty()

    def _advance_for(self, budget: float) -> np.ndarray | None:
        """As fast as possible: whole periods until the tick's CPU budget is spent."""
        period = self.sim.settings.period_steps
        parts: list[np.ndarray] = []
        start = time.perf_counter()
        while self.running and self._halt is None and time.perf_counter() - start < budget:
            parts.append(self._advance(period))
        return np.concatenate(parts) if parts else self._empty()

    def _empty(self) -> np.ndarray:
        return np.empty((0, len(self.sim.history.columns)))

    def _advance(self, n: int) -> np.ndarray:
        """Rows of ``n`` steps; on a failure, the rows before it, and `_halt` says why."""
        try:
            return self.sim.advance(n)
        except Diverged as exc:
            # The good steps before the blow-up are in the history: they go out in this tick's
            # frame, in order, and the run stops after it (see _run).
            self._halt = (str(exc), "diverged")
            return exc.rows if exc.rows.size else self._empty()
        except HistoryFull as exc:
            self._halt = (str(exc), "history_full")
        except Exception as exc:  # a module bug stops this run only, never the server
            log.exception("session %s: advance failed", self.id[:6])
            self._halt = (f"the simulation failed: {exc}", "error")
        return self._empty()

    def _stop(self, message: str, reason: str) -> None:
        self.running = False
        self.stopped_reason = reason
        self.error("simulation", message, None)
        self.send({"type": "stopped", "reason": reason, "message": message, "t": self.sim.t})
        self.send_state()

    def _send_frame(self, rows: np.ndarray) -> None:
        if self._send is None:
            return
        if self._queued() > MAX_QUEUED_FRAMES:
            return  # the client cannot keep up; the samples stay in the history
        msg = {"type": "frame", "columns": self.sim.history.columns, "rows": rows,
               "t": self.sim.t, "running": self.running, "epoch": self.epoch}
        self._send(dumps(msg), True)

    # ------------------------------------------------------------------ inbound messages
    async def handle(self, msg: Any) -> None:
        """Apply one validated inbound message (a `vcl.protocol` model).

        Raises
        ------
        ConfigError, ParameterError, UnknownModule, Locked, ValueError
            Turned into an "error" message by the connection; nothing else changes.
        """
        match msg:
            case pm.Hello():
                raise ConfigError("type", "hello is only accepted as the first message")
            case pm.Ping():
                self.send({"type": "pong", "t": self.sim.t})
            case pm.Run() | pm.Stop():
                self.set_running(isinstance(msg, pm.Run))
                self.send_state()
            case pm.Clear():
                self._on_clear(msg)
            case pm.SetSpeed():
                self.speed = float(msg.factor)
                self.send_state()
            case pm.SetParams():
                await self._on_set_params(msg)
            case pm.SetPlant():
                await self._on_set_plant(msg)
            case pm.SetController():
                await self._on_set_controller(msg)
            case pm.SetMode():
                await self._on_set_mode(msg)
            case pm.SetPairing():
                await self._on_set_pairing(msg)
            case pm.SetStructure():
                await self._on_set_structure(msg)
            case pm.SetBias():
                self.sim.set_bias(msg.mv, msg.value)
                self.send_state()
            case pm.SetSignal():
                self.sim.set_signal(msg.target, _signal(msg.signal.model_dump()))
                self.send_state()
            case pm.SetSetpoint():
                self._on_set_setpoint(msg)
            case pm.HistoryRequest():
                await self._on_history(msg)
            case pm.Analyse():
                self._on_analyse(msg)
            case pm.RunAction():
                self._on_action(msg)
            case _:
                raise ConfigError("type", f"{msg.type!r} is not accepted at this point")

    async def _prepared(self, what: str, change: Callable[[Simulation], None]) -> None:
        """Apply a change that may need a new compiled structure, compiling it off the loop.

        The change is first made on a copy in the compile worker, which compiles and warms the
        new structure into the shared cache; meanwhile the session runs on with its old program
        and says that it is preparing. Then the change is made here, where it finds everything
        compiled. A change that fails in the worker leaves the session exactly as it was.
        """
        snap = snapshot(self.sim)

        def rehearse() -> None:
            change(snap)
            snap.prepare()

        fut = asyncio.get_running_loop().run_in_executor(self.manager.workers.compiler,
                                                         rehearse)
        # Only a change that takes a while is announced: the usual one (a program already
        # compiled) answers with one state message, as any other change does.
        done, _ = await asyncio.wait({fut}, timeout=PREPARING_NOTICE)
        if not done:
            self.preparing = what
            self.send_state()
        try:
            await fut
        finally:
            self.preparing = None
        if not self.closed:
            change(self.sim)

    def _on_clear(self, msg: Any) -> None:
        self.sim.clear()
        self.epoch += 1
        self.stopped_reason = None
        self.send_state()
        self.request_analysis()

    async def _on_set_params(self, msg: Any) -> None:
        locks = self.manager.settings.locks
        locked = locks.plant_params if msg.target == "plant" else locks.controller_params
        if locked:
            raise Locked("values", f"changing the {msg.target} parameters")

        def change(sim: Simulation) -> None:
            if msg.target == "plant":
                sim.set_plant_params(msg.values)
            else:
                sim.set_controller_params(msg.values)

        if self._structural(msg.target, msg.values):
            await self._prepared(f"rebuilding the {msg.target}", change)
        else:
            change(self.sim)
        self.changed()

    def _structural(self, target: str, values: dict[str, float]) -> bool:
        """Whether a parameter change may need a new compiled program (a rebuild, or a dead
        time that appears or vanishes)."""
        module = self.sim.plant if target == "plant" else self.sim.controller
        declared = {p.name: p for p in module.parameters}
        if any(name in declared and not declared[name].live for name in values):
            return True
        if target == "plant":
            if self.sim.controller.follows_plant:
                return True  # the controller is rebuilt for the new plant model
            new = {**module.params, **{k: v for k, v in values.items() if k in declared}}
            try:
                return (module.dead_time(new) > 0) != (self.sim.dead_time() > 0)
            except Exception:  # noqa: BLE001 - the change itself will say what is wrong
                return False
        return False

    def _check_swap(self, kind: str, lock: str | None, name: str) -> None:
        """Refuse a plant or controller swap that a lock forbids or a running action needs."""
        if lock is not None and name != lock:
            raise Locked("name", f"the {kind} ({lock})")
        if self.action is not None:
            raise ConfigError("name", f"the action {self.action!r} is still running")

    async def _on_set_plant(self, msg: Any) -> None:
        self._check_swap("plant", self.manager.settings.locks.plant, msg.name)
        cls = self.manager.registry.plant(msg.name)
        if cls is type(self.sim.plant):
            self.send_state()
            return
        lock = self.manager.settings.locks.mode

        def change(sim: Simulation) -> None:
            sim.set_plant(cls)
            if lock is not None and sim.mode != lock:
                sim.set_mode(lock)

        await self._prepared(f"switching to the plant {cls.title or cls.name}", change)
        self.epoch += 1
        self.changed()

    async def _on_set_controller(self, msg: Any) -> None:
        self._check_swap("controller", self.manager.settings.locks.controller, msg.name)
        cls = self.manager.registry.controller(msg.name)
        if cls is not type(self.sim.controller):
            await self._prepared(f"switching to the controller {cls.title or cls.name}",
                                 lambda sim: sim.set_controller(cls))
        self.changed()

    async def _on_set_mode(self, msg: Any) -> None:
        lock = self.manager.settings.locks.mode
        if lock is not None and msg.mode != lock:
            raise Locked("mode", f"the mode ({lock})")
        if msg.mode != self.sim.mode:
            await self._prepared("closing the loop" if msg.mode == "auto" else
                                 "opening the loop", lambda sim: sim.set_mode(msg.mode))
        self.changed()

    async def _on_set_pairing(self, msg: Any) -> None:
        if self.manager.settings.locks.pairing:
            raise Locked("pairing", "the pairing")
        loops = tuple((mv, pv) for mv, pv in msg.pairing)
        await self._prepared("re-pairing the loops", lambda sim: sim.set_pairing(loops))
        self.changed()

    async def _on_set_structure(self, msg: Any) -> None:
        if self.manager.settings.locks.pairing:
            raise Locked("pairing", "the control structure")
        structure = ControlStructure(tuple(msg.mvs), tuple(msg.cvs))
        await self._prepared("changing the control structure",
                             lambda sim: sim.set_structure(structure))
        self.changed()

    def _on_set_setpoint(self, msg: Any) -> None:
        pvs = [pv for _, pv in self.sim.loops]
        pv = msg.pv if msg.pv is not None else pvs[0]
        if pv not in pvs:
            raise ConfigError("pv", f"{pv!r} is not a process variable of a loop "
                              f"(loops: {', '.join(pvs)})")
        self.sim.set_signal(f"setpoint:{pv}", Signal(kind="constant", offset=float(msg.value)))
        self.send_state()

    async def _on_history(self, msg: Any) -> None:
        if msg.t1 < msg.t0:
            raise ConfigError("t1", "must not be before t0")
        # In a worker: a window costs what it returns, but 4,000 rows of a wide record still
        # take milliseconds to gather and encode, which no other session should wait for.
        text = await asyncio.get_running_loop().run_in_executor(
            self.manager.workers.threads,
            lambda: dumps(self.history_message("request", msg.t0, msg.t1, msg.max_points)))
        if self._send is not None:
            self._send(text, False)

    def _on_analyse(self, msg: Any) -> None:
        if msg.pv is not None:
            pvs = [pv for _, pv in self.sim.loops]
            if msg.pv not in pvs:
                raise ConfigError("pv", f"{msg.pv!r} is not the process variable of a loop "
                                  f"(loops: {', '.join(pvs)})")
        self._analysis.pv = msg.pv
        self.request_analysis(delay=0.0)

    def _on_action(self, msg: Any) -> None:
        ctrl = self.sim.controller
        names = [a.name for a in ctrl.actions]
        if msg.name not in names:
            raise ConfigError("name", f"the controller {ctrl.name} has no action {msg.name!r} "
                              f"(actions: {', '.join(names) or 'none'})")
        if self.manager.settings.locks.controller_params:
            raise Locked("name", "changing the controller parameters")
        if self.action is not None:
            raise ConfigError("name", f"the action {self.action!r} is still running")
        self.action = msg.name
        # What the action works on is taken now, at the request, not when its task starts.
        snap = snapshot(self.sim)
        self.send_state()
        asyncio.get_running_loop().create_task(self._run_action(msg.name, snap))

    def _apply_mode_lock(self) -> None:
        lock = self.manager.settings.locks.mode
        if lock is not None and self.sim.mode != lock:
            self.sim.set_mode(lock)

    def changed(self) -> None:
        """A change the state and the analysis depend on."""
        self.send_state()
        self.request_analysis()

    # ------------------------------------------------------------------ analysis (worker thread)
    def request_analysis(self, delay: float = ANALYSIS_DEBOUNCE) -> None:
        """Recompute the analysis soon; changes within ``delay`` are folded into one run."""
        if self.closed:
            return
        a = self._analysis
        if a.busy:
            a.again = True
            return
        if a.handle is not None:
            a.handle.cancel()
        loop = asyncio.get_running_loop()
        a.handle = loop.call_later(delay, lambda: loop.create_task(self._analyse()))

    async def _analyse(self) -> None:
        a = self._analysis
        a.handle, a.busy, a.again = None, True, False
        try:
            snap = snapshot(self.sim)
            pv = a.pv if a.pv in snap.structure.cvs else None
            result = await self.manager.workers.analyse(snap, pv)
            if not self.closed:
                self.send({**dict(result), "type": "analysis", "epoch": self.epoch})
        except Exception as exc:
            log.warning("session %s: analysis failed: %r", self.id[:6], exc)
            self.error("analysis", f"the analysis failed: {exc}", "analyse")
        finally:
            a.busy = False
        if a.again and not self.closed:
            self.request_analysis()

    # ------------------------------------------------------------------ actions (worker thread)
    async def _run_action(self, name: str, snap: Simulation) -> None:
        loop = asyncio.get_running_loop()
        ctrl, plant = snap.controller, snap.plant
        last = [0.0]

        def progress(fraction: float, text: str = "") -> None:
            # Called from the worker thread: throttle there, then hand over to the loop.
            now = time.monotonic()
            if now - last[0] < PROGRESS_INTERVAL and fraction < 1.0:
                return
            last[0] = now
            msg = {"type": "action_progress", "name": name, "fraction": float(fraction),
                   "text": str(text)}
            loop.call_soon_threadsafe(self.send, msg)

        try:
            result = await loop.run_in_executor(self.manager.workers.threads, ctrl.run_action,
                                                name, plant, progress)
        except Exception as exc:
            self.action = None
            log.warning("session %s: action %s failed: %r", self.id[:6], name, exc)
            self.error("action", f"{name}: {exc}", "action")
            self.send_state()
            return
        self.action = None
        params = dict(result.params)
        applied = False
        note = ""
        # Apply at this boundary, unless the user swapped the controller or the plant meanwhile
        # (set_plant and set_controller are refused while an action runs; a Clear is not).
        same = type(self.sim.controller) is type(ctrl) and type(self.sim.plant) is type(plant)
        if params and same:
            try:
                self.sim.set_controller_params(params)
                applied = True
            except (ConfigError, ParameterError) as exc:
                note = f"the result was not applied: {exc}"
        elif params:
            note = "the controller was changed meanwhile: the result was not applied"
        self.send({"type": "action_result", "name": name, "message": result.message,
                   "params": params, "details": result.details, "applied": applied,
                   "note": note})
        self.changed()


def _signal(values: dict[str, Any]) -> Signal:
    try:
        return Signal(**values)
    except ValueError as exc:
        field, _, message = str(exc).partition(": ")
        raise ConfigError(f"signal.{field}", message or str(exc)) from None


class SessionManager:
    """All sessions of one server process.

    Parameters
    ----------
    registry
        Where plants and controllers are looked up.
    settings
        Grace period, limits, locks and the default modules.
    """

    def __init__(self, registry: Registry, settings: Settings) -> None:
        self.registry = registry
        self.settings = settings
        self.sessions: dict[str, Session] = {}
        self.workers = Workers(settings.analysis_processes)
        self._expiry: dict[str, asyncio.TimerHandle] = {}

    def _default(self, kind: str) -> Any:
        table = self.registry.plants if kind == "plant" else self.registry.controllers
        locks = self.settings.locks
        wanted = (locks.plant or self.settings.default_plant if kind == "plant"
                  else locks.controller or self.settings.default_controller)
        if wanted in table:
            return table[wanted]
        if not table:
            raise SessionLimit(f"no {kind} is registered on this server")
        return next(iter(table.values()))

    def create(self) -> Session:
        """A new session with the default plant and controller, its task started.

        When the server is full, the session whose tab closed longest ago (at least
        ``settings.evict_after`` seconds) gives its slot up; otherwise `SessionLimit`, and
        `retry_after` says when to try again.
        """
        if len(self.sessions) >= self.settings.max_sessions and not self._evict_one():
            raise SessionLimit(f"the server holds its maximum of {self.settings.max_sessions} "
                               f"sessions; try again in {self.retry_after():.0f} s")
        sim = Simulation(self._default("plant")(), self._default("controller")())
        sid = secrets.token_urlsafe(24)
        session = Session(sid, sim, self)
        session._apply_mode_lock()
        self.sessions[sid] = session
        session.start()
        log.info("session %s created (%d open)", sid[:6], len(self.sessions))
        return session

    def get(self, sid: str) -> Session | None:
        return self.sessions.get(sid)

    def resume(self, sid: str | None) -> Session | None:
        """The session ``sid`` if it still exists; its removal is called off."""
        if not sid:
            return None
        session = self.sessions.get(sid)
        if session is None:
            return None
        handle = self._expiry.pop(sid, None)
        if handle is not None:
            handle.cancel()
        return session

    def release(self, session: Session) -> None:
        """The connection closed: remove the session after the grace period."""
        loop = asyncio.get_running_loop()
        old = self._expiry.pop(session.id, None)
        if old is not None:
            old.cancel()
        session.expires_at = time.time() + self.settings.grace_period
        self._expiry[session.id] = loop.call_later(
            self.settings.grace_period, lambda: loop.create_task(self._expire(session.id))
        )

    # -- slots of closed tabs (issue 13): a full server lends them to new students -------------
    def _closed_for(self, session: Session, now: float) -> float:
        """Seconds since ``session``'s tab closed (-1 while it is connected)."""
        if session.connected or session.expires_at is None:
            return -1.0
        return now - (session.expires_at - self.settings.grace_period)

    def _evict_one(self) -> bool:
        """Remove the session closed longest ago, if that is ``evict_after`` or more."""
        now = time.time()
        closed = [(self._closed_for(s, now), s) for s in self.sessions.values()]
        age, victim = max(closed, key=lambda c: c[0], default=(-1.0, None))
        if victim is None or age < self.settings.evict_after:
            return False
        handle = self._expiry.pop(victim.id, None)
        if handle is not None:
            handle.cancel()
        del self.sessions[victim.id]
        asyncio.get_running_loop().create_task(victim.close())
        log.info("session %s gave its slot to a new one (closed %.0f s ago)", victim.id[:6], age)
        return True

    def retry_after(self) -> float:
        """Seconds until a full server can take a new session, as far as it can tell."""
        now = time.time()
        waits = [self.settings.evict_after - age for s in self.sessions.values()
                 if (age := self._closed_for(s, now)) >= 0]
        # Every session in use: a slot frees when a tab closes, evict_after later at the earliest.
        return max(1.0, min(waits, default=self.settings.evict_after))

    async def _expire(self, sid: str) -> None:
        self._expiry.pop(sid, None)
        session = self.sessions.get(sid)
        if session is None or session.connected:
            return
        del self.sessions[sid]
        await session.close()
        log.info("session %s removed after its grace period (%d open)", sid[:6],
                 len(self.sessions))

    async def close(self) -> None:
        for handle in self._expiry.values():
            handle.cancel()
        self._expiry.clear()
        for session in list(self.sessions.values()):
            await session.close()
        self.sessions.clear()
        self.workers.shutdown()


# Errors a message can cause; the connection turns them into an "error" reply.
HANDLED_ERRORS = (ConfigError, ParameterError, UnknownModule, Locked, ValueError)


def describe_error(exc: BaseException) -> tuple[str, str]:
    """``(field, message)`` of an error raised while handling a message."""
    if isinstance(exc, ConfigError | Locked):
        return exc.field, exc.message
    if isinstance(exc, ParameterError):
        return exc.name, exc.message
    if isinstance(exc, UnknownModule):
        return "name", exc.message
    return "message", str(exc)

