"""The simulation engine: fixed-step RK over plant and controller, in periods (seed 2.3.6).

`Simulation` owns one plant, one controller, the signal generators, Manual/Auto, the pairing and
the recorded history. It is synchronous and knows nothing of websockets: the session calls
`advance` once per period and applies the user's changes between calls, which is exactly "changes
that arrive during a period apply at the next boundary".
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

import numpy as np

from .compile import BLOW_UP, StepProgram, chunk_shapes, compile_program
from .controller import Controller, ControlStructure, Signals
from .history import History, HistoryFull
from .model import ParameterError, validate_params
from .plant import Plant
from .signals import Signal, evaluate
from .solvers import RK4, SOLVERS, ButcherTable

__all__ = [
    "Simulation", "Diverged", "Mode", "EngineSettings", "ConfigError", "Wiring", "chunk_length",
    "record_columns", "Change", "advance_together",
]

Mode = Literal["manual", "auto"]
F = TypeVar("F", bound=Callable[..., Any])



#: Changes listed in the event log (the export) before it says that further ones are not.
MAX_EVENTS = 5000
#: Typed changes a simulation records for replay (`Simulation.changes`); past this the
#: recording is marked incomplete and cannot be replayed. About 100 bytes each in a run file
#: (0.5 MB in all), and a few hundred in memory: a session cannot grow without bound.
MAX_CHANGES = 5000


@dataclass(frozen=True)
class Change:
    """One change applied to a simulation, at step ``k`` (counted from Clear), for replay.

    ``kind`` and ``args`` are those of `vcl.recording`'s event models (the boundary that
    validates them); the engine only appends them, one per outermost ``set_*`` call.
    """

    k: int
    t: float
    kind: str
    args: dict[str, Any]
    after_sample: bool = False


def _records(kind: str, encode: Callable[..., dict[str, Any]]) -> Callable[[F], F]:
    """Record a successful outermost call of a change method as a `Change`.

    A change made inside another (a structural parameter rebuilding the plant, a re-pairing
    that reopens the loop) is part of the outer one: replaying the outer call makes it again.
    A change that raises leaves the simulation as it was, and is not recorded.
    """

    def wrap(fn: F) -> F:
        @functools.wraps(fn)
        def method(self: Simulation, *args: Any, **kwargs: Any) -> Any:
            k, t = self.k, self.t
            # A sampled controller's sample due at this step may have been computed already
            # (the pacer takes it before the change came): a replay must take it first too.
            after = self._sampled_at == k and self._sampled_auto()
            self._depth += 1
            try:
                result = fn(self, *args, **kwargs)
            finally:
                self._depth -= 1
            if self._depth == 0:
                self._record(Change(k, t, kind, encode(*args, **kwargs), after))
            return result

        return method  # type: ignore[return-value]

    return wrap


class Diverged(RuntimeError):
    """The run produced non-finite or exploding values; the state before it is kept.

    ``rows`` holds the samples recorded by the good steps of the failing chunk (they are in the
    history too), so a caller streaming frames can still show them.
    """

    def __init__(self, message: str, rows: np.ndarray | None = None) -> None:
        super().__init__(message)
        self.rows = rows if rows is not None else np.empty((0, 0))


class ConfigError(ValueError):
    """A change the simulation cannot accept; ``field`` names what was wrong."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


@dataclass(frozen=True)
class EngineSettings:
    """Numerical settings of one simulation.

    Attributes
    ----------
    dt
        RK step in seconds.
    period_steps
        Steps per period; changes apply at period boundaries and one frame is sent per period
        at 1x speed (50 x 1 ms = 20 frames a second).
    record_every
        Record one sample every this many steps (the history and the export).
    solver
        Name of the Butcher table (`vcl.solvers.SOLVERS`).
    max_cells
        History limit in numbers: a record of ``c`` columns keeps ``max_cells // c`` rows (two
        hours of the DC motor's 10 columns at 100 samples a second); a run stops with a message
        when it is reached (export, then Clear). A plant with many variables records
        proportionally fewer rows, so no session can take gigabytes.
    """

    dt: float = 1e-3
    period_steps: int = 50
    record_every: int = 10
    solver: str = "rk4"
    max_cells: int = 7_200_000

    @property
    def table(self) -> ButcherTable:
        return SOLVERS.get(self.solver, RK4)


class _Delay:
    """History of the controller's output at every step, for a plant with input dead time.

    Kept in one growing array (amortised appends, no per-period concatenation) and trimmed to
    `KEEP` seconds, so the dead time can grow mid-run up to that much and stay exact.
    """

    KEEP = 600.0

    def __init__(self) -> None:
        self.t = np.empty(0)
        self.u = np.empty((0, 0))
        self.n = 0

    def push(self, t: np.ndarray, u: np.ndarray, keep: float) -> None:
        keep = max(keep + 1.0, self.KEEP)
        m = t.size
        if self.u.shape[0] != u.shape[0]:
            self.t, self.u, self.n = np.empty(0), np.empty((u.shape[0], 0)), 0
        if self.n + m > self.t.size:
            # Drop what no dead time within `keep` can reach, then grow if still needed.
            first = int(np.searchsorted(self.t[: self.n], t[-1] - keep))
            first = min(first, max(self.n - 1, 0))
            live = self.n - first
            size = max(2 * (live + m), 1024)
            t_new, u_new = np.empty(size), np.empty((u.shape[0], size))
            t_new[:live] = self.t[first : self.n]
            u_new[:, :live] = self.u[:, first : self.n]
            self.t, self.u, self.n = t_new, u_new, live
        self.t[self.n : self.n + m] = t
        self.u[:, self.n : self.n + m] = u
        self.n += m

    def at(self, times: np.ndarray, nu: int, u_now: Callable[[], np.ndarray]) -> np.ndarray:
        """u at ``times`` (shape (n, stages)); before the first sample, the first one.

        ``u_now`` gives the MV applied now; it is called only while the history is empty.
        """
        if self.n == 0:
            return np.broadcast_to(u_now(), (*times.shape, nu)).copy()
        tt = self.t[: self.n]
        lo = max(int(np.searchsorted(tt, times.min())) - 1, 0)
        hi = min(int(np.searchsorted(tt, times.max())) + 1, self.n)
        out = np.empty((*times.shape, nu))
        for m in range(nu):
            out[..., m] = np.interp(times, tt[lo:hi], self.u[m, lo:hi])
        return out


@dataclass(frozen=True)
class Wiring:
    """Everything that follows from one structure, made once per structural change.

    The engine's period loop, the recorder and the error messages read these instead of working
    them out again; `key` says which structure it is for (the program's cache key is a superset:
    it adds the settings).
    """

    key: tuple
    program: StepProgram
    columns: tuple[str, ...]
    #: Row of the stacked sources (t, states, MVs, outputs, disturbances, r, e) per column.
    row_index: np.ndarray
    mv_idx: tuple[int, ...]
    cv_idx: tuple[int, ...]
    #: Names of the stage-input rows, for a message naming a non-finite signal.
    signal_names: tuple[str, ...]


def record_columns(plant: Plant, structure: ControlStructure,
                   controller: Controller | None = None) -> list[str]:
    """Recorded column names: t, the recorded plant variables once each, r and e per CV, then
    what a sampled controller records (`Controller.recorded`)."""
    names = ["t"]
    for var in (*plant.states, *plant.inputs, *plant.outputs, *plant.derived,
                *plant.disturbances):
        if var.recorded and var.name not in names:
            names.append(var.name)
    for r, e in loop_names(structure):
        names += [r, e]
    if controller is not None and controller.sampled:
        names += [v.name for v in controller.recorded if v.name not in names]
    return names


