"""A lab resolved against the registry: what a session starts with and what the server enforces.

One definition serves both sides: `Rules` refuses what the lab holds (set by hand or from the
page alike), and `Rules.describe` is what the page disables, so page and server cannot disagree.
The bare ``vcl serve`` is `free_lab`; the old ``--lock`` options are `lab_from_locks`.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..engine import ConfigError, Simulation
from ..model import ParameterError
from ..registry import Registry, UnknownModule
from ..signals import Signal
from .load import LabError, LabProblem, key_of, locate
from .model import LabFile, ModeItem, ModuleSection, PairingItem, ParamRule

if TYPE_CHECKING:
    from ..settings import Locks

__all__ = ["Lab", "Rules", "Limit", "LabLocked", "free_lab", "lab_from_locks", "resolve",
           "export_lines", "FREE"]

#: The address name of the free lab (and of a ``--lock`` lab): served at ``/``.
FREE = "free"


class LabLocked(Exception):
    """A change the lab holds; the session layer reports it as locked by the instructor."""

    def __init__(self, field: str, what: str) -> None:
        self.field = field
        self.what = what
        super().__init__(f"{what} is locked by the instructor")


@dataclass(frozen=True)
class Limit:
    """How the lab holds one parameter of the module in use."""

    locked: bool
    min: float = -math.inf
    max: float = math.inf


def _fmt(v: float) -> str:
    return f"{v:.6g}"


class Rules:
    """What a lab lets students change; every check raises `LabLocked` or `ConfigError`."""

    def __init__(self, f: LabFile) -> None:
        self.file = f
        self.plant_lock = f.plant.name if f.plant.locked else None
        self.controller_lock = f.controller.name if f.controller.locked else None
        self.mode_lock = f.mode.value if f.mode.locked else None
        self.tracking_lock = f.tracking.value if f.tracking.locked else None
        self.pairing_locked = f.pairing.locked
        self.speed_lock = f.speed.value if f.speed.locked else None
        self.signal_locks = frozenset(t for t, s in f.signals.items() if s.locked)
        self.hidden_tabs = frozenset(f.hide.tabs)

    def _section(self, target: str) -> ModuleSection:
        return self.file.plant if target == "plant" else self.file.controller

    def limit(self, target: str, module: str, name: str) -> Limit | None:
        """The lab's hold on parameter ``name`` of ``module`` (None: free in its own range)."""
        sec = self._section(target)
        own = sec.name is None or sec.name == module
        rule = sec.params.get(name) if own else None
        if rule is not None and (rule.locked or rule.bounded):
            return Limit(rule.locked,
                         -math.inf if rule.min is None else rule.min,
                         math.inf if rule.max is None else rule.max)
        if sec.lock_params:
            return Limit(True)
        return None

    # -- checks of inbound changes ---------------------------------------------------------
    def check_params(self, target: str, module: Any, values: dict[str, float]) -> None:
        """Refuse a locked parameter, or a value outside the lab's range (a value given
        again unchanged is no change)."""
        declared = {p.name: p for p in module.parameters}
        for name, value in values.items():
            lim = self.limit(target, module.name, name)
            if lim is None or value == module.params.get(name):
                continue
            label = declared[name].label if name in declared else name
            if lim.locked:
                raise LabLocked(f"{target}.{name}", f"the {target} parameter {label} ({name})")
            if not lim.min <= value <= lim.max:
                raise ConfigError(f"{target}.{name}", f"{_fmt(value)} is outside this lab's "
                                  f"range [{_fmt(lim.min)}, {_fmt(lim.max)}] for {label}")

    def check_swap(self, kind: str, name: str) -> None:
        lock = self.plant_lock if kind == "plant" else self.controller_lock
        if lock is not None and name != lock:
            raise LabLocked("name", f"the {kind} ({lock})")

    def check_mode(self, mode: str) -> None:
        if self.mode_lock is not None and mode != self.mode_lock:
            raise LabLocked("mode", f"the mode ({self.mode_lock})")

    def check_tracking(self, on: bool) -> None:
        if self.tracking_lock is not None and on != self.tracking_lock:
            state = "on" if self.tracking_lock else "off"
            raise LabLocked("on", f"set point tracking in Manual ({state})")

    def check_pairing(self, what: str = "the pairing") -> None:
        if self.pairing_locked:
            raise LabLocked("pairing", what)

    def check_speed(self, factor: float) -> None:
        if self.speed_lock is not None and factor != self.speed_lock:
            raise LabLocked("factor", f"the speed ({_fmt(self.speed_lock)}x)")

    def check_signal(self, target: str) -> None:
        if target in self.signal_locks:
            raise LabLocked("target", f"the signal {target}")

    def actions_locked(self, controller: Any) -> bool:
        """Every parameter of the controller locked: no action could change anything."""
        params = list(controller.parameters)
        return bool(params) and all(
            (lim := self.limit("controller", controller.name, p.name)) is not None
            and lim.locked for p in params)

    def check_action(self, controller: Any) -> None:
        if self.actions_locked(controller):
            raise LabLocked("name", "changing the controller parameters")

    # -- what the page shows -----------------------------------------------------------------
    def describe(self, sim: Simulation) -> dict[str, Any]:
        """The state's ``locks``: exactly what `check_*` refuse for the present modules."""
        out: dict[str, Any] = {}
        if self.plant_lock:
            out["plant"] = self.plant_lock
        if self.controller_lock:
            out["controller"] = self.controller_lock
        if self.mode_lock:
            out["mode"] = self.mode_lock
        if self.tracking_lock is not None:
            out["tracking"] = self.tracking_lock
        if self.pairing_locked:
            out["pairing"] = True
        if self.speed_lock is not None:
            out["speed"] = self.speed_lock
        if self.signal_locks:
            out["signals"] = sorted(self.signal_locks)
        params: dict[str, dict[str, Any]] = {}
        for target, module in (("plant", sim.plant), ("controller", sim.controller)):
            for p in module.parameters:
                lim = self.limit(target, module.name, p.name)
                if lim is None:
                    continue
                params[f"{target}.{p.name}"] = ({"locked": True} if lim.locked else {
                    "min": max(lim.min, p.min), "max": min(lim.max, p.max)})
        if params:
            out["params"] = params
        if self.actions_locked(sim.controller):
            out["actions"] = True
        return out

    def narrow(self, info: dict[str, Any], target: str) -> dict[str, Any]:
        """A module's declaration with the lab's narrower ranges (the page's boxes and sliders
        then offer only what the server accepts)."""
        sec_params = []
        for p in info.get("parameters", []):
            lim = self.limit(target, str(info.get("name")), p["name"])
            if lim is not None and not lim.locked:
                p = {**p, "min": max(lim.min, p["min"]), "max": min(lim.max, p["max"])}
            sec_params.append(p)
        return {**info, "parameters": sec_params}


