"""The contract every plant and controller module must keep (after Gymnasium's ``check_env``).

`check_plant` and `check_controller` run when a module is registered and in one parametrised
test over every registered module, so an instructor's new plant is checked like the built-ins.
"""

from __future__ import annotations

import math
import re

import casadi as ca
import numpy as np

from .controller import Controller, ControlStructure, Signals
from .model import Parameter, Variable
from .plant import Plant

__all__ = ["ContractError", "check_plant", "check_controller"]

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_COLOR = re.compile(r"^#[0-9a-fA-F]{6}$")


class ContractError(ValueError):
    """A module breaks the contract; the message says which rule."""


def _require(cond: bool, message: str) -> None:
    if not cond:
        raise ContractError(message)


def _check_parameters(params: tuple[Parameter, ...]) -> None:
    names = [p.name for p in params]
    _require(len(set(names)) == len(names), f"duplicate parameter names in {names}")
    for p in params:
        _require(isinstance(p, Parameter), f"{p!r} is not a vcl.Parameter")
        _require(bool(_NAME.match(p.name)), f"parameter name {p.name!r} is not an identifier")
        _require(p.min <= p.default <= p.max, f"parameter {p.name}: default outside [min, max]")
        _require(bool(p.label), f"parameter {p.name}: empty label")
        if p.choices:
            _require(p.kind == "int" and len(p.choices) == round(p.max - p.min) + 1,
                     f"parameter {p.name}: choices name each whole value from min to max")
        for other, _values in p.shown_when:
            _require(other in names, f"parameter {p.name}: shown_when names unknown {other!r}")
        if p.cell:
            _require(len(p.cell) == 3 and all(isinstance(c, str) and c for c in p.cell),
                     f"parameter {p.name}: cell is (table, row, column), three texts")
            # The page names a cell by its column and row headers: the label must say the same.
            _require(p.label == f"{p.cell[2]} {p.cell[1]}", f"parameter {p.name}: the label of "
                     f"a cell must be 'column row' ({p.cell[2]} {p.cell[1]!s}), not {p.label!r}")
    cells = [p.cell for p in params if p.cell]
    _require(len(set(cells)) == len(cells), "two parameters share a table cell")


def _check_common(cls: type) -> None:
    _require(bool(getattr(cls, "name", "")) and bool(_NAME.match(cls.name)),
             "name must be a non-empty identifier")
    _require(bool(getattr(cls, "title", "")), "title must not be empty")
    _require(bool(getattr(cls, "doc", "").strip()), "doc (Markdown) must not be empty")
    _check_parameters(cls.parameters)