def loop_names(structure: ControlStructure) -> list[tuple[str, str]]:
    """``(r, e)`` column names per CV: plain ``r``, ``e`` for a single CV."""
    if len(structure.cvs) == 1:
        return [("r", "e")]
    return [(f"r_{cv}", f"e_{cv}") for cv in structure.cvs]


def chunk_length(k: int, n_max: int, every: int) -> int:
    """Steps of the next chunk starting at step ``k``, at most ``n_max`` (>= 1).

    Chunks are cut so that the compiled programs come in a fixed set of shapes whatever the
    wall clock does: a chunk that starts on the record grid is a whole number of record
    intervals (or a power of two below one); a chunk that starts off the grid runs to it in a
    power of two and records nothing. So at most ``period / every + 2 log2(every)`` shapes
    exist per structure (5 + 8 at the defaults), where the free chunk length once made
    hundreds (issue 13).
    """
    off = k % every
    if off:
        n_max = min(n_max, every - off)
    elif n_max >= every:
        return (n_max // every) * every
    return 1 << (int(n_max).bit_length() - 1)


class Simulation:
    """One lab: plant, controller, signals, mode, control structure and history.

    Parameters
    ----------
    plant, controller
        Module instances; the controller is rebuilt for the plant and its default structure
        with the same parameters.
    settings
        Numerical settings (`EngineSettings`), fixed for the simulation's lifetime.
    """

    def __init__(
        self, plant: Plant, controller: Controller, settings: EngineSettings | None = None
    ) -> None:
        self._settings = settings or EngineSettings()
        self.plant = plant
        self.mode: Mode = "manual"
        self.structure = (type(controller).structure_for(plant)
                          or ControlStructure.from_pairs(plant.default_pairing()))
        self.signals: dict[str, Signal] = {}
        self.bias: dict[str, float] = {}
        self.k = 0  # steps taken since Clear; the time is k * dt, never a running sum
        #: In Manual the set point tracks the PV (as industrial controllers do): a student's
        #: closing of the loop (``set_mode("auto", track=True)``) sets each constant set point
        #: to its PV, so the loop starts at e = 0.
        self.track_setpoint = True
        self._wiring: Wiring | None = None
        self._params_cache: tuple | None = None
        #: Changes made during the run, (t, text): the export lists them (values at a time).
        self.events: list[tuple[float, str]] = []
        #: Every change since construction, typed and timed (`Change`), for `vcl.recording`:
        #: unlike `events` it survives Clear (a Clear is one of them), so the constructor's
        #: arguments (`start`) and these replay the whole run.
        self.changes: list[Change] = []
        self.changes_complete = True
        self._depth = 0
        self._sampled_at = -1  # the step of the last sample applied (-1: none since Clear)
        #: Steps whose sample a replay treats as overrun (None: measured on the wall clock).
        self.scripted_overruns: set[int] | None = None
        self.start: dict[str, Any] = {
            "plant": plant.name, "plant_params": dict(plant.params),
            "controller": controller.name, "controller_params": dict(controller.params),
            "settings": dataclasses.asdict(self._settings)}
        # Controllers built on a snapshot in a worker, handed to this simulation so that the
        # same change made here reuses them instead of building again (`adopt_builds`).
        self._builds: dict[tuple, Controller] | None = None
        self._prebuilt: dict[tuple, Controller] = {}
        self._reset_signals()
        self.controller = self._bound(type(controller), controller.params, carry=True)
        self._reset_state()
        self.history = self._new_history()
        #: Samples of a sampled controller that took longer than its budget: (count, worst s).
        self.overruns = (0, 0.0)

    @property
    def settings(self) -> EngineSettings:
        """Numerical settings; fixed at construction (compiled programs depend on them)."""
        return self._settings

    @property
    def t(self) -> float:
        return self.k * self._settings.dt

    @property
    def loops(self) -> tuple[tuple[str, str], ...]:
        """``(mv, cv)`` per loop of the (square) control structure."""
        return self.structure.pairs

    # ------------------------------------------------------------------ structure and columns
    def columns(self) -> list[str]:
        """Recorded column names (`record_columns` of the present structure)."""
        return record_columns(self.plant, self.structure, self.controller)

    def _loop_names(self) -> list[tuple[str, str]]:
        return loop_names(self.structure)

    def _new_history(self) -> History:
        cols = self.columns()
        return History(cols, max(self._settings.max_cells // len(cols), 1))

    def _bound(self, cls: type[Controller], params: Mapping[str, float] | None,
               carry: bool = False) -> Controller:
        """``cls`` built for the present plant and structure (``carry``: a rebuild).

        A build an MPC makes may take seconds (its QP solver), so a change is first made on a
        snapshot in a worker (`vcl.sessions.handlers.prepared`), whose builds this simulation
        then adopts: equal inputs (class, parameters, plant and its parameters, structure)
        give the same controller, taken here instead of built on the event loop.
        """
        key = (cls, tuple(sorted((params or {}).items())), carry, type(self.plant),
               tuple(sorted(self.plant.params.items())), self.structure)
        if key in self._prebuilt:
            ctrl = self._prebuilt.pop(key)
            ctrl.plant = self.plant
            return ctrl
        try:
            ctrl = cls(params or {}, plant=self.plant, structure=self.structure, carry=carry)
        except ParameterError as exc:
            raise ConfigError(f"controller.{exc.name}", exc.message) from None
        except ValueError as exc:
            raise ConfigError("controller", str(exc)) from None
        if self._builds is not None:
            self._builds[key] = ctrl
        return ctrl

    def adopt_builds(self, snap: Simulation) -> None:
        """Reuse the controllers ``snap`` (a `snapshot` of this simulation) built, for the next
        change made here; see `_bound`."""
        self._prebuilt = dict(snap._builds or {})

    def forget_builds(self) -> None:
        """Drop adopted builds the change did not use (they stood for another state)."""
        self._prebuilt = {}

    def _structure_key(self) -> tuple:
        return (self.plant, self.controller, self.mode, self.structure, self.dead_time() > 0)

    def wiring(self) -> Wiring:
        """The wiring of the present structure (compiled on the first call after a change).

        Compiling can take seconds for a large plant; a server calls this on a copy in a worker
        first (`vcl.sessions`), so that the call here finds the program in the shared cache.
        """
        key = self._structure_key()
        w = self._wiring
        if w is not None and w.key[0] is key[0] and w.key[1] is key[1] and w.key[2:] == key[2:]:
            return w
        w = self._wire(key)
        self._wiring = w
        # The record follows the wiring (a swap to a controller that records its own values
        # changes the columns without changing the structure).
        self.history.columns_changed(list(w.columns))
        return w

    def _wire(self, key: tuple) -> Wiring:
        plant, st = self.plant, self.structure
        mvs = [v.name for v in plant.inputs]
        outs = [v.name for v in plant.outputs]
        mv_idx = tuple(mvs.index(m) for m in st.mvs)
        cv_idx = tuple(outs.index(c) for c in st.cvs)
        delayed = key[4]
        auto = self.mode == "auto" and not self.controller.sampled
        prog = compile_program(plant, self.controller, mv_idx, cv_idx, auto=auto,
                               delayed=delayed, dt=self._settings.dt, table=self._settings.table)
        columns = record_columns(plant, st, self.controller)
        rows: dict[str, int] = {"t": 0}
        row = 1
        for group in (plant.states, plant.inputs, plant.outputs, plant.derived,
                      plant.disturbances):
            for v in group:
                rows.setdefault(v.name, row)
                row += 1
        names = loop_names(st)
        for j, (rn, en) in enumerate(names):
            rows[rn] = row + j
            rows[en] = row + len(names) + j
        row += 2 * len(names)
        for v in self.controller.recorded if self.controller.sampled else ():
            rows.setdefault(v.name, row)
            row += 1
        signal_names = ([f"setpoint:{cv}" for cv in st.cvs]
                        + [f"mv:{m}" for m in mvs]
                        + [f"disturbance:{v.name}" for v in plant.disturbances]
                        + [f"delayed {m}" for m in mvs])
        return Wiring(key, prog, tuple(columns), np.array([rows[c] for c in columns], dtype=int),
                      mv_idx, cv_idx, tuple(signal_names))

    def _program(self) -> StepProgram:
        return self.wiring().program

    def prepare(self) -> None:
        """Compile the present structure and the shapes its periods use (for a worker)."""
        w = self.wiring()
        st = self._settings
        w.program.warm(chunk_shapes(st.period_steps, st.record_every))

    def dead_time(self) -> float:
        return float(self.plant.dead_time(self.plant.params))

    def _reset_signals(self) -> None:
        old = self.signals
        self.signals = {}
        for cv in self.structure.cvs:
            self.signals[f"setpoint:{cv}"] = old.get(f"setpoint:{cv}", Signal())
        u0 = np.asarray(self.plant.u0(), dtype=float).ravel()
        for m, mv in enumerate(self.plant.inputs):
            self.signals[f"mv:{mv.name}"] = old.get(f"mv:{mv.name}", Signal())
            self.bias.setdefault(mv.name, float(u0[m]) if m < u0.size else 0.0)
        for dv in self.plant.disturbances:
            self.signals[f"disturbance:{dv.name}"] = old.get(f"disturbance:{dv.name}", Signal())

    def _reset_state(self) -> None:
        self.x = np.asarray(self.plant.x0(), dtype=float)
        self.xc = np.zeros(self._nxc(self.controller))
        self.u_hold = np.array([self.bias[v.name] for v in self.plant.inputs], dtype=float)
        self._delay = _Delay()
        self._next_sample = 0
        self._sampled_at = -1
        self._plant_u: tuple[np.ndarray, np.ndarray] | None = None  # a discrete plant's held inputs
        self._pending: np.ndarray | None = None  # an overrun sample's late result
        self._recorded = np.zeros(0)  # what a sampled controller recorded at its last sample

    @staticmethod
    def _nxc(controller: Controller) -> int:
        return 0 if controller.sampled else controller.nx

    # ------------------------------------------------------------ inputs of the compiled step
    def _params(self) -> np.ndarray:
        # Every parameter change assigns a new params dict, so identity tells whether to rebuild.
        key = (self.plant.params, self.controller.params)
        cached = self._params_cache
        if cached is None or cached[0][0] is not key[0] or cached[0][1] is not key[1]:
            vec = np.concatenate([self.plant.param_vector(), self.controller.param_vector()])
            self._params_cache = cached = (key, vec)
        return cached[1]

    def _bias_vector(self) -> np.ndarray:
        return np.array([self.bias[m] for m in self.structure.mvs], dtype=float)

    def probe(self) -> tuple[np.ndarray, np.ndarray]:
        """MVs and outputs at the present instant, without advancing."""
        prog = self._program()
        times = np.full((1, self._settings.table.stages), self.t)
        u_manual = self.u_hold if self._sampled_auto() else None
        # The dead-time block stays at zero: u and y at a step's start do not depend on it.
        S = _staged([self], times[None], [u_manual], delayed=False)[0]
        z = self._z()
        _, rec = prog.step(z, self.t, S.reshape(-1), prog.step_params(z, self._params(), 0.0),
                           self._bias_vector())
        rec = np.asarray(rec).ravel()
        lay = prog.layout
        return rec[: lay.nu], rec[lay.nu : lay.nu + lay.ny]

    def _z(self) -> np.ndarray:
        return np.concatenate([self.x, self.xc])

    def _sampled_auto(self) -> bool:
        return self.mode == "auto" and self.controller.sampled

    def controller_signals(self, preview: int = 1,
                           probed: tuple[np.ndarray, np.ndarray] | None = None) -> Signals:
        """What the controller sees now (numbers): set points (and ``preview`` rows of them
        at the controller's sample time), CVs, outputs, measured disturbances, state, MVs.

        ``probed``: the MVs and outputs of `probe`, taken before a change of structure.
        """
        u, y = probed if probed is not None else self.probe()
        st = self.structure
        mvs = [v.name for v in self.plant.inputs]
        outs = [v.name for v in self.plant.outputs]
        t = self.t
        r = np.array([float(self.signals[f"setpoint:{cv}"](t)) for cv in st.cvs])
        if preview > 1:
            ts = self.controller.sample_time(self.controller.params)
            times = t + ts * np.arange(preview)
            rows = np.column_stack([self.signals[f"setpoint:{cv}"](times) for cv in st.cvs])
        else:
            rows = r[None, :]
        d = np.array([float(self.signals[f"disturbance:{v.name}"](t))
                      for v in self.plant.disturbances if v.measured])
        x = self.x.copy() if self.plant.measurable_state else None
        return Signals(r=r, y=y[[outs.index(c) for c in st.cvs]], bias=self._bias_vector(),
                       outputs=y, d=d, x=x, u=u[[mvs.index(m) for m in st.mvs]], preview=rows,
                       t=t)

    # ------------------------------------------------------------------ advancing
    def advance(self, n_steps: int, *, until_sample: bool = False) -> np.ndarray:
        """Advance ``n_steps`` RK steps; return the rows recorded on the way (k, columns).

        A sampled controller's samples are computed on the way, unless ``until_sample``: then
        the advance stops where a sample is due (`sample_due`), for the caller to compute it
        elsewhere (`sample_signals`, `apply_sample`: the server does it in a worker).

        Raises `Diverged` when a value becomes non-finite or explodes; the state and the history
        are then those before the offending chunk.
        """
        rows: list[np.ndarray] = []
        left = int(n_steps)
        st = self._settings
        while left > 0:
            n = min(left, st.period_steps)
            theta = self.dead_time()
            if theta > 0:
                # Delayed inputs must come from history already computed.
                n = min(n, max(1, int(theta / st.dt + 1e-9)))
            if self._sampled_auto():
                if self.sample_due():
                    if until_sample:
                        break
                    self._controller_sample()
                n = min(n, self._next_sample - self.k)
            plant_steps = self._plant_steps()
            if plant_steps:
                # A discrete plant: hold its inputs over the sample, move it at the sample's end.
                if self._plant_u is None:
                    self._plant_u = self._plant_inputs()
                n = min(n, (self.k // plant_steps + 1) * plant_steps - self.k)
            n = chunk_length(self.k, n, st.record_every)
            try:
                rows.append(self._chunk(n))
                if plant_steps and self.k % plant_steps == 0:
                    self._plant_sample()
            except Diverged as exc:
                # The chunks before the failing one are recorded too: hand them all over.
                if rows:
                    exc.rows = np.concatenate([*rows, exc.rows]) if exc.rows.size else \
                        np.concatenate(rows)
                raise
            left -= n
        return np.concatenate(rows) if rows else np.empty((0, len(self.history.columns)))

    def _plant_steps(self) -> int:
        """Steps per sample of a discrete plant (0: a continuous plant)."""
        ts = float(self.plant.sample_time())
        return max(1, round(ts / self._settings.dt)) if ts > 0 else 0

    def _plant_inputs(self) -> tuple[np.ndarray, np.ndarray]:
        """The MVs and disturbances a discrete plant holds over the sample starting now."""
        u, _ = self.probe()
        d = np.array([float(self.signals[f"disturbance:{v.name}"](self.t))
                      for v in self.plant.disturbances])
        return u, d

    def _plant_sample(self) -> None:
        """``x(k+1) = update(x(k), u(k), d(k))`` of a discrete plant, exactly (no RK)."""
        u, d = self._plant_u if self._plant_u is not None else self._plant_inputs()
        self._plant_u = None
        x = np.asarray(self.plant.update(self.t, self.x, u, d, self.plant.params),
                       dtype=float).ravel()
        if x.shape != self.x.shape or not np.all(np.isfinite(x)):
            raise Diverged(f"t = {self.t:.4g} s: the plant's state is not finite after its "
                           "sample; the run stops here (Clear to start again)")
        self.x = x

    def _controller_record(self) -> np.ndarray:
        """`Controller.recorded_values` as the record takes them (NaN where it gives none)."""
        ctrl = self.controller
        n = len(ctrl.recorded) if ctrl.sampled else 0
        if n == 0:
            return np.zeros(0)
        try:
            vals = np.asarray(ctrl.recorded_values(), dtype=float).ravel()
        except Exception:  # noqa: BLE001 - what it thinks must never stop its run
            vals = np.zeros(0)
        out = np.full(n, np.nan)
        out[: min(n, vals.size)] = vals[:n]
        out[~np.isfinite(out)] = np.nan
        return out

    def sample_due(self) -> bool:
        """Whether a sampled controller in Auto must give its next MVs before the next step."""
        return self._sampled_auto() and self.k >= self._next_sample

    def sample_signals(self) -> Signals:
        """What a sampled controller's `step` is given at the present sample."""
        return self.controller_signals(preview=self.controller.preview)

    def _controller_sample(self) -> None:
        """One sample of a sampled controller, computed here (see `apply_sample`)."""
        sig = self.sample_signals()
        started = time.perf_counter()
        uc = self.controller.step(sig)
        took = time.perf_counter() - started
        if self.scripted_overruns is not None:
            # A replay: the samples that overran in the recorded run overrun here, no others.
            took = math.inf if self.k in self.scripted_overruns else 0.0
        self.apply_sample(uc, took)

    def apply_sample(self, uc: object, took: float) -> None:
        """Apply a sample's MVs ``uc``, computed in ``took`` seconds of wall time, and hold them
        until the next sample.

        A sample whose computation takes longer than the sample time (in wall time, as a real
        controller would have it) is an overrun: it is counted and the last MV is held, as a
        real controller's output would be; its late result is applied at the next sample only
        if that one is late too (an on-time result is fresher and wins). Overruns depend on the
        machine's load, so a run with overruns is not reproducible, and the export says so.

        Raises `Diverged` when ``uc`` has the wrong size or is not finite.
        """
        ctrl = self.controller
        uc = np.asarray(uc, dtype=float).ravel()
        w = self.wiring()
        if uc.shape != (len(w.mv_idx),):
            raise Diverged(f"t = {self.t:.4g} s: the controller {ctrl.name} returned "
                           f"{uc.size} values for {len(w.mv_idx)} manipulated variables")
        if not np.all(np.isfinite(uc)):
            raise Diverged(f"t = {self.t:.4g} s: the controller {ctrl.name} "
                           "returned a non-finite output")
        u = self.u_hold.copy()
        pending, self._pending = self._pending, None
        ts = ctrl.sample_time(ctrl.params)
        if took > ts:
            self.note("overrun")  # wall-clock dependent: a replay makes it again at this step
            count, worst = self.overruns
            self.overruns = (count + 1, max(worst, took))
            self._pending = uc
            uc = pending if pending is not None else u[list(w.mv_idx)]
        u[list(w.mv_idx)] = uc
        self.u_hold = u
        self._recorded = self._controller_record()
        self._next_sample = self.k + max(1, round(ts / self._settings.dt))
        self._sampled_at = self.k

    def _chunk(self, n: int) -> np.ndarray:
        out = _chunks([self], n)[0]
        if isinstance(out, Exception):
            raise out
        return out

    def _batch_key(self, n: int) -> tuple | None:
        """What this simulation must share with others to advance ``n`` steps in one mapped
        call with them (`advance_together`), or None when its next ``n`` steps are not one
        chunk that starts on the record grid: a plant with dead time, a discrete plant, a
        sampled controller in Auto (their chunks are cut at samples) step alone."""
        st = self._settings
        every = st.record_every
        if (not 0 < n <= st.period_steps or n % every or self.k % every
                or self._sampled_auto() or self._plant_steps() or self.dead_time() > 0):
            return None
        w = self.wiring()
        return (id(w.program), w.columns, n, every)

    def _bad_signal(self, G: np.ndarray, times: np.ndarray) -> None:
        """Raise `Diverged` naming the signal that became non-finite (a ramp of 1e308/s...)."""
        names = self.wiring().signal_names
        row, col = np.argwhere(~np.isfinite(G))[0]
        raise Diverged(
            f"the signal {names[col]} is not a finite number at t = {times[row]:.4g} s; the run "
            "was stopped, the history before it is kept. Change the signal or press Clear."
        )

    def _require_healthy(self, n: int, z_all: np.ndarray, rec: np.ndarray, t_start: float,
                  flagged: bool = False) -> None:
        """Return if the chunk is healthy; else raise `Diverged` after recording its good steps.

        ``flagged``: the compiled check already found it unhealthy.
        """
        # One pass each on the healthy path (a NaN fails "<=" too); details only when it fails.
        if not flagged and (np.abs(z_all) <= BLOW_UP).all() and np.isfinite(rec).all():
            return
        lay = self._program().layout
        dt = self.settings.dt
        bad = ~np.isfinite(z_all) | (np.abs(z_all) > BLOW_UP)
        bad_rec = ~np.isfinite(rec)
        # Step j produced the first bad state (z_all[:, j] is z at t + (j+1) dt), or the MV/PV
        # at its start were bad already. Keep the good steps before it, then stop.
        j_z = int(np.argmax(bad.any(axis=0))) if bad.any() else n
        j_r = int(np.argmax(bad_rec.any(axis=0))) if bad_rec.any() else n
        good = min(j_z, j_r)
        if good >= n:  # flagged by the compiled check but not found here: keep nothing of it
            raise Diverged(f"the simulation diverged near t = {t_start:.4g} s; the run was "
                           "stopped, the history before it is kept. Change the parameters or "
                           "press Clear.")
        if j_z <= j_r:
            names = [v.name for v in self.plant.states] + [
                f"state {i + 1} of the controller {self.controller.name}" for i in range(lay.nxc)]
            var = names[int(np.argmax(bad[:, j_z]))]
            when = t_start + dt * (j_z + 1)
        else:
            var, when = "an output or the MV", t_start + dt * j_r
        kept = self._chunk(good) if good > 0 else np.empty((0, len(self.history.columns)))
        raise Diverged(
            f"the simulation diverged at t = {when:.4g} s ({var} became "
            "non-finite or exceeded 1e9); the run was stopped, the history before it is kept. "
            "Change the parameters or press Clear.",
            kept,
        )

    # ------------------------------------------------------------------ changes (at boundaries)
    def _record(self, change: Change) -> None:
        if len(self.changes) < MAX_CHANGES:
            self.changes.append(change)
        else:
            self.changes_complete = False

    def note(self, kind: str, **args: Any) -> None:
        """Record a change the session makes beside the simulation (its speed) for replay."""
        if self._depth == 0:
            after = self._sampled_at == self.k and self._sampled_auto()
            self._record(Change(self.k, self.t, kind, dict(args), after))

    def _log(self, text: str) -> None:
        if len(self.events) < MAX_EVENTS:
            self.events.append((self.t, text))
        elif len(self.events) == MAX_EVENTS:
            self.events.append((self.t, "further changes are not listed"))

    @_records("mode", lambda mode, track=False: {"mode": mode, "track": bool(track)})
    def set_mode(self, mode: Mode, track: bool = False) -> None:
        """Switch Manual/Auto bumplessly (seed 2.3.3).

        ``track``: a student closing the loop; with `track_setpoint` on, each constant set
        point becomes its PV first (e = 0 at the switch). Configuration (a lab file, a
        checkpoint, ``vcl run``, tests) closes the loop on the set points it gave.
        """
        if mode not in ("manual", "auto"):
            raise ConfigError("mode", f"unknown mode {mode!r} (manual or auto)")
        if mode == self.mode:
            return
        self._log(f"mode {mode}")
        sig = self.controller_signals()
        if mode == "auto":
            self.mode = "auto"
            if track and self.track_setpoint:
                self._track(sig)
            self._take_over(sig)
        else:
            u, _ = self.probe()
            self.mode = "manual"
            # The bias becomes the MV being applied, so the manual output continues from it.
            for m, mv in enumerate(self.plant.inputs):
                self.bias[mv.name] = float(u[m] - self.signals[f"mv:{mv.name}"](self.t))
            self.u_hold = u.copy()
        self.history.columns_changed(self.columns())

    @_records("tracking", lambda on: {"on": bool(on)})
    def set_setpoint_tracking(self, on: bool) -> None:
        """Whether closing the loop starts from set points equal to the PVs (on by default)."""
        self.track_setpoint = bool(on)
        self._log(f"set point tracks the PV in Manual: {'on' if on else 'off'}")

    def _track(self, sig: Signals) -> None:
        """Set each constant set point to its PV now (a shaped one, a step or a square wave the
        student set up, is a programme and is kept), unless the controller's set points are
        shifts (`Controller.setpoint_tracking`)."""
        if not type(self.controller).setpoint_tracking:
            return
        for j, cv in enumerate(self.structure.cvs):
            target = f"setpoint:{cv}"
            if self.signals[target].kind == "constant":
                y = float(sig.y[j])
                self.signals[target] = Signal(kind="constant", offset=y)
                sig.r[j] = y
                self._log(f"signal {target}: constant {y:.10g} (tracked the PV)")

    def _take_over(self, sig: Signals) -> None:
        """Initialise the controller so that its output equals the MVs applied now."""
        if self.controller.sampled:
            self.controller.reset(sig)
            self.u_hold = self.probe()[0]
            # On a discrete plant the samples fall on the plant's: it moves only there.
            steps = self._plant_steps()
            self._next_sample = -(-self.k // steps) * steps if steps else self.k
            self._sampled_at = -1
            self._pending = None
            return
        xc, bias = self.controller.initial_state(sig, self.controller.params, self.settings.dt)
        self.xc = np.asarray(xc, dtype=float)
        for mv, b in zip(self.structure.mvs, bias, strict=True):
            self.bias[mv] = float(b)

    @_records("plant_params", lambda values: {"values": dict(values)})
    def set_plant_params(self, values: Mapping[str, float]) -> None:
        checked = self._check(self.plant.parameters, values, "plant")
        structural = any(not p.live and p.name in checked for p in self.plant.parameters)
        new = dict(self.plant.params, **checked)
        self._check_relations(type(self.plant), new, "plant")
        for name, value in checked.items():
            self._log(f"plant {name} = {value:.10g}")
        if structural:
            self.set_plant(type(self.plant), new)
        elif self.controller.follows_plant:
            # Its compiled law was solved from the plant's model: rebuild it (bumpless).
            old = self.plant.params
            self.plant.params = new
            try:
                self.set_controller(type(self.controller), self.controller.params)
            except ConfigError:
                self.plant.params = old
                raise
        else:
            self.plant.params = new
            self.controller.plant_changed(self.plant)

    @_records("controller_params", lambda values: {"values": dict(values)})
    def set_controller_params(self, values: Mapping[str, float]) -> None:
        checked = self._check(self.controller.parameters, values, "controller")
        # A value given again unchanged (an action's result names the scheme) changes nothing:
        # it must not rebuild the controller.
        checked = {k: v for k, v in checked.items() if v != self.controller.params.get(k)}
        if not checked:
            return
        structural = any(not p.live and p.name in checked for p in self.controller.parameters)
        self._check_relations(type(self.controller), dict(self.controller.params, **checked),
                              "controller")
        for name, value in checked.items():
            self._log(f"controller {name} = {value:.10g}")
        if structural:
            cls = type(self.controller)
            params, notes = cls.convert_params(dict(self.controller.params), checked)
            for name, value in params.items():
                if name not in checked and value != self.controller.params.get(name):
                    self._log(f"controller {name} = {value:.10g} (converted)")
            self.set_controller(cls, params)
            self.controller.note_conversion(notes)
        else:
            old = self.controller.params
            new = dict(old, **checked)
            xc = None
            if self.mode == "auto" and not self.controller.sampled:
                # Bumpless retuning: the controller may re-scale its integral so that the new
                # gains take over from the output applied now (no kick at steady state).
                xc = self.controller.retune(old, new, self.xc.copy(), self.controller_signals(),
                                            self.settings.dt)
            self.controller.params = new
            if xc is not None:
                self.xc = np.asarray(xc, dtype=float)

    @staticmethod
    def _check_relations(cls: type, params: Mapping[str, float], where: str) -> None:
        try:
            cls.check_params(params)
        except ParameterError as exc:
            raise ConfigError(f"{where}.{exc.name}", exc.message) from None

    @staticmethod
    def _check(params: tuple, values: Mapping[str, float], where: str) -> dict[str, float]:
        try:
            return validate_params(params, values)
        except ParameterError as exc:
            raise ConfigError(f"{where}.{exc.name}", exc.message) from None

    @_records("controller", lambda cls, params=None: {
        "name": cls.name, "params": None if params is None else dict(params)})
    def set_controller(
        self, cls: type[Controller], params: Mapping[str, float] | None = None
    ) -> None:
        """Swap the controller mid-run; in Auto the new one takes over bumplessly.

        A decentralised controller taking over a non-square structure gets the plant's default
        pairing.
        """
        probed = self.probe() if self.mode == "auto" else None
        old_structure = self.structure
        if cls.decentralised and not old_structure.square:
            self.structure = ControlStructure.from_pairs(self.plant.default_pairing())
        own = cls.structure_for(self.plant) if cls is not type(self.controller) else None
        if own is not None:
            self.structure = own
        try:
            new = self._bound(cls, params)
        except ConfigError:
            self.structure = old_structure
            raise
        if self.structure != old_structure:
            self._reset_signals()
        sig = self.controller_signals(probed=probed) if probed is not None else None
        if probed is not None and not self.controller.sampled:
            self.u_hold = probed[0]
        if sig is not None and cls is type(self.controller) and not new.sampled:
            sig.xc = self.xc.copy()  # a rebuild of the same controller may keep its states
        if cls is not type(self.controller):
            self._log(f"controller {self.controller.name} -> {new.name}")
        self.controller = new
        self.xc = np.zeros(self._nxc(new))
        if self.structure != old_structure:
            self.history.columns_changed(self.columns())
            self._log("pairing " + ", ".join(f"{m} -> {c}" for m, c in self.structure.pairs))
        if sig is not None:
            self._take_over(sig)

    @_records("plant", lambda cls, params=None: {
        "name": cls.name, "params": None if params is None else dict(params)})
    def set_plant(self, cls: type[Plant], params: Mapping[str, float] | None = None) -> None:
        """Swap the plant or rebuild it after a structural change.

        A rebuild of the same plant keeps the state and the history when the variables are
        unchanged (the controller is rebuilt for it, keeping its state); a different plant
        starts a new record at t = 0 (its columns differ). A plant or controller that cannot be
        built leaves the simulation exactly as it was.
        """
        try:
            new = cls(params or {})
        except ParameterError as exc:
            raise ConfigError(f"plant.{exc.name}", exc.message) from None
        same = type(self.plant) is cls and _names(new) == _names(self.plant)
        if same:
            old, self.plant = self.plant, new
            try:
                ctrl = self._bound(type(self.controller), self.controller.params, carry=True)
            except ConfigError:
                self.plant = old
                raise
            if ctrl.nx == self.controller.nx and not ctrl.follows_plant:
                self.controller = ctrl
            else:  # the controller's law or size follows the plant: take over afresh
                self.plant = old
                self._swap_controller_for(new, ctrl)
            return
        structure = (type(self.controller).structure_for(new)
                     or ControlStructure.from_pairs(new.default_pairing()))
        try:
            ctrl = type(self.controller)(self.controller.params, plant=new, structure=structure,
                                         carry=True)
        except (ParameterError, ValueError) as exc:
            raise ConfigError("plant", f"the controller {self.controller.name} cannot be built "
                              f"for the plant {new.name}: {exc}") from None
        self.plant, self.structure, self.controller = new, structure, ctrl
        self.mode = "manual"
        self.bias = {}
        self._reset_signals()
        self.clear()

    def _swap_controller_for(self, plant: Plant, ctrl: Controller) -> None:
        """Rebuild of the same plant whose controller changed size: bumpless take-over."""
        sig = self.controller_signals() if self.mode == "auto" else None
        self.plant, self.controller = plant, ctrl
        self.xc = np.zeros(self._nxc(ctrl))
        if sig is not None:
            self._take_over(sig)

    @_records("pairing", lambda loops: {"loops": [list(p) for p in loops]})
    def set_pairing(self, loops: tuple[tuple[str, str], ...]) -> None:
        """Choose which PV each MV controls (seed 2.2.2); bumpless in Auto."""
        mvs = [v.name for v in self.plant.inputs]
        for mv, pv in loops:
            if mv not in mvs:
                raise ConfigError("pairing", f"{mv!r} is not a manipulated variable of "
                                  f"{self.plant.name} (known: {', '.join(mvs)})")
            allowed = self.plant.pairings.get(mv, ())
            if pv not in allowed:
                raise ConfigError("pairing", f"{mv} cannot be paired with {pv!r} "
                                  f"(allowed: {', '.join(allowed)})")
        if len({mv for mv, _ in loops}) != len(loops) or not loops:
            raise ConfigError(
                "pairing", "give each manipulated variable at most one process variable"
            )
        loops = tuple(loops)
        if len({pv for _, pv in loops}) != len(loops):
            pvs = [pv for _, pv in loops]
            twice = next(pv for pv in pvs if pvs.count(pv) > 1)
            raise ConfigError("pairing", f"{twice} is paired twice")
        self.set_structure(ControlStructure.from_pairs(loops))

    @_records("structure", lambda structure: {"mvs": list(structure.mvs),
                                              "cvs": list(structure.cvs)})
    def set_structure(self, structure: ControlStructure) -> None:
        """Choose the MVs the controller drives and the CVs it controls; bumpless in Auto.

        A decentralised controller needs as many CVs as MVs, each pair allowed by the plant's
        `pairings`; a multivariable one takes any CVs among the plant's possible PVs.
        """
        mvs = [v.name for v in self.plant.inputs]
        pvs = {pv for allowed in self.plant.pairings.values() for pv in allowed}
        for field_name, names, known in (("mvs", structure.mvs, mvs),
                                         ("cvs", structure.cvs, sorted(pvs))):
            if not names:
                raise ConfigError(field_name, "give at least one variable")
            for name in names:
                if name not in known:
                    raise ConfigError(field_name, f"{name!r} is not one of {', '.join(known)}")
            if len(set(names)) != len(names):
                raise ConfigError(field_name, "a variable is given twice")
        if self.controller.decentralised:
            if not structure.square:
                raise ConfigError("cvs", f"the controller {self.controller.name} controls one "
                                  "CV per MV: give as many of each")
            for mv, cv in structure.pairs:
                if cv not in self.plant.pairings.get(mv, ()):
                    raise ConfigError("pairing", f"{mv} cannot be paired with {cv!r} (allowed: "
                                      f"{', '.join(self.plant.pairings.get(mv, ()))})")
        if structure == self.structure:
            return
        old = self.structure
        self.structure = structure
        try:
            new = self._bound(type(self.controller), self.controller.params, carry=True)
        finally:
            self.structure = old
        was_auto = self.mode == "auto"
        logged = len(self.events)
        if was_auto:
            self.set_mode("manual")
        self.structure, self.controller = structure, new
        self._reset_signals()
        self.xc = np.zeros(self._nxc(new))
        self.history.columns_changed(self.columns())
        if was_auto:
            self.set_mode("auto")
        # The loop is reopened and closed again only to re-pair it bumplessly: one event.
        del self.events[logged:]
        if structure.square:
            text = "pairing " + ", ".join(f"{mv} -> {pv}" for mv, pv in structure.pairs)
        else:
            text = f"structure MVs {', '.join(structure.mvs)}; CVs {', '.join(structure.cvs)}"
        self._log(text + ("; r and e now refer to the new process variables"
                          if len(structure.cvs) == 1 else ""))

    @_records("signal", lambda target, signal: {"target": target, "signal": signal.to_dict()})
    def set_signal(self, target: str, signal: Signal) -> None:
        """Set a generator: ``setpoint:<pv>``, ``mv:<mv>`` or ``disturbance:<d>``."""
        if target not in self.signals:
            raise ConfigError("target", f"unknown signal target {target!r} "
                              f"(known: {', '.join(self.signals)})")
        self.signals[target] = signal
        self._log(f"signal {target}: {signal.describe()}")

    @_records("bias", lambda mv, value: {"mv": mv, "value": float(value)})
    def set_bias(self, mv: str, value: float) -> None:
        if mv not in self.bias:
            raise ConfigError("mv", f"unknown manipulated variable {mv!r}")
        if not math.isfinite(value):
            raise ConfigError("value", "the bias must be a finite number")
        self.bias[mv] = float(value)
        self._log(f"bias {mv} = {value:.10g}")
        if self.mode == "manual":
            self.u_hold = np.array([self.bias[v.name] for v in self.plant.inputs])

    @_records("state", lambda x: {"x": np.asarray(x, dtype=float).tolist()})
    def set_state(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=float)
        if x.shape != self.x.shape or not np.all(np.isfinite(x)):
            raise ConfigError("x", f"expected {self.x.size} finite values")
        self.x = x.copy()

    @_records("clear", lambda: {})
    def clear(self) -> None:
        """Erase the history and restart from the initial state at t = 0."""
        self.k = 0
        self._reset_state()
        if self.mode == "auto":
            self._take_over(self.controller_signals())
        self.history = self._new_history()
        self.events = []
        self.overruns = (0, 0.0)

    # ------------------------------------------------------------------ copies for workers
    def snapshot(self) -> Simulation:
        """A copy a worker thread may read while this simulation goes on running.

        Plant, controller, signals, bias and state are copied. The history blocks and the
        dead-time arrays are shared: recorded data is only ever appended beyond what the copy
        sees (a trim allocates new arrays), so sharing costs no data and no race.
        """
        s = copy.copy(self)
        s.plant = copy.copy(self.plant)
        s.plant.params = dict(self.plant.params)
        s.controller = copy.copy(self.controller)
        s.controller.params = dict(self.controller.params)
        s.signals = dict(self.signals)
        s.bias = dict(self.bias)
        s.x, s.xc, s.u_hold = self.x.copy(), self.xc.copy(), self.u_hold.copy()
        s._delay = copy.copy(self._delay)
        s.history = self.history.snapshot()
        s.events = list(self.events)
        s.changes = list(self.changes)
        s._builds, s._prebuilt = {}, {}
        return s

    def dynamic_state(self) -> dict[str, Any]:
        """What changes as the run goes, as JSON-ready data (`vcl.sessions.checkpoint`)."""
        d = self._delay
        return {"k": self.k, "x": self.x.tolist(), "xc": self.xc.tolist(),
                "u_hold": self.u_hold.tolist(), "next_sample": int(self._next_sample),
                "overruns": (int(self.overruns[0]), float(self.overruns[1])),
                "delay_t": d.t[: d.n].tolist(), "delay_u": d.u[:, : d.n].tolist(),
                "plant_u": None if self._plant_u is None else
                [self._plant_u[0].tolist(), self._plant_u[1].tolist()]}

    def restore_dynamic(self, state: Mapping[str, Any]) -> None:
        """Take up a run where `dynamic_state` left it (same structure, built here)."""
        x, xc = np.asarray(state["x"], dtype=float), np.asarray(state["xc"], dtype=float)
        u = np.asarray(state["u_hold"], dtype=float)
        if x.shape != self.x.shape or xc.shape != self.xc.shape or u.shape != self.u_hold.shape:
            raise ValueError("the saved state does not fit the modules of this server")
        self.k, self.x, self.xc, self.u_hold = int(state["k"]), x, xc, u
        self._next_sample = int(state["next_sample"])
        self.overruns = (int(state["overruns"][0]), float(state["overruns"][1]))
        held = state.get("plant_u")
        self._plant_u = None if held is None else (np.asarray(held[0], dtype=float),
                                                   np.asarray(held[1], dtype=float))
        self._delay = _Delay()
        if state["delay_t"]:
            self._delay.push(np.asarray(state["delay_t"], dtype=float),
                             np.asarray(state["delay_u"], dtype=float), self.dead_time())

    # ------------------------------------------------------------------ description
    def describe(self) -> dict[str, object]:
        """Configuration as plain data (the export header and the page's state)."""
        return {
            "plant": self.plant.name,
            "controller": self.controller.name,
            "plant_params": dict(self.plant.params),
            "controller_params": dict(self.controller.params),
            "mode": self.mode,
            "pairing": [list(p) for p in self.loops],
            "structure": {"mvs": list(self.structure.mvs), "cvs": list(self.structure.cvs)},
            "bias": dict(self.bias),
            "signals": {k: s.to_dict() for k, s in self.signals.items()},
            "solver": self.settings.table.name,
            "dt": self.settings.dt,
            "t": self.t,
            "setpoint_tracking": self.track_setpoint,
        }


def _names(plant: Plant) -> tuple[tuple[str, ...], ...]:
    """Names of a plant's variables, group by group (equal: the same record columns)."""
    return tuple(tuple(v.name for v in g) for g in
                 (plant.states, plant.inputs, plant.outputs, plant.disturbances))


# ---------------------------------------------------------------------- chunks, one or many
def advance_together(sims: Sequence[Simulation], steps: Sequence[int],
                     counts: dict[str, int] | None = None) -> list[np.ndarray | Exception]:
    """Advance each of ``sims`` by its ``steps`` (batched stepping, issue 13).

    Simulations whose next steps are one chunk of the same compiled structure
    (`Simulation._batch_key`: the common case of a class on one plant) advance together, one
    mapped call into CasADi for all of them, each with its own state, parameters, signals and
    mode; the others advance one by one (`Simulation.advance`). Either way the numbers are the
    same to the last bit. Returns, per simulation, the rows it recorded or the exception its
    advance raised (`Diverged`, `vcl.history.HistoryFull`, a module's bug), so that one
    session's failure is its own. ``counts``, when given, adds up the simulations advanced
    ``"together"`` (their steps computed by a mapped call) and ``"alone"``.
    """
    results: list[np.ndarray | Exception | None] = [None] * len(sims)
    mapped: dict[str, int] = {"together": 0}
    groups: dict[tuple, list[int]] = {}
    alone: list[int] = []
    for i, (sim, n) in enumerate(zip(sims, steps, strict=True)):
        try:
            key = sim._batch_key(n)
        except Exception as exc:  # noqa: BLE001 - a module's bug stops its session only
            results[i] = exc
            continue
        if key is None:
            alone.append(i)
        else:
            groups.setdefault(key, []).append(i)
    for idx in groups.values():
        if len(idx) == 1:
            alone += idx
            continue
        try:
            outs = _chunks([sims[i] for i in idx], steps[idx[0]], mapped)
        except Exception:  # noqa: BLE001 - a bug of the batch: find whose, one by one
            alone += idx
            continue
        for i, out in zip(idx, outs, strict=True):
            results[i] = out
    if counts is not None:
        counts["together"] = counts.get("together", 0) + mapped["together"]
        counts["alone"] = counts.get("alone", 0) + len(sims) - mapped["together"]
    for i in alone:
        try:
            results[i] = sims[i].advance(steps[i])
        except Exception as exc:  # noqa: BLE001 - handed to the caller, per session
            results[i] = exc
    return results  # type: ignore[return-value]


def _chunks(sims: list[Simulation], n: int, counts: dict[str, int] | None = None
            ) -> list[np.ndarray | Exception]:
    """``n`` steps of each of ``sims``: one simulation's chunk (`Simulation.advance` cuts them),
    or several that share a `_batch_key`. The same code serves both, so that there is one way
    to step: stage inputs per session, their checks for all at once, one compiled call (mapped
    over the sessions when there are several), the recorded rows of all cut in one indexing.

    Returns per simulation its rows, or the `Diverged` or `HistoryFull` that stopped it (its
    state and history then those before the chunk, but for the good steps `Diverged` keeps).
    ``counts["together"]`` adds up those whose steps the mapped call computed.
    """
    B = len(sims)
    w = sims[0].wiring()
    prog = w.program
    lay = prog.layout
    st = sims[0]._settings
    dt, every, m = st.dt, st.record_every, prog.sub
    results: list[np.ndarray | Exception | None] = [None] * B
    k0 = np.array([s.k for s in sims])
    # The times of `StepProgram.grid_times`, a row per session (the same arithmetic).
    grid_t = (m * k0[:, None] + np.arange(m * n + 1)) * dt / m
    holds = [s.u_hold if s._sampled_auto() else None for s in sims]
    G = _staged(sims, grid_t, holds)
    # One pass for both: a NaN or an infinity in a column shows in its min or its max.
    lo, hi = G.min(axis=1), G.max(axis=1)
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):  # whose, only when it fails
        for b in np.flatnonzero(~(np.isfinite(lo).all(axis=1) & np.isfinite(hi).all(axis=1))):
            results[b] = _raised(sims[b]._bad_signal, G[b], grid_t[b])
    varying = lo != hi
    # Where a signal varies it may jump at a step's end: the last RK stage of that step
    # takes the value just before the jump (the next step's first, the value after).
    lefts: list[np.ndarray | None] = [None] * B
    jumpy = [b for b, s in enumerate(sims) if results[b] is None and varying[b].any()
             and not all(sig.continuous for sig in s.signals.values())]
    if jumpy:
        ends = grid_t[jumpy, m::m]
        L = _staged([sims[b] for b in jumpy], ends, [holds[b] for b in jumpy], left=True)
        for j, b in enumerate(jumpy):
            if np.isfinite(L[j]).all():
                lefts[b] = L[j]
            else:
                results[b] = _raised(sims[b]._bad_signal, L[j], ends[j])
    live = [b for b in range(B) if results[b] is None]
    first = min(int(-k0[0]) % every, n)  # the record grid is counted from Clear
    sel = np.arange(first, n, every)
    t_steps = (k0[:, None] + np.arange(n)) * dt
    batch = None
    if len(live) > 1:  # sessions of a batch start on the record grid (first = 0)
        jumps = any(lefts[b] is not None for b in live)
        batch = prog.run_recorded_many(
            np.stack([sims[b]._z() for b in live]), t_steps[live, 0], G[live],
            np.stack([sims[b]._params() for b in live]),
            np.stack([sims[b]._bias_vector() for b in live]), every,
            np.stack([lefts[b] if lefts[b] is not None else G[b, m::m] for b in live])
            if jumps else None)
    parts: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for j, b in enumerate(live):
        if batch is not None and batch[3][j]:
            parts[b] = (batch[0][j], batch[1][j], batch[2][j])
            if counts is not None:
                counts["together"] += 1
            continue
        try:  # alone, or unhealthy in the batch: the session's own call says where and why
            parts[b] = _chunk_alone(sims[b], n, G[b], lefts[b], varying[b], t_steps[b], first)
        except Diverged as exc:
            results[b] = exc
    ok = [b for b in live if b in parts]
    if ok:
        every_one = len(ok) == B  # the usual case: no copies of the batch's arrays
        z_end = _stacked([parts[b][0] for b in ok])
        rows = _rows([sims[b] for b in ok], w, (t_steps if every_one else t_steps[ok])[:, sel],
                     _stacked([parts[b][1] for b in ok]), _stacked([parts[b][2] for b in ok]),
                     (G if every_one else G[ok])[:, m * sel, :])
        for j, b in enumerate(ok):
            s, out = sims[b], np.ascontiguousarray(rows[j])
            s.x = z_end[j, : lay.nx].copy()
            s.xc = z_end[j, lay.nx :].copy()
            s.k = int(k0[b]) + n
            try:
                s.history.append(out)
                results[b] = out
            except HistoryFull as exc:
                results[b] = exc
    return results  # type: ignore[return-value]


def _staged(sims: Sequence[Simulation], times: np.ndarray, holds: Sequence[np.ndarray | None],
            left: bool = False, delayed: bool = True) -> np.ndarray:
    """Stage inputs of the compiled step for simulations of one structure, each at its row of
    ``times`` (B, ...) -> (B, ..., width); with ``left`` the signals' values just before
    ``times`` (`vcl.signals.Signal.left`); with ``delayed=False`` the dead-time block left at
    zero (a probe's). A session alone is a batch of one.

    A column's signals are evaluated for all the sessions in one call (`vcl.signals.evaluate`,
    the same bits as one by one). ``holds[b]``: the MVs a sampled controller in Auto holds,
    which then stand in the MV columns of session ``b``; None: its bias plus its MV signal.
    """
    s0 = sims[0]
    lay = s0._program().layout
    S = np.zeros((*times.shape, lay.width))
    c = 0
    for cv in s0.structure.cvs:
        S[..., c] = evaluate([s.signals[f"setpoint:{cv}"] for s in sims], times, left)
        c += 1
    held = [b for b, h in enumerate(holds) if h is not None]
    free = [b for b, h in enumerate(holds) if h is None]
    every = len(free) == len(sims)
    for m, mv in enumerate(s0.plant.inputs):
        for b in held:
            S[b, ..., c] = holds[b][m]  # type: ignore[index]
        if free:
            name = mv.name
            bias = np.reshape([sims[b].bias[name] for b in free], (-1,) + (1,) * (times.ndim - 1))
            S[(slice(None) if every else free), ..., c] = bias + evaluate(
                [sims[b].signals[f"mv:{name}"] for b in free], times if every else times[free],
                left)
        c += 1
    for dv in s0.plant.disturbances:
        S[..., c] = evaluate([s.signals[f"disturbance:{dv.name}"] for s in sims], times, left)
        c += 1
    if lay.delayed and delayed:
        for b, s in enumerate(sims):
            S[b, ..., c:] = s._delay.at(times[b] - s.dead_time(), lay.nu, lambda s=s: s.probe()[0])
    return S


def _stacked(arrays: list[np.ndarray]) -> np.ndarray:
    """``np.stack(arrays)``; a view of a batch of one (a session's own chunk, every period)."""
    return arrays[0][None] if len(arrays) == 1 else np.stack(arrays)


def _raised(fn: Callable[..., None], *args: Any) -> Exception:
    """The `Diverged` that ``fn(*args)`` raises (a check that fails)."""
    try:
        fn(*args)
    except Diverged as exc:
        return exc
    raise AssertionError("a failing check did not raise")


def _chunk_alone(s: Simulation, n: int, G: np.ndarray, left: np.ndarray | None,
                 varying: np.ndarray, t_steps: np.ndarray, first: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One session's compiled call: its final state, and the states and the MVs and outputs
    at the recorded steps ``first, first + every, ...``. Raises `Diverged` (with the good
    steps' rows) when it blows up."""
    prog = s._program()
    lay = prog.layout
    every = s._settings.record_every
    z0, t_start = s._z(), s.t
    p, bias = s._params(), s._bias_vector()
    L = left.T if left is not None else None
    if lay.delayed:
        # The dead-time history needs the MV of every step.
        z_all, rec = prog.run(z0, t_start, G.T, p, bias, L)
        s._require_healthy(n, z_all, rec, t_start)
        s._delay.push(t_steps, rec[: lay.nu], keep=s.dead_time())
        sel = np.arange(first, n, every)
        z_sel = np.hstack([z0[:, None], z_all[:, :-1]])[:, sel]
        return z_all[:, -1], z_sel, rec[:, sel]
    z_end, z_sel, rec_sel, healthy = prog.run_recorded(z0, t_start, G.T, p, bias, first, every,
                                                       L, varying)
    if not healthy:  # CasADi's check failed: rerun in full to say where and why
        z_all, rec = prog.run(z0, t_start, G.T, p, bias, L)
        s._require_healthy(n, z_all, rec, t_start, flagged=True)
    return z_end, z_sel, rec_sel


def _rows(sims: list[Simulation], w: Wiring, t: np.ndarray, z: np.ndarray, rec: np.ndarray,
          S0: np.ndarray) -> np.ndarray:
    """Recorded rows of each of ``sims`` (B, k, columns): every source stacked once, then the
    columns picked by one index. ``rec`` holds the MVs, the outputs and the derived outputs,
    as the compiled step returns them; ``S0`` the first-stage inputs (B, k, W)."""
    plant, ctrl = sims[0].plant, sims[0].controller
    ncv, nu, nd = len(w.cv_idx), len(plant.inputs), len(plant.disturbances)
    r = S0[:, :, :ncv].transpose(0, 2, 1)
    d = S0[:, :, ncv + nu : ncv + nu + nd].transpose(0, 2, 1)
    e = r - rec[:, nu:][:, list(w.cv_idx)]
    if any(s.mode != "auto" for s in sims):  # no loop in Manual: r and e are not recorded
        manual = np.array([s.mode != "auto" for s in sims])[:, None, None]
        r, e = np.where(manual, np.nan, r), np.where(manual, np.nan, e)
    sources = [t[:, None, :], z[:, : len(plant.states)], rec, d, r, e]
    # A sampled controller's own record, held since its last sample (NaN in Manual).
    n = len(ctrl.recorded) if ctrl.sampled else 0
    if n:
        held = _stacked([s._recorded if s._sampled_auto() and s._recorded.size == n
                         else np.full(n, np.nan) for s in sims])
        sources.append(np.repeat(held[:, :, None], t.shape[1], axis=2))
    stacked = np.concatenate(sources, axis=1)
    return stacked[:, w.row_index, :].transpose(0, 2, 1)
