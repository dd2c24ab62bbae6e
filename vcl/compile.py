"""Compile a plant and a controller into one symbolic RK step, repeated over a period.

The plant's ``f``/``h`` and a continuous controller's ``deriv``/``output`` are traced once with
CasADi symbols; the closed loop ``z = [x; xc]`` is stepped by an explicit RK table, and CasADi's
``mapaccum`` repeats that step ``n`` times; for a step of up to `EXPAND_MAX` instructions the
whole period is then expanded into one flat SX function with a single argument
(`StepProgram.run_recorded`), while a large plant's period stays the repeated step. One call
per period (50 steps at the defaults) replaces thousands of Python calls, which is what lets
one process hold hundreds of sessions at real time. Live parameters are inputs of the compiled
function, so changing one never recompiles; compiled functions are cached and shared by every
session with the same structure.

Layout of one step's inputs:

``z``      [x; xc]
``t``      time at the start of the step
``S``      for each RK stage: [r (CVs), u_manual (MVs), d (disturbances), u_delayed (MVs, only
           for a plant with dead time)] stacked stage after stage
``p``      [plant parameters; controller parameters]
``bias``   one per MV the controller drives

and its outputs: the next ``z`` and, at the start of the step, ``[u (MVs); y (outputs)]``.
The derived outputs ``g`` are a separate function of the step's start (`StepProgram.derived`),
evaluated only at the steps a chunk records: a swarm's pairwise distances are a sixth of its
step, and inside the repeated step (`mapaccum`) of a large plant every output is computed at
every step.
"""

from __future__ import annotations

import functools
import threading
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from . import native
from .controller import Controller, Signals
from .plant import Plant
from .solvers import ButcherTable, explicit_rk_step
from .workers import lower_priority

__all__ = ["Evaluation", "Layout", "StepProgram", "compile_program", "chunk_shapes", "BLOW_UP",
           "PACKED_MAX", "EXPAND_MAX", "MAP_MAX"]

#: A state beyond this magnitude counts as a diverging run.
BLOW_UP = 1e9

#: Packed (period-long) functions kept per compiled program beyond the fully varying ones that
#: `StepProgram.warm` pins (13 chunk shapes at the defaults, each with and without the left
#: limits of a jumping signal), least recently used dropped: the variants for a particular
#: pattern of constant rows are an optimisation, bounded here. A packed function of the DC
#: motor costs some 0.4 MB.
PACKED_MAX = 32

#: Instructions of one step up to which a period is expanded into one flat SX function. Above
#: it the period stays CasADi's `mapaccum` of the step (MX), built in a fraction of the time and
#: memory. Measured (26 warmed shapes, one period of 50 steps, PID in Auto):
#:
#: ==================  ============  ===========================  =====================
#: step (instructions)  expanded      warm-up                      one period
#: ==================  ============  ===========================  =====================
#: 50 tanks (1,461)     yes / no      1.08 / 0.36 s                2.3 / 3.8 ms
#: 500 tanks (13,161)   yes / no      5.9 / 0.7 s, +340 / +0 MB    9.1 / 8.4 ms
#: 20 robots (13,490)   yes / no      3.7 / 2.5 s, +245 / +0 MB    6.0 / 10.5 ms
#: ==================  ============  ===========================  =====================
#:
#: so a small step gains 1.7x from expansion at little cost, and a large one pays seconds and
#: hundreds of MB per structure for at most 1.7x (the 50-robot swarm's warm-up: 34 s expanded).
EXPAND_MAX = 5000

#: Sessions per mapped call (`StepProgram.run_recorded_many`). A batch is cut into powers of two
#: up to this, so each pinned variant has at most 6 mapped functions (2 to 64 sessions; each a
#: small wrapper of the packed function it maps), and no single call holds the event loop for
#: more than about 64 sessions' arithmetic.
MAP_MAX = 64