def check_plant(cls: type[Plant]) -> None:
    """Raise `ContractError` unless ``cls`` is a usable plant."""
    _check_common(cls)
    plant = cls()
    groups = {"states": plant.states, "inputs": plant.inputs, "outputs": plant.outputs,
              "disturbances": plant.disturbances, "derived": plant.derived}
    roles = {"states": "state", "inputs": "mv", "outputs": "pv", "disturbances": "disturbance",
             "derived": "derived"}
    for group, variables in groups.items():
        names = [v.name for v in variables]
        _require(len(set(names)) == len(names), f"duplicate names in {group}: {names}")
        for v in variables:
            _require(isinstance(v, Variable), f"{group}: {v!r} is not a vcl.Variable")
            _require(bool(_NAME.match(v.name)), f"{group}: {v.name!r} is not an identifier")
            _require(bool(_COLOR.match(v.color)), f"{v.name}: colour {v.color!r} is not #rrggbb")
            _require(v.role == roles[group], f"{v.name}: role {v.role!r} in {group}")
            _require(isinstance(v.recorded, bool) and isinstance(v.measured, bool)
                     and isinstance(v.group, str), f"{v.name}: recorded and measured are "
                     "True or False, group a text")
            if v.limits is not None:
                lim = v.limits
                _require(v.role == "mv", f"{v.name}: only a manipulated variable has limits")
                _require(len(lim) == 2 and all(isinstance(b, int | float) and math.isfinite(b)
                                               for b in lim) and lim[0] < lim[1],
                         f"{v.name}: limits must be two finite numbers, low < high")
    _require(len(plant.states) > 0 and len(plant.inputs) > 0 and len(plant.outputs) > 0,
             "a plant needs at least one state, one input and one output")
    _require(any(v.recorded for v in (*plant.states, *plant.outputs, *plant.derived)),
             "nothing of the plant is recorded: mark a state, output or derived output recorded")
    taken = {v.name for v in (*plant.states, *plant.inputs, *plant.outputs, *plant.disturbances)}
    for v in plant.derived:
        _require(v.name not in taken, f"derived output {v.name!r} has the name of a variable")
    reserved = {"t", "r", "e"}
    for v in (*plant.states, *plant.inputs, *plant.outputs, *plant.disturbances,
              *plant.derived):
        _require(v.name not in reserved and not re.match(r"^[re]_", v.name),
                 f"variable name {v.name!r} is reserved for time, set points and errors")
    out_names = {v.name for v in plant.outputs}
    _require(set(plant.pairings) == {v.name for v in plant.inputs},
             "pairings must list every manipulated variable")
    for mv, pvs in plant.pairings.items():
        _require(len(pvs) > 0 and set(pvs) <= out_names, f"pairings[{mv!r}] names unknown outputs")
    pvs = [pv for _, pv in plant.default_pairing()]
    _require(len(set(pvs)) == len(pvs), "the default pairing uses a process variable twice")

    x, u, d = (ca.SX.sym(n, len(g)) for n, g in
               (("x", plant.states), ("u", plant.inputs), ("d", plant.disturbances)))
    t = ca.SX.sym("t")
    p = plant.symbols()
    dx = plant.f(t, x, u, d, p)
    dx = ca.vertcat(*dx) if isinstance(dx, list | tuple) else dx
    y = plant.h(t, x, u, d, p)
    y = ca.vertcat(*y) if isinstance(y, list | tuple) else y
    _require(dx.shape == (len(plant.states), 1), f"f returns {dx.shape[0]} values for "
             f"{len(plant.states)} states")
    _require(y.shape == (len(plant.outputs), 1), f"h returns {y.shape[0]} values for "
             f"{len(plant.outputs)} outputs")
    g = plant.derive(t, x, u, d, p) if plant.derived else ca.SX(0, 1)
    g = ca.vertcat(*g) if isinstance(g, list | tuple) else g
    _require(g.shape[0] == len(plant.derived), f"derive returns {g.shape[0]} values for "
             f"{len(plant.derived)} derived outputs")
    fn = ca.Function("fh", [t, x, u, d, *p.values()], [dx, y, g])
    x0 = np.asarray(plant.x0(), dtype=float)
    _require(x0.shape == (len(plant.states),), "x0 has the wrong length")
    u0 = np.asarray(plant.u0(), dtype=float)
    _require(u0.shape == (len(plant.inputs),) and bool(np.all(np.isfinite(u0))),
             "u0 must give one finite value per input")
    vals = fn(0.0, x0, u0, np.zeros(len(plant.disturbances)), *plant.param_vector())
    _require(all(np.all(np.isfinite(np.asarray(v))) for v in vals),
             "f, h or derive is not finite at x0, u0 with the default parameters")
    ts = float(plant.sample_time())
    _require(np.isfinite(ts) and ts >= 0, "sample_time must be 0 or positive")
    if ts > 0:
        _require(np.all(np.asarray(vals[0]) == 0), "a discrete plant's f must return zeros "
                 "(it moves only at its samples, by update)")
        xn = np.asarray(plant.update(0.0, x0, u0, np.zeros(len(plant.disturbances)),
                                     plant.params), dtype=float)
        _require(xn.shape == x0.shape and bool(np.all(np.isfinite(xn))),
                 "update must give a finite state of the states' length")
    same = {s.name for s in plant.states} & out_names
    if same:
        ys = np.asarray(vals[1]).ravel()
        for i, o in enumerate(plant.outputs):
            if o.name in same:
                j = [s.name for s in plant.states].index(o.name)
                _require(abs(ys[i] - x0[j]) < 1e-12, f"output {o.name} shares a state's name "
                         "but is not that state")
    _require(float(plant.dead_time(plant.params)) >= 0, "dead_time must be >= 0")
    _require(plant.animation is None or isinstance(plant.animation, str),
             "animation must be JavaScript source text or None")


class _ProbePlant(Plant):
    """``n`` first-order lags (``u_j -> y_j``): the plant a controller is checked against."""

    name, title, doc = "contract_probe", "Contract probe", "n first-order lags."
    parameters = (Parameter("n", "n", "", 1, 1, 64, "Number of lags", live=False, kind="int"),)

    def build(self) -> None:
        n = self.n = int(self.params["n"])
        self.states = tuple(Variable(f"y{j}", f"y{j}", "", "#1f77b4", "state") for j in range(n))
        self.inputs = tuple(Variable(f"u{j}", f"u{j}", "", "#d62728", "mv") for j in range(n))
        self.outputs = self.states
        self.pairings = {f"u{j}": (f"y{j}",) for j in range(n)}

    def f(self, t, x, u, d, p):
        return [u[j] - x[j] for j in range(self.n)]

    def linear_model(self, p):
        import control

        n = self.n
        return control.ss(-np.eye(n), np.eye(n), np.eye(n), np.zeros((n, n)))