def _seed(lab: str, key: str, item: str) -> int:
    digest = hashlib.sha256(f"{lab}\0{key}\0{item}".encode()).digest()
    return int.from_bytes(digest[:8], "little")


def _draw(rule: ParamRule, rng: np.random.Generator) -> float:
    lo = -math.inf if rule.min is None else rule.min
    hi = math.inf if rule.max is None else rule.max
    if rule.random == "uniform":
        v = rng.uniform(lo, hi)
    elif rule.random == "loguniform":
        v = math.exp(rng.uniform(math.log(lo), math.log(hi)))
    else:  # normal, clipped into min..max
        v = float(np.clip(rng.normal(rule.mean, rule.sd), lo, hi))
    # Four significant digits: a value a student can read and type back.
    return float(np.clip(float(f"{v:.4g}"), lo, hi))


@dataclass(frozen=True)
class Lab:
    """A lab ready to serve.

    Attributes
    ----------
    name
        Its address (``/lab/NAME/``; the file's stem), `FREE` for the free lab.
    file
        The validated lab file.
    sha256
        Hash of the file's bytes ("" for a lab made from options): the export carries it.
    source
        Where it was read from ("" for a lab made from options).
    """

    name: str
    file: LabFile
    sha256: str = ""
    source: str = ""
    html: str = ""  # the experiment text as HTML
    rules: Rules = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "rules", Rules(self.file))

    @property
    def title(self) -> str:
        return self.file.title

    def draws(self, key: str) -> dict[str, float]:
        """The per-student parameters (``"plant.K": value``) for ``key`` (a session id or a
        student's name): the same key always gives the same values."""
        out = {}
        for target, sec in (("plant", self.file.plant), ("controller", self.file.controller)):
            for name, rule in sorted(sec.params.items()):
                if rule.random is not None:
                    item = f"{target}.{name}"
                    out[item] = _draw(rule, np.random.default_rng(_seed(self.name, key, item)))
        return out

    def seed_key(self, session: str, student: str | None) -> tuple[str, str]:
        """(key, what it is) of the draws: the student's name when the lab says so and one
        was given, else the session."""
        if self.file.seed == "name" and student:
            return f"name:{student.strip().casefold()}", "the student's name"
        return f"session:{session}", "the session"

    def build(self, registry: Registry, key: str, default_plant: str = "dc_motor",
              default_controller: str = "pid", draws: dict[str, float] | None = None
              ) -> tuple[Simulation, dict[str, float]]:
        """A new simulation as the lab starts it, and the per-student draws it holds
        (``draws``: these instead of the ones ``key`` gives, a run file's).

        Raises
        ------
        UnknownModule, ConfigError
            The lab names what the registry does not have (`resolve` reports it by line).
        """
        f = self.file
        draws = self.draws(key) if draws is None else dict(draws)

        def pick(table: dict, wanted: str | None, fallback: str, kind: str) -> Any:
            name = wanted or (fallback if fallback in table else next(iter(table), None))
            if name is None:
                raise ConfigError(kind, f"no {kind} is registered on this server")
            return registry.plant(name) if kind == "plant" else registry.controller(name)

        plant_cls = pick(registry.plants, f.plant.name, default_plant, "plant")
        ctrl_cls = pick(registry.controllers, f.controller.name, default_controller,
                        "controller")

        def values(target: str, sec: ModuleSection) -> dict[str, float]:
            v = {n: r.value for n, r in sec.params.items() if r.value is not None}
            v.update({k.split(".", 1)[1]: x for k, x in draws.items()
                      if k.startswith(target + ".")})
            return v

        try:
            plant = plant_cls(values("plant", f.plant))
        except ParameterError as exc:
            raise ConfigError(f"plant.{exc.name}", exc.message) from None
        try:
            ctrl = ctrl_cls(values("controller", f.controller))
        except ParameterError as exc:
            raise ConfigError(f"controller.{exc.name}", exc.message) from None
        sim = Simulation(plant, ctrl)
        if f.pairing.value:
            sim.set_pairing(tuple(f.pairing.value))
        for target, item in f.signals.items():
            sim.set_signal(target, Signal(**item.model_dump(exclude={"locked"})))
        sim.set_setpoint_tracking(f.tracking.value)
        if f.mode.value == "auto":
            sim.set_mode("auto")
        sim.events.clear()  # the lab's start is the configuration, not changes during the run
        return sim, draws

    def summary(self, student: str | None = None) -> dict[str, Any]:
        """What the page needs to know of its lab (the welcome's ``lab``)."""
        h = self.file.hide
        return {"name": self.name, "title": self.title, "summary": self.file.summary,
                "experiment_html": self.html, "student": student,
                "hide": {"tabs": list(h.tabs), "panels": list(h.panels),
                         "plots": list(h.plots), "analysis": list(h.analysis)},
                "checks": [c.model_dump() for c in self.file.checks],
                # The free lab: a run file may be replayed (vcl.web.api.replay) and the page
                # asks for the name (a lab's start page asks for it).
                "free": is_free(self)}


