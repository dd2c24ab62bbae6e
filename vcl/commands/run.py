"""``vcl run``: the lab's simulation without the browser, written as the page's Export would.

Example::

    vcl run --plant dc_motor --controller pid --mode auto --pv omega --set Kc=2 \\
        --set tau_i=0.5 --setpoint 'step:value=1,at=0.5' --duration 10 --out run.csv
"""

from __future__ import annotations

import argparse
import difflib
import math
import sys
from pathlib import Path

from ..engine import Diverged, EngineSettings, Simulation
from ..registry import Registry
from ..signals import KINDS, Signal, parse_signal
from ..solvers import SOLVERS
from ._common import (
    CommandError,
    add_configuration_options,
    add_plugins_option,
    registry_from_args,
    write_out,
)

__all__ = ["add_parser", "run", "build_simulation", "SIGNAL_HELP"]

SIGNAL_HELP = (
    "Signals are KIND:KEY=VALUE,... with KIND one of " + ", ".join(KINDS) + " and keys amplitude "
    "(or value, slope), offset, period (or frequency in Hz), duty (0..1) and start (or at, in s); "
    "a bare number is a constant. Examples: 'step:value=1,at=0.5', "
    "'sine:amplitude=0.5,frequency=0.2,offset=1', 'square:amplitude=1,period=4,duty=0.25'. "
    "Prefix NAME@ to choose the variable when there are several: 'T@ramp:slope=0.1'."
)

_TRUE = {"true": 1.0, "on": 1.0, "yes": 1.0, "false": 0.0, "off": 0.0, "no": 0.0}


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "run",
        help="run a simulation headless and write the CSV the page's Export gives",
        description="Run one simulation of the lab without the browser and write the same CSV "
        "(or ASCII table) as the page's Export button.",
        epilog=SIGNAL_HELP,
    )
    add_configuration_options(
        p, mode_help="Manual (open loop) or Auto (closed loop); default manual",
        bias_help="controller bias = the manual output (default: the plant's u0, 0 for "
        "most plants; the CSTR starts at Tc = 300 K, F = 0.1 m³/min)")
    p.add_argument("--setpoint", action="append", default=[], metavar="[PV@]SIGNAL",
                   help="set-point signal (used in Auto)")
    p.add_argument("--mv", action="append", default=[], metavar="[MV@]SIGNAL",
                   help="signal added to the bias as the manipulated variable (used in Manual)")
    p.add_argument("--disturbance", action="append", default=[], metavar="[D@]SIGNAL",
                   help="disturbance signal")
    p.add_argument("--duration", type=float, default=10.0, help="simulated seconds (default 10)")
    p.add_argument("--record-every", type=int, default=EngineSettings.record_every,
                   metavar="N", help="record one sample every N steps "
                   f"(default {EngineSettings.record_every})")
    p.add_argument("--solver", choices=sorted(SOLVERS), default="rk4",
                   help="Runge-Kutta table (default rk4)")
    p.add_argument("--format", choices=("csv", "ascii"), default="csv",
                   help="csv (default) or ascii columns")
    p.add_argument("--out", "-o", type=Path, default=None,
                   help="output file (default: standard output)")
    add_plugins_option(p)


def _number(text: str, what: str) -> float:
    low = text.strip().lower()
    if low in _TRUE:
        return _TRUE[low]
    try:
        v = float(low)
    except ValueError:
        raise CommandError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise CommandError(f"{what}: must be a finite number")
    return v


def _split_target(item: str, sep: str, known: list[str], what: str, flag: str) -> tuple[str, str]:
    """``NAME<sep>rest`` -> (NAME, rest); without a prefix, the only ``known`` name."""
    head, found, rest = item.partition(sep)
    if found and head.strip() in known:
        return head.strip(), rest
    if found:
        raise CommandError(f"{flag} {item!r}: unknown {what} {head!r}{_hint(head, known)}")
    if len(known) == 1:
        return known[0], item
    raise CommandError(f"{flag} {item!r}: say which {what} ({', '.join(known)}) "
                       f"as NAME{sep}...")


def _hint(name: str, known: list[str]) -> str:
    close = difflib.get_close_matches(name, known, n=1)
    return f" (known: {', '.join(known) or 'none'}); did you mean {close[0]!r}?" if close else \
        f" (known: {', '.join(known) or 'none'})"


def _signal(text: str, flag: str) -> Signal:
    try:
        return parse_signal(text)
    except ValueError as exc:
        raise CommandError(f"{flag} {text!r}: {exc}") from None