def check_controller(cls: type[Controller]) -> None:
    """Raise `ContractError` unless ``cls`` is a usable controller.

    Built for a probe plant of 1 and then 2 loops (a structural change), or for the plants its
    `Controller.contract_plants` names, it is run on canned signals: a continuous law's `output`
    and `deriv` symbolically, a sampled one's `reset` and `step`; either way the first output
    must equal the MVs it takes over from (bumpless).
    """
    _check_common(cls)
    rng = np.random.default_rng(0)
    dt = 1e-3
    plants = list(cls.contract_plants()) or [_ProbePlant({"n": n}) for n in (1, 2)]
    for plant in plants:
        structure = (cls.structure_for(plant)
                     or ControlStructure.from_pairs(plant.default_pairing()))
        n, ncv = len(structure.mvs), len(structure.cvs)
        outs = [v.name for v in plant.outputs]
        cv_idx = [outs.index(c) for c in structure.cvs]
        nd = sum(1 for v in plant.disturbances if v.measured)
        try:
            ctrl = cls(plant=plant, structure=structure)
        except Exception as exc:  # noqa: BLE001 - any failure is the module's, and named
            raise ContractError(f"build for {plant.name} with {n} MV(s) failed: {exc}") from None
        _check_parameters(tuple(ctrl.parameters))
        x_now = None
        if plant.measurable_state:
            x0 = np.asarray(plant.x0(), dtype=float)
            x_now = x0 + 0.1 * rng.normal(size=x0.size)
        canned = Signals(r=rng.normal(size=ncv), y=np.zeros(ncv), bias=np.zeros(n),
                         outputs=rng.normal(size=len(outs)), d=rng.normal(size=nd), x=x_now,
                         u=rng.normal(size=n), preview=None, t=0.0)
        canned.y = canned.outputs[cv_idx]
        if ctrl.sampled:
            ts = ctrl.sample_time(ctrl.params)
            _require(ts > 0, "sample_time must be positive")
            _require(ctrl.preview >= 1, "preview must be at least 1")
            canned.preview = np.tile(canned.r, (ctrl.preview, 1))
            ctrl.reset(canned)
            u = np.asarray(ctrl.step(canned), dtype=float).ravel()
            _require(u.shape == (n,), f"step gives {u.size} values for {n} MVs")
            _require(bool(np.all(np.isfinite(u))), f"step gives a non-finite output {u}")
            _require(np.allclose(u, canned.u, atol=1e-9),
                     f"not bumpless: the first step after reset gives {u}, not {canned.u}")
            continue
        nxc = ctrl.nx
        xc, r, ys, bias, dsym = (ca.SX.sym(k, m) for k, m in
                                 (("xc", nxc), ("r", ncv), ("y", len(outs)), ("b", n),
                                  ("d", nd)))
        xs = ca.SX.sym("x", len(plant.states)) if x_now is not None else None
        p = {q.name: ca.SX.sym(q.name) for q in ctrl.parameters}
        y = ca.vertcat(*[ys[i] for i in cv_idx]) if cv_idx else ca.SX(0, 1)
        sym = Signals(r=r, y=y, bias=bias, outputs=ys, d=dsym, x=xs)
        u = ctrl.output(xc, sym, p, dt)
        u = ca.vertcat(*u) if isinstance(u, list | tuple) else u
        dxc = ctrl.deriv(xc, sym, p, dt)
        dxc = ca.vertcat(*dxc) if isinstance(dxc, list | tuple) else dxc
        _require(u.shape == (n, 1), f"output gives {u.shape[0]} values for {n} MVs")
        _require(dxc.numel() == nxc, f"deriv gives {dxc.numel()} values for {nxc} states")
        extra = [xs] if xs is not None else []
        fn = ca.Function("c", [xc, r, ys, bias, dsym, *extra, *p.values()], [u])
        x0c, b0 = ctrl.initial_state(canned, ctrl.params, dt)
        x0c = np.asarray(x0c, dtype=float)
        _require(x0c.shape == (nxc,), "initial_state returns a state of the wrong length")
        got = np.asarray(fn(x0c, canned.r, canned.outputs, np.asarray(b0, dtype=float),
                            canned.d, *([x_now] if x_now is not None else []),
                            *ctrl.param_vector())).ravel()
        _require(np.allclose(got, canned.u, atol=1e-9),
                 f"not bumpless: after initial_state the output is {got}, not {canned.u}")
