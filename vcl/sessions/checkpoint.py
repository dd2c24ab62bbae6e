"""A session as data, and back: what a checkpoint in Redis holds (issue 13).

A `Checkpoint` is the configuration and the dynamic state of a session's simulation: modules
and their parameters, structure, mode, signals and bias, the state (plant, controller, held
MVs, the dead-time buffer), the step count, the log of changes, and what the page needs
(speed, running, epoch). The recorded history travels beside it in `Block`\\ s, appended as
the run goes, so a checkpoint costs what was recorded since the last one.

`restore` makes a `vcl.engine.Simulation` from a checkpoint and its blocks: the run goes on
from the saved step exactly as it would have (a continuous controller's state is restored; a
sampled controller takes over again from the held MVs, as after Manual to Auto, since the
internal state of its `step`, an estimator, is its own and not saved).
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..controller import ControlStructure
from ..engine import Change, EngineSettings, Simulation
from ..history import History
from ..registry import Registry
from ..signals import Signal

__all__ = ["Checkpoint", "Block", "capture", "restore", "encode_block", "decode_block",
           "VERSION"]

#: Bumped when the record changes shape; an older checkpoint is then not resumed.
VERSION = 1


class Block(BaseModel):
    """Rows recorded under one set of columns."""

    model_config = ConfigDict(frozen=True)

    columns: list[str]
    rows: int


class Checkpoint(BaseModel):
    """One session, as stored (JSON; the history in `Block`\\ s beside it)."""

    model_config = ConfigDict(extra="forbid")

    version: Literal[1] = VERSION
    saved_at: float = Field(description="wall-clock time of the checkpoint (Unix seconds)")
    plant: str
    plant_params: dict[str, float]
    controller: str
    controller_params: dict[str, float]
    mode: Literal["manual", "auto"]
    setpoint_tracking: bool = True  # absent in checkpoints of before it was kept: the default
    mvs: list[str]
    cvs: list[str]
    signals: dict[str, dict[str, Any]]
    bias: dict[str, float]
    settings: dict[str, Any]
    k: int
    x: list[float]
    xc: list[float]
    u_hold: list[float]
    next_sample: int
    overruns: tuple[int, float]
    delay_t: list[float]
    delay_u: list[list[float]]
    plant_u: tuple[list[float], list[float]] | None = None  # a discrete plant's held u and d
    events: list[tuple[float, str]]
    #: The run file's part (`vcl.recording`): the start and every typed change. Absent in older
    #: checkpoints: the restored session's run file is then marked incomplete.
    start: dict[str, Any] | None = None
    changes: list[dict[str, Any]] | None = None
    rows: int = Field(description="rows of history saved in blocks so far")
    speed: float
    running: bool
    epoch: int
    stopped_reason: str | None = None
    lab: str | None = None
    student: str | None = None
    draws: dict[str, float] = Field(default_factory=dict)
    #: The session was playing a run file back read-only (in a lab): such a playback is not
    #: resumed elsewhere, the session goes back to the lab's start (`Session.back_to_lab`).
    replaying: bool = False


def capture(sim: Simulation, rows: int, **page: Any) -> Checkpoint:
    """The checkpoint of ``sim`` now; ``rows``: history rows saved with it; ``page``: speed,
    running, epoch, stopped_reason, lab, student, draws, saved_at."""
    d = sim.dynamic_state()
    return Checkpoint(
        plant=sim.plant.name, plant_params=dict(sim.plant.params),
        controller=sim.controller.name, controller_params=dict(sim.controller.params),
        mode=sim.mode, setpoint_tracking=sim.track_setpoint,
        mvs=list(sim.structure.mvs), cvs=list(sim.structure.cvs),
        signals={k: dataclasses.asdict(v) for k, v in sim.signals.items()},
        bias=dict(sim.bias), settings=dataclasses.asdict(sim.settings),
        events=[(float(t), str(e)) for t, e in sim.events], rows=rows,
        start=sim.start, changes=[dataclasses.asdict(c) for c in sim.changes], **d, **page)


def restore(cp: Checkpoint, blocks: list[tuple[Block, np.ndarray]],
            registry: Registry) -> Simulation:
    """The simulation ``cp`` describes, its history rebuilt from ``blocks``.

    Raises `vcl.registry.UnknownModule` when a module is not on this server, and ValueError
    for a checkpoint that does not fit its modules (a plant changed between versions).
    """
    plant = registry.plant(cp.plant)(cp.plant_params)
    sim = Simulation(plant, registry.controller(cp.controller)(), EngineSettings(**cp.settings))
    structure = ControlStructure(tuple(cp.mvs), tuple(cp.cvs))
    if structure != sim.structure:
        sim.set_structure(structure)
    # After the structure: a controller's parameters may follow it (the LQR's weight per CV).
    sim.set_controller_params(cp.controller_params)
    for target, fields in cp.signals.items():
        if target in sim.signals:
            sim.signals[target] = Signal(**fields)
    sim.bias.update({k: v for k, v in cp.bias.items() if k in sim.bias})
    sim.set_setpoint_tracking(cp.setpoint_tracking)
    if cp.mode != sim.mode:
        sim.set_mode(cp.mode)
    sim.restore_dynamic(cp.model_dump(include={
        "k", "x", "xc", "u_hold", "next_sample", "overruns", "delay_t", "delay_u", "plant_u"}))
    sim.events = [tuple(e) for e in cp.events]  # type: ignore[misc]
    # The changes restore made above are not the run's: it keeps the record it had.
    if cp.start is not None and cp.changes is not None:
        sim.start = dict(cp.start)
        sim.changes = [Change(**c) for c in cp.changes]
    else:
        sim.changes, sim.changes_complete = [], False
    history = History(blocks[0][0].columns if blocks else sim.columns(),
                      sim.history.max_rows)
    for block, data in blocks:
        history.columns_changed(block.columns)
        history.append(data)
    history.columns_changed(sim.columns())
    sim.history = history
    return sim


def encode_block(columns: list[str], data: np.ndarray) -> bytes:
    """One history block as bytes: a JSON line, then the rows as little-endian float64."""
    head = Block(columns=columns, rows=len(data)).model_dump_json().encode()
    return head + b"\n" + np.ascontiguousarray(data, dtype="<f8").tobytes()


def decode_block(raw: bytes) -> tuple[Block, np.ndarray]:
    head, _, body = raw.partition(b"\n")
    block = Block(**json.loads(head))
    data = np.frombuffer(body, dtype="<f8").reshape(block.rows, len(block.columns))
    return block, data.copy()
