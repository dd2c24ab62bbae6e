"""Inbound messages of a session: one handler per `vcl.protocol` message, chosen by `match`.

A handler checks what the session's lab holds (`vcl.labs.Rules`), applies the change to the
simulation (through the compile worker when it may need a new compiled structure, `prepared`)
and answers with the state. Raising one of `vcl.sessions.errors.HANDLED_ERRORS` turns into an
"error" message naming the field; nothing else changes.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from .. import messages as msgs
from .. import protocol as pm
from ..controller import ControlStructure
from ..engine import ConfigError, Simulation
from ..protocol import dumps
from ..signals import Signal
from . import lecture

if TYPE_CHECKING:
    from .session import Session

__all__ = ["handle", "prepared", "PREPARING_NOTICE"]

#: Seconds a structural change may take before the page is told that the session is preparing.
PREPARING_NOTICE = 0.1


async def handle(session: Session, msg: Any) -> None:
    """Apply one validated inbound message (a `vcl.protocol` model).

    Raises
    ------
    ConfigError, ParameterError, UnknownModule, LabLocked, ValueError
        Turned into an "error" message by the connection; nothing else changes.
    """
    if session.played is not None:  # a lab's replay: read-only playback
        if isinstance(msg, pm.Clear):
            await session.back_to_lab()
            return
        if not isinstance(msg, _PLAYBACK_ONLY) or (isinstance(msg, pm.Run)
                                                   and session.player is None):
            raise ConfigError("type", "this lab plays the run file back read-only: press "
                              "Clear Chart to go back to the lab's start and your own run")
    if session.player is not None and not isinstance(msg, _PLAYBACK_ONLY):
        session.end_replay()  # a change of the user's own: the replay ends, the run goes on
    match msg:
        case pm.Hello():
            raise ConfigError("type", "hello is only accepted as the first message")
        case pm.Ping():
            session.send(msgs.Pong(t=session.sim.t))
        case pm.Run() | pm.Stop():
            session.set_running(isinstance(msg, pm.Run))
            session.send_state()
        case pm.Clear():
            _on_clear(session, msg)
        case pm.SetSpeed():
            session.lab.rules.check_speed(float(msg.factor))
            session.speed = float(msg.factor)
            session.sim.note("speed", factor=session.speed)
            if session.player is not None:
                session.player.own_speed = True  # playback at the user's speed from now on
            session.send_state()
        case pm.SetParams():
            await _on_set_params(session, msg)
        case pm.SetPlant():
            await _on_set_plant(session, msg)
        case pm.SetController():
            await _on_set_controller(session, msg)
        case pm.SetMode():
            await _on_set_mode(session, msg)
        case pm.SetTracking():
            session.lab.rules.check_tracking(msg.on)
            session.sim.set_setpoint_tracking(msg.on)
            session.changed()
        case pm.SetName():
            _on_set_name(session, msg)
        case pm.SetPairing():
            await _on_set_pairing(session, msg)
        case pm.SetStructure():
            await _on_set_structure(session, msg)
        case pm.SetBias():
            session.sim.set_bias(msg.mv, msg.value)
            session.send_state()
        case pm.SetSignal():
            session.lab.rules.check_signal(msg.target)
            session.sim.set_signal(msg.target, _signal(msg.signal.model_dump()))
            session.send_state()
        case pm.SetSetpoint():
            _on_set_setpoint(session, msg)
        case pm.HistoryRequest():
            await _on_history(session, msg)
        case pm.Analyse():
            _on_analyse(session, msg)
        case pm.RunAction():
            _on_action(session, msg)
        case pm.Broadcast() | pm.ShowTab() | pm.Fork() | pm.Overview() | pm.Watch() | pm.Present():
            lecture.handle(session, msg)
        case _:
            raise ConfigError("type", f"{msg.type!r} is not accepted at this point")

#: Messages that leave a replay playing: they change nothing the run file records.
_PLAYBACK_ONLY = (pm.Ping, pm.Run, pm.Stop, pm.SetSpeed, pm.HistoryRequest, pm.Analyse,
                  pm.Broadcast, pm.ShowTab, pm.Overview, pm.Watch, pm.Present, pm.Hello,
                  pm.SetName)


async def prepared(session: Session, what: str, change: Callable[[Simulation], None]) -> None:
    """Apply a change that may need a new compiled structure, compiling it off the loop.

    The change is first made on a copy in the compile worker, which compiles and warms the
    new structure into the shared cache; meanwhile the session runs on with its old program
    and says that it is preparing. Then the change is made here, where it finds everything
    compiled. A change that fails in the worker leaves the session exactly as it was.
    """
    snap = session.sim.snapshot()

    def rehearse() -> None:
        change(snap)
        snap.prepare()

    fut = asyncio.get_running_loop().run_in_executor(session.manager.workers.compiler,
                                                     rehearse)
    # Only a change that takes a while is announced: the usual one (a program already
    # compiled) answers with one state message, as any other change does.
    done, _ = await asyncio.wait({fut}, timeout=PREPARING_NOTICE)
    if not done:
        session.preparing = what
        session.send_state()
    try:
        await fut
    finally:
        session.preparing = None
    if not session.closed:
        # The controllers the rehearsal built are reused: an MPC's build (seconds, for its QP
        # solver) must not run again here, on the loop.
        session.sim.adopt_builds(snap)
        try:
            change(session.sim)
        finally:
            session.sim.forget_builds()

def _on_clear(session: Session, msg: Any) -> None:
    session.sim.clear()
    session.epoch += 1
    session.stopped_reason = None
    session.send_state()
    session.request_analysis()

async def _on_set_params(session: Session, msg: Any) -> None:
    module = session.sim.plant if msg.target == "plant" else session.sim.controller
    session.lab.rules.check_params(msg.target, module, msg.values)

    def change(sim: Simulation) -> None:
        if msg.target == "plant":
            sim.set_plant_params(msg.values)
        else:
            sim.set_controller_params(msg.values)

    if _structural(session, msg.target, msg.values):
        await prepared(session, f"rebuilding the {msg.target}", change)
    else:
        change(session.sim)
    session.changed()

def _structural(session: Session, target: str, values: dict[str, float]) -> bool:
    """Whether a parameter change may need a new compiled program (a rebuild, or a dead
    time that appears or vanishes)."""
    module = session.sim.plant if target == "plant" else session.sim.controller
    declared = {p.name: p for p in module.parameters}
    if any(name in declared and not declared[name].live for name in values):
        return True
    if target == "plant":
        if session.sim.controller.follows_plant:
            return True  # the controller is rebuilt for the new plant model
        new = {**module.params, **{k: v for k, v in values.items() if k in declared}}
        try:
            return (module.dead_time(new) > 0) != (session.sim.dead_time() > 0)
        except Exception:  # noqa: BLE001 - the change itself will say what is wrong
            return False
    return False

def _check_swap(session: Session, kind: str, name: str) -> None:
    """Refuse a plant or controller swap that the lab forbids or a running action needs."""
    session.lab.rules.check_swap(kind, name)
    if session.action is not None:
        raise ConfigError("name", f"the action {session.action!r} is still running")

async def _on_set_plant(session: Session, msg: Any) -> None:
    _check_swap(session, "plant", msg.name)
    cls = session.manager.registry.plant(msg.name)
    if cls is type(session.sim.plant):
        session.send_state()
        return
    lock = session.lab.rules.mode_lock

    def change(sim: Simulation) -> None:
        sim.set_plant(cls)
        if lock is not None and sim.mode != lock:
            sim.set_mode(lock)

    await prepared(session, f"switching to the plant {cls.title or cls.name}", change)
    session.epoch += 1
    session.changed()

async def _on_set_controller(session: Session, msg: Any) -> None:
    _check_swap(session, "controller", msg.name)
    cls = session.manager.registry.controller(msg.name)
    if cls is not type(session.sim.controller):
        await prepared(session, f"switching to the controller {cls.title or cls.name}",
                             lambda sim: sim.set_controller(cls))
    session.changed()

async def _on_set_mode(session: Session, msg: Any) -> None:
    session.lab.rules.check_mode(msg.mode)
    if msg.mode != session.sim.mode:
        await prepared(session, "closing the loop" if msg.mode == "auto" else
                             "opening the loop", lambda sim: sim.set_mode(msg.mode, track=True))
    session.changed()

async def _on_set_pairing(session: Session, msg: Any) -> None:
    session.lab.rules.check_pairing()
    loops = tuple((mv, pv) for mv, pv in msg.pairing)
    await prepared(session, "re-pairing the loops", lambda sim: sim.set_pairing(loops))
    session.changed()

async def _on_set_structure(session: Session, msg: Any) -> None:
    session.lab.rules.check_pairing("the control structure")
    structure = ControlStructure(tuple(msg.mvs), tuple(msg.cvs))
    await prepared(session, "changing the control structure",
                         lambda sim: sim.set_structure(structure))
    session.changed()

def _on_set_name(session: Session, msg: Any) -> None:
    """The name the student typed; in a lab whose draws follow the name it is fixed (the
    start page asked for it, and the parameters were drawn from it)."""
    if session.lab.file.seed == "name":
        raise ConfigError("name", "the name is fixed in this lab: your parameters were drawn "
                          "from the name typed on the start page")
    name = " ".join(msg.name.split())  # trimmed, inner runs of spaces made one
    session.student = name or None
    session.send_state()

def _on_set_setpoint(session: Session, msg: Any) -> None:
    pvs = list(session.sim.structure.cvs)
    pv = msg.pv if msg.pv is not None else pvs[0]
    if pv not in pvs:
        raise ConfigError("pv", f"{pv!r} is not a process variable of a loop "
                          f"(loops: {', '.join(pvs)})")
    session.lab.rules.check_signal(f"setpoint:{pv}")
    session.sim.set_signal(f"setpoint:{pv}", Signal(kind="constant", offset=float(msg.value)))
    session.send_state()

async def _on_history(session: Session, msg: Any) -> None:
    if msg.t1 < msg.t0:
        raise ConfigError("t1", "must not be before t0")
    # In a worker: a window costs what it returns, but 4,000 rows of a wide record still
    # take milliseconds to gather and encode, which no other session should wait for.
    text = await asyncio.get_running_loop().run_in_executor(
        session.manager.workers.threads,
        lambda: dumps(session.history_message("request", msg.t0, msg.t1, msg.max_points)))
    session.send_text(text)

def _on_analyse(session: Session, msg: Any) -> None:
    if msg.pv is not None:
        pvs = list(session.sim.structure.cvs)
        if msg.pv not in pvs:
            raise ConfigError("pv", f"{msg.pv!r} is not the process variable of a loop "
                              f"(loops: {', '.join(pvs)})")
    session.show_loop(msg.pv)
    session.request_analysis(delay=0.0)

def _on_action(session: Session, msg: Any) -> None:
    ctrl = session.sim.controller
    names = [a.name for a in ctrl.actions]
    if msg.name not in names:
        raise ConfigError("name", f"the controller {ctrl.name} has no action {msg.name!r} "
                          f"(actions: {', '.join(names) or 'none'})")
    session.lab.rules.check_action(ctrl)
    if session.action is not None:
        raise ConfigError("name", f"the action {session.action!r} is still running")
    session.action = msg.name
    # What the action works on is taken now, at the request, not when its task starts.
    snap = session.sim.snapshot()
    session.send_state()
    asyncio.get_running_loop().create_task(session.run_action(msg.name, snap))


def _signal(values: dict[str, Any]) -> Signal:
    try:
        return Signal(**values)
    except ValueError as exc:
        field, _, message = str(exc).partition(": ")
        raise ConfigError(f"signal.{field}", message or str(exc)) from None
