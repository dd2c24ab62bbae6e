"""One user's lab: a simulation, its pacer, and the connection it talks to (seed 2.3.5).

The session is the core the other modules of this package serve: `pacer` advances its
simulation against the wall clock, `handlers` apply its inbound messages, and the manager's
`vcl.workers` run its slow work (compiles, analyses, actions) on copies of what they need.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import messages as msgs
from ..engine import ConfigError, Simulation
from ..export import column_info
from ..labs import Lab, LabLocked
from ..labs.lab import is_free
from ..labs.replay import check_run
from ..model import ParameterError
from ..protocol import dumps
from ..recording import Player, RunFile, start_simulation
from . import handlers
from .lab_checks import run_checks
from .lecture import RELAYED, Lecture
from .pacer import Pacer

if TYPE_CHECKING:
    from .manager import SessionManager

__all__ = ["Session", "snapshot", "RESUME_ROWS"]

log = logging.getLogger("vcl.sessions")

#: A connection with more queued frames than this is too slow: further frames are dropped
#: (the history keeps every sample; the page can ask for it) rather than piling up in memory.
MAX_QUEUED_FRAMES = 40
ANALYSIS_DEBOUNCE = 0.03
PROGRESS_INTERVAL = 0.1
#: Rows a resumed page gets back at full resolution: as many as its chart keeps (chart.js
#: MAX_ROWS); older rows come on request, thinned (``history`` with t0, t1, max_points).
RESUME_ROWS = 20_000


def snapshot(sim: Simulation) -> Simulation:
    """A copy of ``sim`` a worker thread may read while the original goes on running."""
    return sim.snapshot()


@dataclass
class _TransferMemo:
    """The last controller transfer function a session's state message carried, and what it
    was computed for (the controller and its parameters, and the plant's: an MPC's law follows
    its plant model): python-control's ``minreal`` takes about a millisecond on the event loop,
    and most state messages (a mode, a signal, a run's start) change none of them."""

    controller: object = None
    params: dict[str, Any] = field(default_factory=dict)
    key: tuple = ()
    value: list[dict[str, Any]] | None = None

    def get(self, sim: Simulation) -> list[dict[str, Any]] | None:
        ctrl = sim.controller
        key = (sim.settings.dt, sim.loops, sim.plant)
        params = {**sim.plant.params, **{f"controller:{k}": v for k, v in ctrl.params.items()}}
        try:
            same = ctrl is self.controller and key == self.key and params == self.params
        except (TypeError, ValueError):  # parameters that do not compare (an array)
            same = False
        if not same:
            self.controller, self.params, self.key = ctrl, params, key
            self.value = _tf_coefficients(sim)
        return self.value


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
        The session id (from `secrets`): a bearer token, never logged.
    sim
        The simulation.
    manager
        The owner (registry, settings, workers).
    tag
        What the logs call the session ("#12").
    lab
        The lab it was started in (its version of that moment: a later edit of the file
        applies to later sessions); the manager's default lab when omitted.
    """

    def __init__(self, sid: str, sim: Simulation, manager: SessionManager,
                 tag: str = "", lab: Lab | None = None) -> None:
        self.id = sid
        self.tag = tag
        self.sim = sim
        self.manager = manager
        self.lab: Lab = lab or manager.default_lab
        #: The name the student typed (None: anonymous) and the per-student draws of the lab.
        self.student: str | None = None
        self.draws: dict[str, float] = {}
        self.seed_from = "the session"
        #: Opened with the instructor's link (it may broadcast), and its broadcast if on.
        self.instructor = False
        #: The lectures that show this session to followers (a broadcast, an instructor's watch).
        self.audiences: list[Lecture] = []
        self.checks_met: int | None = None  # of the lab's checks, when last judged
        self.running = False
        self.speed = self.lab.file.speed.value  # the speed the lab starts at (1: real time)
        self.epoch = 0  # counts Clear and plant swaps: the page restarts its chart on a new one
        self.stopped_reason: str | None = None
        self.connected_at: float | None = None
        self.expires_at: float | None = None
        self._send: Callable[[str, bool], None] | None = None
        self._queued: Callable[[], int] = lambda: 0
        self._kick: Callable[[], None] | None = None
        self.pacer = Pacer(self)
        self._task: asyncio.Task[None] | None = None
        self._checks_task: asyncio.Task[None] | None = None
        self._analysis = _Analysis()
        self._transfer = _TransferMemo()
        self.action: str | None = None
        #: What the session is preparing in a worker (a new structure compiling), or None.
        self.preparing: str | None = None
        #: Said once to the page that resumes a session restored from Redis (`Keeper`).
        self.restored_notice: msgs.Notice | None = None
        #: A run file played back (`vcl.recording.Player`; the pacer makes its changes).
        self.player: Player | None = None
        #: In a lab: the run file played back read-only, kept after its end until Clear goes
        #: back to the lab's start (None: the session's own run, or the free lab).
        self.played: Player | None = None
        #: (controller, sample, epoch) of the prediction the page was last sent.
        self._sent_prediction: tuple[int, int, int] | None = None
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
            self.send(msgs.Notice(reason="replaced", message="this session was "
                       "opened in another tab or window; this one is disconnected"))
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

    def send(self, msg: msgs.BaseModel) -> None:
        """Send an outbound message (a `vcl.messages` model); a broadcast's followers get
        what shows the run (`vcl.sessions.lecture.RELAYED`), encoded once."""
        relay = bool(self.audiences) and getattr(msg, "type", None) in RELAYED
        if self._send is None and not relay:
            return
        text = dumps(msg)
        if self._send is not None:
            self._send(text, False)
        if relay:
            for lecture in self.audiences:
                lecture.relay(msg, text, False)

    def error(self, field: str, message: str, request: str | None = None, **extra: Any) -> None:
        self.send(msgs.Error(field=field, message=message, request=request, **extra))

    # ------------------------------------------------------------------ state
    def locks(self) -> dict[str, object]:
        """What the lab holds for the present modules: what the page disables."""
        return self.lab.rules.describe(self.sim)

    def state(self) -> msgs.State:
        """The whole configuration as the page needs it (the "state" message)."""
        sim = self.sim
        d = sim.describe()
        try:  # a plugin's faulty notes() must not cost the page its state
            notes = [str(n) for n in sim.controller.notes()]
        except Exception as exc:  # noqa: BLE001
            notes = [f"{sim.controller.name}: notes() failed ({exc})"]
        d.update(
            session=self.id,
            plant_title=sim.plant.title,
            controller_title=sim.controller.title,
            loop="closed" if sim.mode == "auto" else "open",
            running=self.running,
            speed=self.speed,
            columns=column_info(sim),
            transfer_functions=self._transfer.get(sim),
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
            # Narrowed to the lab's ranges: the page offers what the server accepts.
            plant_info=self.lab.rules.narrow(type(sim.plant).info(sim.plant), "plant"),
            controller_info=self.lab.rules.narrow(type(sim.controller).info(sim.controller),
                                                  "controller"),
            preparing=self.preparing,
            overruns={"count": sim.overruns[0], "worst": sim.overruns[1]},
            replay=self._replay_state(),
        )
        return msgs.State(**d)

    def _replay_state(self) -> dict[str, Any] | None:
        p = self.player or self.played
        if p is None:
            return None
        return {"events": len(p.run.events), "applied": p.next, "t_end": p.run.end_t,
                "name": p.name, "read_only": self.played is not None,
                "ended": self.player is None}

    def send_state(self) -> None:
        self.send(self.state())

    def history_message(self, reason: str, t0: float | None = None, t1: float | None = None,
                        max_points: int | None = None) -> msgs.History:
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
        return msgs.History(reason=reason, columns=cols, rows=data, t0=t0, t1=t1, t=sim.t,
                            epoch=self.epoch)

    # ------------------------------------------------------------------ replay of a run file
    async def start_replay(self, run: RunFile, name: str) -> None:
        """Play ``run`` back from its start: a new simulation, made and compiled in the compile
        worker, whose recorded changes the pacer makes at their steps (at the session's speed,
        which the run's own speed changes set until the user sets one).

        In a lab, only a run that lab could have made is played (`vcl.labs.replay.check_run`),
        and read-only: no change of the user's own takes over from it (Clear goes back to the
        lab's start, `back_to_lab`), so it can show nothing the lab's locks forbid nor lend a
        student another's parameters.

        Raises `vcl.recording.RunFileError` (`vcl.labs.replay.NotThisLab` in a lab) or
        `vcl.registry.UnknownModule`; the session is then as it was.
        """
        registry = self.manager.registry
        lab, st = self.lab, self.manager.settings
        read_only = not is_free(lab)

        def build() -> Simulation:
            if read_only:
                check_run(lab, run, registry, st.default_plant, st.default_controller)
            return start_simulation(run, registry)

        sim = await self._new_simulation(build)
        if sim is None:
            return
        self.player = Player(run, registry, sim, on_speed=self._replayed_speed)
        self.player.name = name
        self.played = self.player if read_only else None
        self.set_running(True)
        self.changed()

    async def _new_simulation(self, build: Callable[[], Simulation]) -> Simulation | None:
        """The simulation ``build`` makes, compiled in the compile worker, as this session's
        from its next tick on (a new run: a new epoch); None if the session closed meanwhile."""

        def compiled() -> Simulation:
            sim = build()
            sim.prepare()
            return sim

        sim = await asyncio.get_running_loop().run_in_executor(self.manager.workers.compiler,
                                                               compiled)
        if self.closed:
            return None
        self.sim, self.player, self.played = sim, None, None
        self.epoch += 1
        self.stopped_reason = None
        return sim

    def _replayed_speed(self, factor: float) -> None:
        if self.player is not None and not self.player.own_speed:
            self.speed = factor

    async def back_to_lab(self) -> None:
        """Leave a read-only replay: the lab's start again, with this session's own draws."""
        registry, lab, st = self.manager.registry, self.lab, self.manager.settings
        draws = dict(self.draws)

        def build() -> Simulation:
            return lab.build(registry, "", st.default_plant, st.default_controller,
                             draws=draws)[0]

        if await self._new_simulation(build) is None:
            return
        self.set_running(False)
        self.send(msgs.Notice(message="Back to the lab's start: the replay is over and your "
                              "own run begins again"))
        self.changed()

    def end_replay(self) -> None:
        """The user changed something: the replay ends here and the session goes on from it."""
        if self.player is not None:
            self.player = None
            self.send(msgs.Notice(message=f"Replay ended at t = {self.sim.t:.6g} s: you took over "
                                  "(the rest of the run file was not played)"))

    # ------------------------------------------------------------------ the pacing task
    def start(self) -> None:
        loop = asyncio.get_running_loop()
        self._task = loop.create_task(self.pacer.run(), name=f"vcl-session{self.tag}")
        if self.lab.file.checks:  # the lab's specifications, judged live (lab_checks)
            self._checks_task = loop.create_task(run_checks(self),
                                                 name=f"vcl-checks{self.tag}")

    async def close(self) -> None:
        self.closed = True
        self.pacer.wake.set()
        if self._checks_task is not None:
            self._checks_task.cancel()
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
            self.pacer.wake.set()

    def stop(self, message: str, reason: str) -> None:
        """Stop the run and say why (a divergence, a full history, a module's bug)."""
        self.running = False
        self.stopped_reason = reason
        self.error("simulation", message, None)
        self.send(msgs.Stopped(reason=reason, message=message, t=self.sim.t))
        self.send_state()

    def send_frame(self, rows: np.ndarray) -> None:
        audiences = [a for a in self.audiences if a.followers]
        if self._send is None and not audiences:
            return
        if self._queued() > MAX_QUEUED_FRAMES and not audiences:
            return  # the client cannot keep up; the samples stay in the history
        # Unvalidated on the hot path: the fields come from the engine (the tests' client
        # validates every frame it receives).
        msg = msgs.Frame.model_construct(columns=self.sim.history.columns, rows=rows,
                                         t=self.sim.t, running=self.running, epoch=self.epoch,
                                         prediction=self._new_prediction())
        text = dumps(msg)  # once, for the page and every follower of a broadcast
        if self._send is not None and self._queued() <= MAX_QUEUED_FRAMES:
            self._send(text, True)
        for lecture in audiences:
            lecture.relay(None, text, True)

    def _new_prediction(self) -> dict[str, Any] | None:
        """The controller's latest prediction when the page has not had it yet (a few dozen
        numbers once a sample), else None."""
        ctrl = self.sim.controller
        if not ctrl.predicts or self.sim.mode != "auto":
            return None
        p = ctrl.predicted()
        if p is None:
            return None
        key = (id(ctrl), p.sample, self.epoch)
        if key == self._sent_prediction:
            return None
        self._sent_prediction = key
        return {"t0": p.t0, "sample": p.sample,
                "series": {name: {"t": t, "y": y} for name, (t, y) in p.series.items()}}

    # ------------------------------------------------------------------ inbound messages
    async def handle(self, msg: Any) -> None:
        """Apply one validated inbound message (`vcl.sessions.handlers.handle`)."""
        await handlers.handle(self, msg)

    def changed(self) -> None:
        """A change the state and the analysis depend on."""
        self.send_state()
        self.request_analysis()

    # ------------------------------------------------------------------ analysis (worker thread)
    def request_analysis(self, delay: float = ANALYSIS_DEBOUNCE) -> None:
        """Recompute the analysis soon; changes within ``delay`` are folded into one run.

        A lab that hides the Analysis tab gets none: the answer is not sent at all."""
        if self.closed or "analysis" in self.lab.rules.hidden_tabs:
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
                self.send(msgs.Analysis(**{**dict(result), "epoch": self.epoch}))
        except Exception as exc:
            log.warning("session %s: analysis failed: %r", self.tag, exc)
            self.error("analysis", f"the analysis failed: {exc}", "analyse")
        finally:
            a.busy = False
        if a.again and not self.closed:
            self.request_analysis()

    # ------------------------------------------------------------------ actions (worker thread)
    def show_loop(self, pv: str | None) -> None:
        """The loop the page's Analysis tab shows (None: the first)."""
        self._analysis.pv = pv

    def send_text(self, text: str) -> None:
        """Send an already encoded message (one built in a worker)."""
        if self._send is not None:
            self._send(text, False)

    async def run_action(self, name: str, snap: Simulation) -> None:
        loop = asyncio.get_running_loop()
        ctrl, plant = snap.controller, snap.plant
        last = [0.0]

        def progress(fraction: float, text: str = "") -> None:
            # Called from the worker thread: throttle there, then hand over to the loop.
            now = time.monotonic()
            if now - last[0] < PROGRESS_INTERVAL and fraction < 1.0:
                return
            last[0] = now
            msg = msgs.ActionProgress(name=name, fraction=float(fraction), text=str(text))
            loop.call_soon_threadsafe(self.send, msg)

        try:
            result = await loop.run_in_executor(self.manager.workers.threads, ctrl.run_action,
                                                name, plant, progress)
        except Exception as exc:
            self.action = None
            log.warning("session %s: action %s failed: %r", self.tag, name, exc)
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
                # Only what the lab lets the student set (a bounded gain stays in its range).
                self.lab.rules.check_params("controller", self.sim.controller, params)
                # Like any change that may rebuild the controller: compiled off the loop first.
                await handlers.prepared(self, f"applying the result of {name}",
                                        lambda sim: sim.set_controller_params(params))
                applied = True
            except (ConfigError, ParameterError, LabLocked) as exc:
                note = f"the result was not applied: {exc}"
        elif params:
            note = "the controller was changed meanwhile: the result was not applied"
        self.send(msgs.ActionResult(name=name, message=result.message, params=params,
                                    details=result.details, applied=applied, note=note))
        self.changed()