def _split_sets(sets: list[str], plant_names: list[str], ctrl_names: list[str]
                ) -> tuple[dict[str, float], dict[str, float]]:
    plant: dict[str, float] = {}
    ctrl: dict[str, float] = {}
    for item in sets:
        name, eq, value = item.partition("=")
        name = name.strip()
        if not eq or not name:
            raise CommandError(f"--set {item!r}: expected NAME=VALUE")
        where, _, bare = name.rpartition(".")
        if where in ("plant", "controller"):
            table, names = (plant, plant_names) if where == "plant" else (ctrl, ctrl_names)
            if bare not in names:
                raise CommandError(f"--set {item!r}: unknown {where} parameter "
                                   f"{bare!r}{_hint(bare, names)}")
            table[bare] = _number(value, f"--set {name}")
            continue
        in_p, in_c = name in plant_names, name in ctrl_names
        if in_p and in_c:
            raise CommandError(f"--set {item!r}: both the plant and the controller have "
                               f"{name!r}; write plant.{name}= or controller.{name}=")
        if not (in_p or in_c):
            raise CommandError(f"--set {item!r}: unknown parameter {name!r}"
                               f"{_hint(name, plant_names + ctrl_names)}")
        (plant if in_p else ctrl)[name] = _number(value, f"--set {name}")
    return plant, ctrl


def build_simulation(args: argparse.Namespace, reg: Registry) -> Simulation:
    """The configured `Simulation` for the parsed ``vcl run`` options (raises `CommandError`)."""
    if not (args.dt > 0 and math.isfinite(args.dt)):
        raise CommandError(f"--dt {args.dt:g}: must be a positive number of seconds")
    if not (args.duration >= 0 and math.isfinite(args.duration)):
        raise CommandError(f"--duration {args.duration:g}: must be >= 0 seconds")
    if args.record_every < 1:
        raise CommandError("--record-every: must be at least 1")
    plant_cls = reg.plant(args.plant)
    ctrl_cls = reg.controller(args.controller)
    plant_p, ctrl_p = _split_sets(args.sets, [p.name for p in plant_cls.parameters],
                                  [p.name for p in ctrl_cls.parameters])
    from ..engine import ConfigError
    from ..model import ParameterError

    try:
        plant = plant_cls(plant_p)
    except ParameterError as exc:
        raise ConfigError(f"plant.{exc.name}", exc.message) from None
    try:
        ctrl = ctrl_cls(ctrl_p)
    except ParameterError as exc:
        raise ConfigError(f"controller.{exc.name}", exc.message) from None
    settings = EngineSettings(dt=args.dt, record_every=args.record_every, solver=args.solver)
    sim = Simulation(plant, ctrl, settings)

    mvs = [v.name for v in plant.inputs]
    if args.pv:
        loops = dict(sim.loops)
        for item in args.pv:
            mv, pv = _split_target(item, "=", mvs, "manipulated variable", "--pv")
            loops[mv] = pv.strip()
        sim.set_pairing(tuple(loops.items()))
    pvs = [pv for _, pv in sim.loops]
    for item in args.bias:
        mv, value = _split_target(item, "=", mvs, "manipulated variable", "--bias")
        sim.set_bias(mv, _number(value, "--bias"))
    groups = (
        ("--setpoint", "setpoint", args.setpoint, pvs, "process variable"),
        ("--mv", "mv", args.mv, mvs, "manipulated variable"),
        ("--disturbance", "disturbance", args.disturbance,
         [v.name for v in plant.disturbances], "disturbance"),
    )
    for flag, prefix, items, known, what in groups:
        for item in items:
            if not known:
                raise CommandError(f"{flag}: {plant.name} has no {what}")
            name, text = _split_target(item, "@", known, what, flag)
            sim.set_signal(f"{prefix}:{name}", _signal(text, flag))
    # The loop closes at t = 0 bumplessly from the bias, as pressing Auto before Run would.
    sim.set_mode(args.mode)
    return sim


def _export(sim: Simulation, fmt: str) -> str:
    from .. import export

    return export.to_ascii(sim) if fmt == "ascii" else export.to_csv(sim)


def run(args: argparse.Namespace) -> int:
    sim = build_simulation(args, registry_from_args(args))
    n = round(args.duration / args.dt)
    status = 0
    try:
        sim.advance(n + 1)  # +1 so that the record includes t = duration
    except Diverged as exc:
        # Keep what was recorded: write it, then say why the run stopped.
        print(f"vcl run: {exc}", file=sys.stderr)
        status = 1
    write_out(_export(sim, args.format), args.out)
    return status