#: Sessions in one batch from which a structure's variant is built as native code
#: (`vcl.native`): a class on one plant. A build costs seconds of a core, so a structure one
#: student tries is left to CasADi's virtual machine.
NATIVE_FROM = 8


def chunk_shapes(period: int, every: int) -> list[tuple[int, tuple[int, int]]]:
    """``(n, (first, every))`` of every chunk `vcl.engine.chunk_length` can cut."""
    shapes = [(n, (0, every)) for n in range(every, period + 1, every)]
    m = 1
    while m < every:
        shapes += [(m, (0, every)), (m, (m, every))]  # on the record grid, or off it
        m *= 2
    return shapes


def _saturate(u: ca.SX, limits: tuple[float, float] | None) -> ca.SX:
    return u if limits is None else ca.fmin(ca.fmax(u, float(limits[0])), float(limits[1]))


def _col(v: Any) -> ca.SX:
    if isinstance(v, list | tuple):
        return ca.vertcat(*v) if len(v) else ca.SX(0, 1)
    return ca.SX(v) if not isinstance(v, ca.SX) else v


@dataclass(frozen=True)
class Layout:
    """Sizes of the blocks of the compiled step."""

    nx: int
    nxc: int
    nl: int
    nu: int
    ny: int
    nd: int
    delayed: bool
    ng: int = 0  # derived outputs, recorded after the outputs

    @property
    def nrec(self) -> int:
        """Values recorded at the start of each step: MVs, outputs, derived outputs."""
        return self.nu + self.ny + self.ng

    @property
    def width(self) -> int:
        """Stage-input width of one RK stage."""
        return self.nl + self.nu + self.nd + (self.nu if self.delayed else 0)


class Evaluation:
    """A packed function called through CasADi's buffer interface (`casadi.Function.buffer`).

    Its one input and one output are NumPy arrays of its own, one pair per thread (the event
    loop and the workers that rehearse a change call the same function), so a call neither
    converts a NumPy array to a DM nor the result back: that conversion cost more than the
    arithmetic of a period, for the same numbers to the last bit (`vcl bench --engine`
    measures both, docs/figures.md quotes a kept run).
    """

    def __init__(self, fn: ca.Function) -> None:
        self.fn = fn
        self._local = threading.local()

    def __call__(self, parts: list[Any]) -> np.ndarray:
        """The output for the input made of ``parts`` laid end to end (a new array)."""
        mine = getattr(self._local, "io", None)
        if mine is None:
            buf, run = self.fn.buffer()
            arg, res = np.zeros(self.fn.nnz_in(0)), np.zeros(self.fn.nnz_out(0))
            buf.set_arg(0, memoryview(arg))
            buf.set_res(0, memoryview(res))
            mine = self._local.io = (buf, run, arg, res)  # the buffer must outlive the arrays
        _, run, arg, res = mine
        np.concatenate(parts, out=arg)
        run()
        return res.copy()