def free_lab() -> Lab:
    """The bare ``vcl serve``: everything free, the server's default modules."""
    return Lab(FREE, LabFile(title="Free lab"))


def lab_from_locks(locks: Locks) -> Lab:
    """The old ``--lock`` options (and ``VCL_LOCKS__*``) as the lab they stand for."""
    f = LabFile(
        title="Locked lab",
        plant=ModuleSection(name=locks.plant, locked=locks.plant is not None,
                            lock_params=locks.plant_params),
        controller=ModuleSection(name=locks.controller, locked=locks.controller is not None,
                                 lock_params=locks.controller_params),
        mode=ModeItem(value=locks.mode or "manual", locked=locks.mode is not None),
        pairing=PairingItem(locked=locks.pairing),
    )
    return Lab(FREE, f)


def _loc_of(field_name: str) -> tuple[str, ...]:
    """The lab key an engine error's field stands for ("plant.K" -> plant.params.K)."""
    head, _, rest = field_name.partition(".")
    if head in ("plant", "controller") and rest:
        return (head, "params", rest)
    if head in ("plant", "controller"):
        return (head, "name")
    if head in ("pairing", "mvs", "cvs"):
        return ("pairing",)
    if head == "target":
        return ("signals",)
    return (head,)


def resolve(name: str, f: LabFile, registry: Registry, text: str = "", source: str = "",
            sha256: str = "", html: str = "") -> Lab:
    """Check a lab file against the registry by building it; `LabError` names each problem.

    Module and parameter names, ranges within the module's own, the pairing, the signals, the
    hidden traces and the checks' loops are all checked here, so a lab that loads is one a
    session can start.
    """
    lab = Lab(name, f, sha256=sha256, source=source, html=html)
    problems: list[LabProblem] = []

    def problem(loc: tuple[str | int, ...], message: str) -> None:
        key = key_of(loc)
        problems.append(LabProblem(source or name, locate(text, loc), key, message))

    for target, sec, table in (("plant", f.plant, registry.plants),
                               ("controller", f.controller, registry.controllers)):
        if sec.name is not None and sec.name not in table:
            problem((target, "name"), str(UnknownModule(target, sec.name, table)))
            continue
        if sec.name is None:
            if sec.params:
                problem((target, "params"), f"parameters need the {target}'s name")
            continue
        module = table[sec.name]
        declared = {p.name: p for p in module.parameters}
        for pname, rule in sec.params.items():
            p = declared.get(pname)
            if p is None:
                # A controller's parameters may follow its build (an LQR's weight per CV):
                # the trial build below judges those.
                if target == "plant":
                    problem((target, "params", pname), f"the plant {sec.name} has no parameter "
                            f"{pname!r} (its parameters: {', '.join(declared)})")
                continue
            for key in ("min", "max", "value", "mean"):
                v = getattr(rule, key)
                if v is not None and not p.min <= v <= p.max:
                    problem((target, "params", pname, key), f"{_fmt(v)} is outside the "
                            f"{target}'s own range [{_fmt(p.min)}, {_fmt(p.max)}] for {p.label}")
    if problems:
        raise LabError(problems)
    try:
        sim, _ = lab.build(registry, "check")
    except (ConfigError, UnknownModule) as exc:
        field_name = getattr(exc, "field", "controller.name")
        problem(_loc_of(field_name), getattr(exc, "message", str(exc)))
        raise LabError(problems) from None
    known = set(sim.columns())
    for group in (sim.plant.states, sim.plant.inputs, sim.plant.outputs,
                  sim.plant.disturbances, sim.plant.derived):
        known.update(v.name for v in group)
    if sim.mode == "manual":
        auto = sim.snapshot()
        auto.set_mode("auto")
        known.update(auto.columns())
    for i, plot in enumerate(f.hide.plots):
        if plot not in known:
            problem(("hide", "plots", i), f"no trace {plot!r} (traces: "
                    f"{', '.join(sorted(known - {'t'}))})")
    cvs = list(sim.structure.cvs)
    for i, check in enumerate(f.checks):
        if check.pv is not None and check.pv not in cvs:
            problem(("checks", i, "pv"), f"{check.pv!r} is not the PV of a loop "
                    f"(loops: {', '.join(cvs)})")
    if problems:
        raise LabError(problems)
    return lab


