"""A run file replayed in a lab (issue 10): only a run that lab could have made, by hand.

The free lab plays any run file back. A lab's page plays back only a run file saved in that
lab, and only when the run is one a student of the lab could have made through the page:
`check_run` builds the lab's start for the run's per-student draws (each within its rule's
range) and requires the run to start exactly so (the modules, their parameters, the settings
and the lab's own set-up: its signals, tracking and mode), then goes through every later
change with the lab's `Rules`, as the server's handlers do when a student makes it. So a
crafted run file cannot show, or hand in, what the lab's locks forbid; the session layer
then plays it back read-only (`vcl.sessions.session.Session.start_replay`).
"""

from __future__ import annotations

from typing import Any

from ..recording import (
    BiasEvent,
    ClearEvent,
    ControllerEvent,
    ControllerParamsEvent,
    ModeEvent,
    OverrunEvent,
    PairingEvent,
    PlantEvent,
    PlantParamsEvent,
    RunFile,
    RunFileError,
    SignalEvent,
    SpeedEvent,
    Start,
    StructureEvent,
    TrackingEvent,
    apply_event,
    run_file,
)
from ..registry import Registry
from .lab import Lab, LabLocked, is_free

__all__ = ["check_run", "NotThisLab"]


class NotThisLab(RunFileError):
    """A run file this lab does not replay: another lab's, or one its locks forbid."""


def _where(run: RunFile) -> str:
    if run.lab is None or run.lab.name == "free":
        return "the free lab (vcl serve)"
    return f"the lab {run.lab.title or run.lab.name!r}"


def check_run(lab: Lab, run: RunFile, registry: Registry, default_plant: str = "dc_motor",
              default_controller: str = "pid") -> None:
    """Raise `NotThisLab` unless ``run`` is a run of ``lab`` a student could have made.

    ``default_plant`` and ``default_controller``: the server's, for a lab naming none.
    """
    if is_free(lab):
        return
    ref = run.lab
    if ref is None or ref.name != lab.name:
        raise NotThisLab(f"this run file was saved in {_where(run)}: this lab plays back only "
                         "its own runs (replay it there, or with vcl replay)")
    if lab.sha256 and ref.sha256 and ref.sha256 != lab.sha256:
        raise NotThisLab("this run file was saved from another version of this lab (its file "
                         "has changed since): vcl replay plays it back")
    wanted = lab.draws("")  # the items drawn per student; their values are the run's
    if set(ref.draws) != set(wanted):
        raise NotThisLab(f"the run file's per-student draws ({', '.join(sorted(ref.draws))}) "
                         f"are not this lab's ({', '.join(sorted(wanted)) or 'none'})")
    for item, value in ref.draws.items():
        target, name = item.split(".", 1)
        rule = (lab.file.plant if target == "plant" else lab.file.controller).params[name]
        lo, hi = rule.min, rule.max
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise NotThisLab(f"the run file's draw {item} = {value:g} lies outside this lab's "
                             f"range [{lo:g}, {hi:g}]")
    sim, _ = lab.build(registry, "", default_plant, default_controller, draws=ref.draws)
    if Start(**sim.start) != run.start:
        raise NotThisLab("the run file does not start as this lab starts (its modules, "
                         "parameters or settings differ)")
    setup = run_file(sim).events
    if [e.model_dump() for e in run.events[:len(setup)]] != [e.model_dump() for e in setup]:
        raise NotThisLab("the run file does not start as this lab starts (the lab's signals, "
                         "tracking or mode differ)")
    for i, ev in enumerate(run.events[len(setup):], len(setup)):
        try:
            _allowed(lab, sim, ev)
        except LabLocked as exc:
            raise NotThisLab(f"events[{i}] ({ev.kind} at t = {ev.t:.6g} s) changes {exc.what}, "
                             "which this lab locks: the run was not made in this lab's "
                             "page") from None
        except ValueError as exc:  # ConfigError too: outside a bounded range
            raise NotThisLab(f"events[{i}] ({ev.kind} at t = {ev.t:.6g} s): {exc}: the run "
                             "was not made in this lab's page") from None
        apply_event(sim, ev, registry)


def _allowed(lab: Lab, sim: Any, ev: Any) -> None:
    """What the handlers check before making ``ev`` (`vcl.sessions.handlers`)."""
    rules = lab.rules
    match ev:
        case ModeEvent():
            rules.check_mode(ev.mode)
        case TrackingEvent():
            rules.check_tracking(ev.on)
        case PlantParamsEvent():
            rules.check_params("plant", sim.plant, ev.values)
        case ControllerParamsEvent():
            rules.check_params("controller", sim.controller, ev.values)
        case PlantEvent() | ControllerEvent():
            rules.check_swap(ev.kind, ev.name)
            if ev.params is not None:
                raise ValueError(f"a {ev.kind} swap with parameters is not one the page makes")
        case PairingEvent():
            rules.check_pairing()
        case StructureEvent():
            rules.check_pairing("the control structure")
        case SignalEvent():
            rules.check_signal(ev.target)
        case SpeedEvent():
            rules.check_speed(ev.factor)
        case BiasEvent() | ClearEvent() | OverrunEvent():
            pass
        case _:  # a state set by hand: no page control makes one
            raise ValueError(f"a {ev.kind} change is not one the page makes")