@dataclass
class StepProgram:
    """A compiled step and its ``n``-fold repetitions (built on demand, cached).

    `run` is the fast path the engine takes once per period. Its inputs are laid on a grid of
    half steps: the stage times of RK4 (c = 0, 1/2, 1/2, 1) fall on ``t0 + j dt / 2``, and the
    last stage of a step is the first of the next, so a period of ``n`` steps needs the signals
    at ``2 n + 1`` instants instead of ``4 n``. Crossing into CasADi costs more per number than
    the arithmetic does, so this halves the largest cost of a period.
    """

    layout: Layout
    step: ca.Function
    dt: float
    c: tuple[float, ...]
    #: ``(t, x, u, S0, p) -> g``: the derived outputs at a step's start from its state, MVs and
    #: first-stage inputs; None for a plant without derived outputs.
    derived: ca.Function | None = None
    #: ``(z0, p, seconds) -> values`` appended to ``p`` for a chunk starting from ``z0``: a
    #: controller's `chunk_values` (the step's ``p`` input holds them last); None: none.
    chunk: Callable[[np.ndarray, np.ndarray, float], np.ndarray] | None = None
    _repeats: dict[int, ca.Function] = field(default_factory=dict)
    _packed: OrderedDict[tuple, Evaluation] = field(default_factory=OrderedDict)
    #: The fully varying variants built by `warm`: the fallback of every chunk, never evicted.
    _pinned: dict[tuple, Evaluation] = field(default_factory=dict)
    #: ``_pinned`` variants mapped over 2, 4, ... `MAP_MAX` sessions, by (key, sessions).
    _mapped: dict[tuple, Evaluation] = field(default_factory=dict)
    #: Keys the background packer is building (each is submitted once).
    _in_flight: set[tuple] = field(default_factory=set)
    #: Pinned keys whose native build was asked for (each once, whatever its outcome).
    _native: set[tuple] = field(default_factory=set)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    @functools.cached_property
    def sub(self) -> int:
        """Grid points per step (2 for tables whose nodes are multiples of 1/2); asked several
        times a period, so computed once."""
        for m in (1, 2, 3, 4, 6):
            if all(abs(ci * m - round(ci * m)) < 1e-12 for ci in self.c):
                return m
        raise NotImplementedError("RK nodes that are not multiples of 1/2, 1/3 or 1/4")

    def step_params(self, z0: np.ndarray, p: np.ndarray, seconds: float) -> np.ndarray:
        """The step's ``p`` input for a chunk of ``seconds`` from ``z0``: the parameters, and the
        controller's chunk values after them when it has any."""
        return p if self.chunk is None else np.concatenate([p, self.chunk(z0, p, seconds)])

    def grid_times(self, k0: int, n: int) -> np.ndarray:
        """The instants at which `run` needs the stage inputs from step ``k0``, shape
        (sub * n + 1,): whole multiples of ``dt / sub``, never a running sum, so a signal
        that steps at 0.5 s is seen at 0.5 s."""
        m = self.sub
        return (m * k0 + np.arange(m * n + 1)) * self.dt / m

    def warm(self, shapes: list[tuple[int, tuple[int, int]]]) -> None:
        """Build the packed functions of ``shapes`` for fully varying inputs (in a worker),
        the variant every chunk can fall back on."""
        every = (True,) * self.layout.width
        # A plant with dead time runs every chunk in full (`run`): its record comes later.
        for n, rec in dict.fromkeys((n, None if self.layout.delayed else rec)
                                    for n, rec in shapes):
            for jumps in ((), every):  # without and with a signal that jumps at a step's end
                key = (n, every, rec, jumps)
                if key not in self._pinned:
                    fn = self._ready(*key) or self._pack(*key)
                    with self._lock:
                        self._pinned[key] = fn

    def repeated(self, n: int) -> ca.Function:
        """``n`` steps: (z0, t (1, n), S (W*stages, n), p, bias) -> (z (nz, n), rec (nu+ny, n))."""
        fn = self._repeats.get(n)
        if fn is None:
            fn = self.step.mapaccum(f"steps{n}", n)
            self._repeats[n] = fn
        return fn

    def run(
        self, z0: np.ndarray, t0: float, grid: np.ndarray, p: np.ndarray, bias: np.ndarray,
        left: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``n`` steps from ``z0`` at ``t0``; ``grid`` holds the stage inputs (W, sub * n + 1).

        ``left`` (W, n): the inputs just before the end of each step, where a signal jumps at
        a step's end (its last stage must see the value before the jump; the next step's
        first stage, on the same grid point, the value after). Returns the states after each
        step (nz, n) and, at the start of each step, the MVs and outputs (nu + ny, n).
        """
        n = (grid.shape[1] - 1) // self.sub
        res = self._call(n, None, z0, t0, grid, p, bias, left)
        nz = self.layout.nx + self.layout.nxc
        res = res.reshape(nz + self.layout.nrec, n, order="F")
        return res[:nz], res[nz:]

    def run_recorded(
        self, z0: np.ndarray, t0: float, grid: np.ndarray, p: np.ndarray, bias: np.ndarray,
        first: int, every: int, left: np.ndarray | None = None,
        varying: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """`run`, returning only what the engine records: the final state, and the states, MVs
        and outputs at the start of steps ``first, first + every, ...``, and whether every value
        of the chunk stayed finite and below `BLOW_UP` (checked inside CasADi). ``varying``:
        which rows of ``grid`` are not constant, when the caller knows already."""
        n = (grid.shape[1] - 1) // self.sub
        res = self._call(n, (first, every), z0, t0, grid, p, bias, left, varying)
        lay = self.layout
        nz, nr = lay.nx + lay.nxc, lay.nrec
        k = len(range(first, n, every))
        z_end = res[:nz]
        z_rec = res[nz : nz + nz * k].reshape(nz, k, order="F")
        rec = res[nz + nz * k : nz + (nz + nr) * k].reshape(nr, k, order="F")
        total, peak = res[-2], res[-1]
        return z_end, z_rec, rec, bool(np.isfinite(total) and peak <= BLOW_UP)

    def run_recorded_many(
        self, z0: np.ndarray, t0: np.ndarray, grid: np.ndarray, p: np.ndarray,
        bias: np.ndarray, every: int, left: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """`run_recorded` of ``B`` sessions of this structure whose chunks start on the record
        grid (``first = 0``), in one mapped call per power of two of sessions (CasADi's
        ``map`` of the fully varying variant `warm` pins: the same arithmetic, so the same
        numbers to the last bit as the sessions' calls one by one).

        Shapes, a row per session: ``z0`` (B, nz), ``t0`` (B,), ``grid`` (B, sub * n + 1, W),
        ``p`` (B, np), ``bias`` (B, nb), ``left`` (B, n, W) or None. Returns ``z_end``
        (B, nz), ``z_rec`` (B, nz, k), ``rec`` (B, nrec, k) and whether each stayed healthy
        (B,); None when the variant is not built yet (the caller then steps one by one).
        """
        B, T, _ = grid.shape
        n = (T - 1) // self.sub
        key = (n, (True,) * self.layout.width, (0, every), (True,) * grid.shape[2]
               if left is not None else ())
        with self._lock:
            if key not in self._pinned:
                return None
        if self.chunk is not None:  # a controller's chunk values, each session its own
            p = np.stack([self.step_params(z, q, n * self.dt) for z, q in zip(z0, p, strict=True)])
        parts = [z0, p, bias, t0[:, None], grid.reshape(B, -1)]
        if left is not None:
            parts.append(left.reshape(B, -1))
        X = np.concatenate(parts, axis=1)  # row b: session b's argument, as `_call` lays it
        if B >= NATIVE_FROM:
            self._go_native(key)
        out = []
        done = 0
        while done < B:
            size = min(MAP_MAX, 1 << ((B - done).bit_length() - 1))
            out.append(self._mapped_fn(key, size)([X[done : done + size].ravel()])
                       .reshape(size, -1))
            done += size
        res = np.concatenate(out) if len(out) > 1 else out[0]
        lay = self.layout
        nz, nr = lay.nx + lay.nxc, lay.nrec
        k = len(range(0, n, every))
        z_end = res[:, :nz]
        z_rec = res[:, nz : nz + nz * k].reshape(B, k, nz).transpose(0, 2, 1)
        rec = res[:, nz + nz * k : nz + (nz + nr) * k].reshape(B, k, nr).transpose(0, 2, 1)
        healthy = np.isfinite(res[:, -2]) & (res[:, -1] <= BLOW_UP)
        return z_end, z_rec, rec, healthy

    def _mapped_fn(self, key: tuple, size: int) -> Evaluation:
        """The pinned variant ``key`` over ``size`` sessions (itself for one): a Map node
        around the packed function, built in under a millisecond (0.1-0.9 ms for 2-64
        sessions of DC motor + PID), so on the loop."""
        with self._lock:
            fn = self._pinned[key] if size == 1 else self._mapped.get((key, size))
        if fn is None:
            fn = Evaluation(self._pinned[key].fn.map(size))
            with self._lock:
                self._mapped[(key, size)] = fn
        return fn

    def _go_native(self, key: tuple) -> None:
        """Build the pinned variant ``key`` as native code in the background (once), then
        use it for every session of this structure, alone or mapped; the same bits."""
        with self._lock:
            if key in self._native or not native.config().enabled \
                    or self.step.n_instructions() > EXPAND_MAX:
                return  # a large step's C takes minutes to build (docs/architecture.md)
            self._native.add(key)
        _NATIVE.submit(self._build_native, key)

    def _build_native(self, key: tuple) -> None:
        fn = native.build(self._pinned[key].fn)
        if fn is not None:
            with self._lock:
                self._pinned[key] = Evaluation(fn)
                for mapped in [k for k in self._mapped if k[0] == key]:
                    del self._mapped[mapped]

    def _call(self, n: int, record: tuple[int, int] | None, z0: np.ndarray, t0: float,
              grid: np.ndarray, p: np.ndarray, bias: np.ndarray,
              left: np.ndarray | None = None, rows_varying: np.ndarray | None = None
              ) -> np.ndarray:
        # Rows of the grid that are constant over the chunk (a constant set point, a zero
        # disturbance, the bias) travel as one number each instead of 2n + 1.
        if rows_varying is None:
            rows_varying = grid.min(axis=1) != grid.max(axis=1)
        varying = tuple(rows_varying.tolist())
        # Rows that jump at a step's end in this chunk (a step, a square wave's edge) also send
        # their left limits there; almost every chunk has none.
        ends = grid[:, self.sub :: self.sub]
        jumps = (tuple(bool(j) for j in (left != ends).any(axis=1))
                 if left is not None else ())
        if not any(jumps):
            jumps = ()
        fn = self._ready(n, varying, record, jumps)
        if fn is None:
            # Not packed yet for this pattern of constant rows: run the fully varying variant
            # (warmed by `warm`, always correct, a little slower) and pack this one in the
            # background, so that the event loop never waits for a compile.
            every = (True,) * len(varying)
            jumps_all = every if jumps else ()
            fallback = self._ready(n, every, record, jumps_all)
            if fallback is None:
                fn = self._packed_fn(n, varying, record, jumps)
            else:
                key = (n, varying, record, jumps)
                with self._lock:
                    submit = key not in self._in_flight
                    self._in_flight.add(key)
                if submit:
                    _BACKGROUND.submit(self._pack_in_background, key)
                fn, varying, jumps = fallback, every, jumps_all
        rows = np.array(varying)
        p = self.step_params(z0, p, n * self.dt)
        # Each argument crossing into CasADi has a fixed cost larger than the arithmetic of a
        # few steps: everything goes in as one column.
        parts = [z0, p, bias, [t0], grid[~rows, 0], grid[rows].ravel(order="F")]
        if jumps:
            parts.append(left[np.array(jumps)].ravel(order="F"))  # type: ignore[index]
        return fn(parts)

    def _ready(self, n: int, varying: tuple[bool, ...], record: tuple[int, int] | None,
               jumps: tuple[bool, ...] = ()) -> Evaluation | None:
        key = (n, varying, record, jumps)
        with self._lock:
            fn = self._pinned.get(key) or self._packed.get(key)
            if key in self._packed:
                self._packed.move_to_end(key)
            return fn

    def _pack_in_background(self, key: tuple) -> None:
        try:
            self._packed_fn(*key)
        finally:
            with self._lock:
                self._in_flight.discard(key)

    def _packed_fn(self, n: int, varying: tuple[bool, ...], record: tuple[int, int] | None,
                   jumps: tuple[bool, ...] = ()) -> Evaluation:
        fn = self._ready(n, varying, record, jumps)
        if fn is not None:
            return fn
        key = (n, varying, record, jumps)
        fn = self._pack(n, varying, record, jumps)
        with self._lock:
            self._packed[key] = fn
            while len(self._packed) > PACKED_MAX:
                self._packed.popitem(last=False)
        return fn

    def _pack(self, n: int, varying: tuple[bool, ...], record: tuple[int, int] | None,
              jumps: tuple[bool, ...] = ()) -> Evaluation:
        st = self.step
        nz, np_, nb = st.size1_in(0), st.size1_in(3), st.size1_in(4)
        m = self.sub
        nv = sum(varying)
        nc = len(varying) - nv
        nconst = nz + np_ + nb + 1 + nc
        nj = sum(jumps)
        arg = ca.MX.sym("arg", nconst + nv * (m * n + 1) + nj * n)
        const, g = arg[:nconst], arg[nconst : nconst + nv * (m * n + 1)]
        z0, p, b = const[:nz], const[nz : nz + np_], const[nz + np_ : nz + np_ + nb]
        t0 = const[nz + np_ + nb]
        fixed = const[nz + np_ + nb + 1 :]
        Gv = ca.reshape(g, nv, m * n + 1)
        rows, iv, ic = [], 0, 0
        for v in varying:
            if v:
                rows.append(Gv[iv, :])
                iv += 1
            else:
                rows.append(ca.repmat(fixed[ic], 1, m * n + 1))
                ic += 1
        G = ca.vertcat(*rows)
        stages = [G[:, [m * k + round(ci * m) for k in range(n)]] for ci in self.c]
        if nj:
            # The stages at a step's end (c = 1) see the left limits of the rows that jump.
            Lj = ca.reshape(arg[nconst + nv * (m * n + 1) :], nj, n)
            jump_rows = [i for i, j in enumerate(jumps) if j]
            for s_i, ci in enumerate(self.c):
                if round(ci * m) == m:
                    cols = [stages[s_i][i, :] for i in range(len(varying))]
                    for k, i in enumerate(jump_rows):
                        cols[i] = Lj[k, :]
                    stages[s_i] = ca.vertcat(*cols)
        S = ca.vertcat(*stages)
        T = t0 + self.dt * ca.DM(np.arange(n)).T
        zs, rec = self.repeated(n)(z0, T, S, ca.repmat(p, 1, n), ca.repmat(b, 1, n))
        # z at the start of step j is z0 for j = 0, else the state after step j - 1.
        zfull = ca.horzcat(z0, zs)
        if record is None:
            rec = self._with_derived(rec, zfull, stages[0], T, p, list(range(n)))
            return self._finish(ca.Function(f"packed{n}", [arg], [ca.vertcat(zs, rec)]))
        first, every = record
        sel = list(range(first, n, every))
        z_rec = zfull[:, sel]
        r_rec = self._with_derived(rec[:, sel], zfull, stages[0], T, p, sel)
        # NaN and Inf propagate through the sum; the peak bounds the magnitude. Only the
        # recorded rows enter it: the derived outputs of the steps in between (a swarm's
        # pairwise distances) are then never computed (a non-finite MV reaches the state).
        total = ca.sum1(ca.sum2(ca.fabs(zs))) + ca.sum1(ca.sum2(ca.fabs(r_rec)))
        peak = ca.mmax(ca.fabs(zs))
        out = ca.vertcat(zs[:, -1], ca.vec(z_rec), ca.vec(r_rec), total, peak)
        return self._finish(ca.Function(f"recorded{n}", [arg], [out]))

    def _with_derived(self, rec: ca.MX, zfull: ca.MX, S0: ca.MX, T: ca.MX, p: ca.MX,
                      cols: list[int]) -> ca.MX:
        """``rec`` (the MVs and outputs at the steps ``cols``) with the derived outputs of those
        steps below, computed there only."""
        if self.derived is None:
            return rec
        k = len(cols)
        if not k:
            return ca.MX(self.layout.nrec, 0)
        nx, nu = self.layout.nx, self.layout.nu
        g = self.derived.map(k)(T[:, cols], zfull[:nx, cols], rec[:nu, :], S0[:, cols],
                                ca.repmat(p, 1, k))
        return ca.vertcat(rec, g)

    def _finish(self, fn: ca.Function) -> Evaluation:
        """``fn`` expanded into one flat SX program, which runs up to twice as fast in CasADi's
        virtual machine as the nested MX calls of mapaccum, where the step is small enough
        for that to pay (`EXPAND_MAX`), ready to be called through its buffer."""
        return Evaluation(fn.expand() if self.step.n_instructions() <= EXPAND_MAX else fn)


#: Packs the variants `StepProgram._call` found missing, one at a time, off the event loop.
_BACKGROUND = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vcl-pack",
                                 initializer=lower_priority)

#: Builds native code (`StepProgram._go_native`), one library at a time: mostly the C compiler's
#: time, in its own process, so it is not queued behind the packer's variants.
_NATIVE = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vcl-native",
                             initializer=lower_priority)

_CACHE: OrderedDict[tuple, StepProgram] = OrderedDict()
_CACHE_SIZE = 64
_CACHE_LOCK = threading.Lock()


def compile_program(
    plant: Plant,
    controller: Controller,
    mv_idx: tuple[int, ...],
    cv_idx: tuple[int, ...],
    auto: bool,
    delayed: bool,
    dt: float,
    table: ButcherTable,
) -> StepProgram:
    """The compiled step for this structure, from the shared cache when possible.

    ``mv_idx`` and ``cv_idx`` are the plant's inputs the controller drives and the outputs it
    controls; ``auto`` is True when a continuous controller drives them (a sampled one is
    applied through ``u_manual``). The cache key holds everything the program depends on,
    the numerical settings included. Safe to call from worker threads.
    """
    key = (
        type(plant),
        plant.structure_key(),
        type(controller),
        controller.structure_key(),
        tuple(p.name for p in controller.parameters),
        controller.nx,
        mv_idx,
        cv_idx,
        auto,
        delayed,
        dt,
        table.name,
        table.c,
    )
    with _CACHE_LOCK:
        prog = _CACHE.get(key)
        if prog is not None:
            _CACHE.move_to_end(key)
            return prog
    prog = _build(plant, controller, mv_idx, cv_idx, auto, delayed, dt, table)
    with _CACHE_LOCK:
        prog = _CACHE.setdefault(key, prog)
        if len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return prog


def _build(
    plant: Plant,
    controller: Controller,
    mv_idx: tuple[int, ...],
    cv_idx: tuple[int, ...],
    auto: bool,
    delayed: bool,
    dt: float,
    table: ButcherTable,
) -> StepProgram:
    nx, nu, ny, nd = (
        len(plant.states),
        len(plant.inputs),
        len(plant.outputs),
        len(plant.disturbances),
    )
    ncv, nmv = len(cv_idx), len(mv_idx)
    nxc = 0 if controller.sampled else controller.nx
    lay = Layout(nx, nxc, ncv, nu, ny, nd, delayed, len(plant.derived))
    W = lay.width

    pp = plant.symbols()
    pc = {p.name: ca.SX.sym("c_" + p.name) for p in controller.parameters}
    # A controller's chunk values (`Controller.chunk_values`) travel last in p.
    nq = controller.chunk_size if auto and nmv and not controller.sampled else 0
    q = ca.SX.sym("q", nq)
    p = ca.vertcat(*pp.values(), *pc.values(), q) if (pp or pc or nq) else ca.SX(0, 1)
    z = ca.SX.sym("z", nx + nxc)
    t = ca.SX.sym("t")
    S = ca.SX.sym("S", W * table.stages)
    bias = ca.SX.sym("bias", nmv)
    measured = [j for j, v in enumerate(plant.disturbances) if v.measured]

    def stage_signals(i: int, zi: ca.SX) -> tuple[ca.SX, ...]:
        base = i * W
        r = S[base : base + ncv]
        um = S[base + ncv : base + ncv + nu]
        d = S[base + ncv + nu : base + ncv + nu + nd]
        ud = S[base + ncv + nu + nd : base + W] if delayed else None
        ti = t + table.c[i] * dt
        x, xc = zi[:nx], zi[nx:]
        y = _col(plant.h(ti, x, um, d, pp))
        if auto and nmv:
            sig = Signals(
                r=r, y=ca.vertcat(*[y[j] for j in cv_idx]), bias=bias, outputs=y,
                d=ca.vertcat(*[d[j] for j in measured]) if measured else ca.SX(0, 1),
                x=x if plant.measurable_state else None, t=0.0, chunk=q if nq else None,
            )
            uc = _col(controller.output(xc, sig, pc, dt))
            u = ca.vertcat(*[uc[mv_idx.index(m)] if m in mv_idx else um[m] for m in range(nu)])
            dxc = _col(controller.deriv(xc, sig, pc, dt)) if nxc else ca.SX(0, 1)
        else:
            u = um
            dxc = ca.SX.zeros(nxc)  # a controller in Manual holds its state
        # The actuator saturates whatever drives it (the bias in Manual, the controller in
        # Auto): the MV recorded and applied is the one the device can give.
        u = ca.vertcat(*[_saturate(u[m], v.limits) for m, v in enumerate(plant.inputs)]) \
            if any(v.limits for v in plant.inputs) else u
        uplant = u
        if delayed:
            # The controller's output is what is recorded as the MV; the plant sees it theta later.
            uplant = ud
        dx = _col(plant.f(ti, x, uplant, d, pp))
        return ca.vertcat(dx, dxc), u, y

    def rhs(i: int, zi: ca.SX) -> ca.SX:
        return stage_signals(i, zi)[0]

    z_next, _ = explicit_rk_step(table, rhs, z, dt)
    _, u0, y0 = stage_signals(0, z)
    # Common subexpressions (the control law appears in every RK stage's output and derivative)
    # are shared once: about a fifth fewer instructions per step.
    outs = [z_next, ca.vertcat(u0, y0)]
    if hasattr(ca, "cse"):
        outs = ca.cse(outs)
    step = ca.Function("step", [z, t, S, p, bias], outs)
    derived = None
    if lay.ng:
        # Traced once, at a step's start, from what the chunk records there (the MVs applied,
        # the first stage's disturbances and delayed MVs): never inside the RK stages.
        xs, us, s0 = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("S0", W)
        d0 = s0[ncv + nu : ncv + nu + nd]
        u_in = s0[ncv + nu + nd : W] if delayed else us
        g = _col(plant.derive(t, xs, u_in, d0, pp))
        derived = ca.Function("derived", [t, xs, us, s0, p], [g])
    npp, npc = len(pp), len(pc)

    def chunk(z0: np.ndarray, pv: np.ndarray, seconds: float) -> np.ndarray:
        return np.asarray(controller.chunk_values(z0[:nx], z0[nx:], pv[npp : npp + npc],
                                                  seconds), dtype=float)

    if nq:
        # Once here (in the worker that compiles): whatever the controller builds for its
        # chunk values is then not built by the first chunk, on the event loop.
        chunk(np.concatenate([np.asarray(plant.x0(), dtype=float), np.zeros(nxc)]),
              np.concatenate([plant.param_vector(), controller.param_vector()]), dt)
    return StepProgram(lay, step, dt, tuple(table.c), derived, chunk if nq else None)