def is_free(lab: Lab) -> bool:
    """Whether ``lab`` is the free lab of a bare ``vcl serve`` (no file, no locks)."""
    return lab.name == FREE and not lab.sha256 and lab.title == "Free lab"


def export_lines(lab: Lab, student: str | None, draws: dict[str, float],
                 seed_from: str) -> list[str]:
    """What an export says of its lab: name, title, file hash, student, per-student draws."""
    if is_free(lab):
        return [f"student: {student}"] if student else []
    lines = [f"lab: {lab.name} ({lab.title})"]
    if lab.sha256:
        lines.append(f"lab file sha256: {lab.sha256}")
    if student:
        lines.append(f"student: {student}")
    for item, value in draws.items():
        target, _, name = item.partition(".")
        rule = (lab.file.plant if target == "plant" else lab.file.controller).params[name]
        how = (f"normal (mean {_fmt(rule.mean or 0)}, sd {_fmt(rule.sd or 0)})"
               if rule.random == "normal" else f"{rule.random}")
        bounds = (f" in [{_fmt(rule.min)}, {_fmt(rule.max)}]"
                  if rule.min is not None and rule.max is not None else "")
        lines.append(f"lab draw: {item} = {value:.10g} ({how}{bounds}, drawn from {seed_from})")
    return lines
