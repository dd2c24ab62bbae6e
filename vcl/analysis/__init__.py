"""Live, contextual analysis of the plant (Manual) or the closed loop (Auto) (seed 2.2.2, 2.3.4).

`analyse` reads a `vcl.engine.Simulation` and returns plain JSON-ready data for the Analysis and
Controller tabs and for ``vcl analyse``. python-control does the mathematics; this package only
decides *what* system is analysed (`loop`), at which operating point (`linearise`), and how the
results are summarised (`summary`) and typeset (`mathml`).

Results are cached by configuration, so calling `analyse` again after a change that does not
affect the analysis (a set point, a run in progress on a linear plant) costs a dictionary look-up.
"""

from __future__ import annotations

import logging
import math
import time
import warnings
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
import scipy.signal

from ..controller import DesignDynamics
from ..model import Variable
from ..protocol import json_safe
from .linearise import OperatingPoint, linearise
from .loop import LoopSystem, build_loop, element, exact_delay_poles, visible_poles
from .mathml import tf_mathml, tf_tex, tf_text, trim
from .summary import (
    bandwidth,
    dominant_time_constant,
    frequency_grid,
    margins,
    pole_table,
    stability,
    step_figures,
    t_final,
)

# scipy warns about round-off-sized leading coefficients whenever python-control converts a
# state space to a transfer function; minreal removes them. The warning carries no information
# for a user and, printed by every analysis of every session, floods the server log.
warnings.filterwarnings("ignore", category=scipy.signal.BadCoefficients)

__all__ = ["analyse", "analyse_controller", "analyse_input", "analysis_input", "AnalysisInput",
           "clear_cache", "BANNER_OPEN", "BANNER_CLOSED"]

log = logging.getLogger("vcl.analysis")


BANNER_OPEN = "Open loop: plant only"
BANNER_CLOSED = "Closed loop: set point to process variable"

#: Multipliers of the present controller for the root locus (1 is the present gain).
_RL_GAINS = np.unique(np.concatenate([[0.0], np.logspace(-2, 2, 81), [1.0]]))

_CACHE: OrderedDict[tuple, dict[str, Any]] = OrderedDict()
_CACHE_SIZE = 128


def clear_cache() -> None:
    """Forget every cached result (benchmarks time the computation, not the look-up)."""
    _CACHE.clear()


def _cached(key: tuple, compute: Any) -> dict[str, Any]:
    hit = _CACHE.get(key)
    if hit is not None:
        _CACHE.move_to_end(key)
        return hit
    value = compute()
    _CACHE[key] = value
    if len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return value


def _cx(values: Any) -> list[dict[str, float]]:
    return [{"re": float(np.real(v)), "im": float(np.imag(v))} for v in np.asarray(values)]


def _minimal_tf(sys: Any) -> control.TransferFunction:
    """Minimal SISO transfer function of a state space or transfer function."""
    # The round-off-sized leading coefficients scipy warns about here (silenced once, at the
    # top of this module: catch_warnings is not thread-safe) are what minreal removes.
    tf = control.ss2tf(sys) if isinstance(sys, control.StateSpace) else sys
    return control.minreal(tf, verbose=False)


def _tf_data(sys: Any, var: str, lhs: str, delay: float = 0.0) -> dict[str, Any]:
    """Coefficients (denominator made monic), MathML, TeX and text of a SISO system."""
    tf = _minimal_tf(sys)
    num = np.atleast_1d(np.squeeze(tf.num[0][0])).astype(float)
    den = np.atleast_1d(np.squeeze(tf.den[0][0])).astype(float)
    num, den = trim(num), trim(den)
    lead = den[0] if den[0] != 0 else 1.0
    num = [v / lead for v in num]
    den = [v / lead for v in den]
    return {
        "num": num,
        "den": den,
        "variable": var,
        "delay": delay,
        "mathml": tf_mathml(num, den, var, lhs, delay),
        "tex": tf_tex(num, den, var, lhs, delay),
        "text": tf_text(num, den, var) + (f" e^(-{delay:.4g} {var})" if delay > 0 else ""),
        "poles": _cx(np.roots(den)) if len(den) > 1 else [],
        "zeros": _cx(np.roots(num)) if len(num) > 1 and any(num) else [],
        "_tf": control.tf(num, den, tf.dt),
    }


def _public(d: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in d.items() if not k.startswith("_")}


# ---------------------------------------------------------------------------- controller tab
def analyse_controller(controller: Any, dt: float) -> dict[str, Any]:
    """The controller's own transfer function, its coefficients and pole-zero map."""
    p = controller.params
    ts = float(controller.sample_time(p)) if controller.sampled else 0.0
    key = ("controller", type(controller), tuple(sorted(p.items())), dt)

    def compute() -> dict[str, Any]:
        C = controller.transfer_function(p, ts or dt)
        out: dict[str, Any] = {"name": controller.name, "title": controller.title,
                               "sampled": controller.sampled, "sample_time": ts or None}
        if C is None:
            out.update(available=False, message=f"{controller.title} has no transfer function "
                       "(it is not a linear time-invariant controller)")
            return out
        var = "z" if C.dt else "s"
        out.update(available=True, discrete=bool(C.dt), tf=_public(_tf_data(C, var, "C")))
        return out

    return _cached(key, compute)


# ---------------------------------------------------------------------------- analysis tab
def _operating_point(sim: Any) -> tuple[control.StateSpace, OperatingPoint]:
    plant = sim.plant
    d = np.array([float(sim.signals[f"disturbance:{v.name}"](sim.t)) for v in plant.disturbances])
    if plant.linear_model(plant.params) is not None:
        u = np.zeros(len(plant.inputs))
    else:
        u = np.asarray(sim.probe()[0], dtype=float)
    return linearise(plant, sim.x, u, d, sim.t)


def _display_index(sim: Any, pv: str | None) -> int:
    pvs = list(sim.structure.cvs)
    if pv is None:
        return 0
    if pv not in pvs:
        raise ValueError(f"{pv!r} is not a process variable of the present pairing "
                         f"(known: {', '.join(pvs)})")
    return pvs.index(pv)


#: A state space as (A, B, C, D, dt): python-control's objects do not pickle.
Matrices = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]


def _matrices(sys: control.StateSpace | None) -> Matrices | None:
    if sys is None:
        return None
    return (*(np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D)),
            float(sys.dt or 0.0))


def _system(m: Matrices | None) -> control.StateSpace | None:
    return None if m is None else control.ss(*m)


@dataclass(frozen=True)
class AnalysisInput:
    """Everything the analysis reads, as plain picklable data (`analysis_input`).

    The analysis of a large plant takes seconds of Python-heavy work that would hold the
    interpreter lock; as data it runs in another process (`vcl.sessions`), where it cannot
    delay any session's frames, and the plugin classes need not be importable there.
    """

    key: tuple
    full: Matrices  # the plant [u; d] -> y at the operating point
    K: Matrices | None  # the controller [r (CVs); y] -> u, if linear
    theta: float
    dt: float  # the controller's sample time (0: continuous)
    mode: str
    mvs: tuple[str, ...]
    cvs: tuple[str, ...]
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    display: int
    point: str  # where the model holds, in words
    controller_title: str
    gain_name: str | None  # the gain the root locus varies (None: a factor on the law)
    gain: float
    #: Linear dynamics the controller's gains place (`Controller.design_dynamics`).
    designs: tuple[DesignDynamics, ...] = ()


def _qualname(obj: Any) -> str:
    cls = type(obj)
    return f"{cls.__module__}.{cls.__qualname__}"


def analysis_input(sim: Any, pv: str | None = None) -> AnalysisInput:
    """What `analyse_input` needs from ``sim``: cheap (a linearisation at most)."""
    display = _display_index(sim, pv)
    plant, ctrl = sim.plant, sim.controller
    model, point = _operating_point(sim)
    # Classes by name: the key travels to another process, where plugins may not import.
    key = (
        _qualname(plant), tuple(sorted(plant.params.items())), plant.structure_key(),
        _qualname(ctrl), tuple(sorted(ctrl.params.items())), ctrl.structure_key(), sim.mode,
        sim.structure, display, sim.settings.dt,
        None if point.exact else (point.x, point.u, point.d),
    )
    dt = float(ctrl.sample_time(ctrl.params)) if ctrl.sampled else 0.0
    gain_name = ctrl.gain_parameter if ctrl.gain_parameter in ctrl.params else None
    return AnalysisInput(
        key=key, full=_matrices(model),
        K=_matrices(ctrl.linear_model(ctrl.params, dt or sim.settings.dt)),
        theta=float(plant.dead_time(plant.params)), dt=dt, mode=sim.mode,
        mvs=sim.structure.mvs, cvs=sim.structure.cvs, inputs=tuple(plant.inputs),
        outputs=tuple(plant.outputs), display=display, point=point.describe(plant),
        controller_title=ctrl.title, gain_name=gain_name,
        gain=float(ctrl.params[gain_name]) if gain_name else 1.0,
        designs=tuple(ctrl.design_dynamics(ctrl.params)),
    )


def analyse(sim: Any, pv: str | None = None) -> dict[str, Any]:
    """JSON-ready analysis of the simulation's present configuration.

    Parameters
    ----------
    sim
        A `vcl.engine.Simulation`.
    pv
        Process variable of the loop to display (default: the first loop); poles and stability
        are those of all loops together.

    Returns
    -------
    dict
        ``banner``, ``closed``, ``pair``, ``tf``, ``poles``, ``zeros``, ``step``, ``bode``,
        ``nyquist``, ``nichols``, ``root_locus``, ``summary``, ``controller``, ``notes``,
        ``designs`` (per `Controller.design_dynamics`: title, transfer function, poles, step
        response, step figures, stability and a ``warning`` when unstable) and
        ``elapsed_ms``; an ``error`` text instead of the figures when the analysis failed
        (``designs`` are given then too).
        Never contains NaN or Infinity.
    """
    out = analyse_input(analysis_input(sim, pv))
    out["controller"] = analyse_controller(sim.controller, sim.settings.dt)
    return out


def analyse_input(inp: AnalysisInput) -> dict[str, Any]:
    """The analysis of ``inp`` (any process), without the Controller tab's part."""
    t0 = time.perf_counter()
    try:
        result = _cached(inp.key, lambda: _analyse(inp))
    except Exception as exc:  # the session must go on; say what failed
        log.exception("analysis failed")
        closed = inp.mode == "auto"
        result = {"banner": BANNER_CLOSED if closed else BANNER_OPEN, "closed": closed,
                  "error": f"the analysis failed for this configuration: {exc}"}
    out = dict(result)
    # Apart from the loop's analysis, which may fail for a plant while these cannot.
    out["designs"] = [_cached(("design", d), lambda d=d: _design(d)) for d in inp.designs]
    out["elapsed_ms"] = (time.perf_counter() - t0) * 1e3
    return json_safe(out)


def _design(d: DesignDynamics) -> dict[str, Any]:
    """Poles, unit-step response and verdict of dynamics a controller's gains place."""
    G = control.tf(list(d.num), list(d.den))
    poles = np.asarray(G.poles(), dtype=complex)
    stab = stability(poles)
    t = np.linspace(0.0, t_final(poles, 0.0, 0.0), 400)
    y = np.asarray(control.step_response(G, T=t).outputs, dtype=float).ravel()
    dc = float(np.real(G(0))) if stab == "stable" else None
    worst = float(np.max(poles.real)) if poles.size else 0.0
    warning = None
    if stab != "stable":
        warning = (f"{d.title}: {stab} for these gains (a pole at Re s = {worst:.3g}, "
                   "at or right of the imaginary axis)" + (f"; {d.advice}" if d.advice else ""))
    return {"title": d.title, "step_of": d.step, "stability": stab, "stable": stab == "stable",
            "tf": _public(_tf_data(G, "s", "G")), "poles": pole_table(poles),
            "step": {"t": t, "y": y, "final": dc}, "warning": warning,
            **step_figures(t, y, dc)}


def _analyse(inp: AnalysisInput) -> dict[str, Any]:
    full, K = _system(inp.full), _system(inp.K)
    display, theta, dt = inp.display, inp.theta, inp.dt
    mvs = [v.name for v in inp.inputs]
    pvs = [v.name for v in inp.outputs]
    mv_idx = [mvs.index(m) for m in inp.mvs]
    G = control.ss(full.A, full.B[:, mv_idx], full.C, full.D[:, mv_idx], full.dt)
    cv_rows = [pvs.index(c) for c in inp.cvs]
    notes = [inp.point]

    want_closed = inp.mode == "auto"
    if want_closed and K is None:
        notes.append(f"the controller {inp.controller_title} has no linear model: the plant "
                     "alone is analysed although the loop is closed")
    closed = want_closed and K is not None
    mv_of = min(display, len(inp.mvs) - 1)  # the MV paired with the CV shown
    ls = build_loop(G, K, closed=closed, display=display, mv=mv_of, cv_rows=cv_rows,
                    theta=theta, dt=dt if closed else 0.0)
    mv, pv = inp.mvs[mv_of], inp.cvs[display]
    mv_var = inp.inputs[mvs.index(mv)]
    pv_var = inp.outputs[pvs.index(pv)]
    var = "z" if ls.discrete else "s"

    exact: np.ndarray | None = None
    if theta > 0 and not ls.discrete and not closed:
        # The plant is its rational part and a dead time: the Padé poles are not the plant's.
        poles, hidden = visible_poles(ls.G)
    else:
        poles, hidden = visible_poles(ls.model)
        if theta > 0 and not ls.discrete:
            poles, exact = exact_delay_poles(ls, poles)
    H = _tf_data(ls.H, var, "T" if closed else "G",
                 theta if (theta > 0 and not ls.discrete and not closed) else 0.0)
    if theta > 0 and not ls.discrete and closed:
        notes.append("the closed-loop transfer function shown uses the Padé approximation of "
                     f"order {ls.pade_order} of the dead time")
    elif theta > 0 and not ls.discrete:
        # Shown with its exact e^{-theta s}: the rational part is the delay-free plant.
        H = _tf_data(element(G, cv_rows[display], mv_of), var, "G", theta)
    zeros = np.array([complex(z["re"], z["im"]) for z in H["zeros"]])

    # The verdict is the whole system's: a hidden mode that grows makes it unstable although
    # the displayed pair never shows it (a marginal one, the rotor angle, is only listed).
    shown_stab = stability(poles, ls.dt)
    hidden_unstable = hidden[[stability(np.array([h]), ls.dt) == "unstable" for h in hidden]] \
        if hidden.size else hidden
    stab = "unstable" if hidden_unstable.size else shown_stab
    rows = pole_table(poles, ls.dt, exact)
    integrating = any(abs(p) < 1e-9 if not ls.discrete else abs(p - 1) < 1e-9 for p in poles)
    dc: float | None = None
    if not integrating:
        # From the minimal transfer function: the state space may hold a hidden integrator.
        dc = float(np.real(H["_tf"](1.0 if ls.discrete else 0.0)))

    omega = frequency_grid(poles, zeros, theta, ls.dt)
    Hjw, Ljw = ls.frequency(omega)
    rational = theta <= 0 or ls.discrete
    t, y = ls.step(t_final(poles, theta, ls.dt))
    # The step figures describe the displayed response, which the hidden modes do not enter.
    figures = step_figures(t, y, dc if shown_stab == "stable" else None)

    sys_jw = Ljw if closed else Hjw
    mag_db = 20 * np.log10(np.maximum(np.abs(Hjw), 1e-300))
    phase = np.degrees(np.unwrap(np.angle(Hjw)))
    sys_db = 20 * np.log10(np.maximum(np.abs(sys_jw), 1e-300))
    sys_phase = np.degrees(np.unwrap(np.angle(sys_jw)))

    Ltf = _loop_tf(ls)
    marg = margins(Ltf, Ljw, omega, rational, ls.loop_scale) if closed else None
    bw = bandwidth(H["_tf"], Hjw, omega, dc, rational)
    summary = {
        "stability": stab,
        "stable": stab == "stable",
        "shown_stability": shown_stab,
        "poles": rows,
        "hidden_poles": pole_table(hidden, ls.dt),
        "hidden_unstable": _cx(hidden_unstable),
        "dominant_time_constant": dominant_time_constant(rows),
        # An unstable system has no steady state to have a DC gain or a bandwidth of.
        "dc_gain": dc if stab != "unstable" else None,
        "dc_gain_unit": "" if closed else _ratio_unit(pv_var.unit, mv_var.unit),
        "bandwidth": bw if stab != "unstable" else None,
        "dead_time": theta if not ls.discrete else 0.0,
        **figures,
        "steady_state_error": (1.0 - dc) if (closed and dc is not None
                                             and shown_stab == "stable") else None,
        "margins": marg,
    }
    summary["text"] = summary_lines(summary, closed, pv_var.label, mv_var.label)
    root_locus = _root_locus(Ltf, inp.gain_name, inp.gain, poles, closed)
    if hidden_unstable.size:
        notes.append(f"unstable: {_modes(hidden_unstable)} not seen from the displayed inputs "
                     "and outputs, but growing in the " + ("closed loop" if closed else "plant")
                     + "; the whole system is unstable")
    if hidden.size:
        notes.append("modes not seen from the displayed inputs and outputs (left out of the "
                     "poles): " + ", ".join(f"s = {m}" for m in _modes(hidden, label=False)
                                            .split(", ")))
    notes += ls.notes
    return {
        "banner": BANNER_CLOSED if closed else BANNER_OPEN,
        "closed": closed,
        "mode": inp.mode,
        "discrete": ls.discrete,
        "sample_time": ls.dt or None,
        "dead_time": theta,
        "pade_order": ls.pade_order,
        "operating_point": notes[0],
        "pair": {"index": display, "mv": mv, "pv": pv, "mv_label": mv_var.label,
                 "pv_label": pv_var.label},
        "pairs": [list(p) for p in zip(inp.mvs, inp.cvs, strict=False)],
        "title": (f"{pv_var.label}/r" if closed else f"{pv_var.label}/{mv_var.label}"),
        "colors": {"pv": pv_var.color, "mv": mv_var.color},
        "units": {"pv": pv_var.unit, "mv": mv_var.unit},
        "tf": _public(H),
        "poles": _cx(poles),
        "zeros": H["zeros"],
        "hidden_poles": _cx(hidden),
        "step": {"t": t, "y": y, "final": dc},
        "bode": {"omega": omega, "mag_db": mag_db, "phase_deg": phase},
        "nyquist": {"re": np.real(sys_jw), "im": np.imag(sys_jw),
                    "of": "loop transfer function" if closed else "plant"},
        "nichols": {"phase_deg": sys_phase, "mag_db": sys_db,
                    "of": "loop transfer function" if closed else "plant"},
        "root_locus": root_locus,
        "summary": summary,
        "notes": notes,
    }


def _modes(values: np.ndarray, label: bool = True) -> str:
    """Modes as text: "the mode 0.5" / "the modes 0.5, 1+2j" (or the bare list)."""
    text = ", ".join(f"{p.real:.4g}{p.imag:+.4g}j" if p.imag else f"{p.real:.4g}" for p in values)
    if not label:
        return text
    return f"the mode{'s' if len(values) > 1 else ''} {text}"


def _ratio_unit(num: str, den: str) -> str:
    if not num and not den:
        return ""
    return f"{num or '1'}/{den or '1'}" if " " not in den else f"{num or '1'}/({den})"


def _loop_tf(ls: LoopSystem) -> control.TransferFunction | None:
    """Minimal rational loop transfer function of the displayed loop (in Manual: the loop the
    controller would make if it were switched to Auto)."""
    L = ls.loop
    if L is None:
        if ls.K is None:
            return None
        L = build_loop(ls.G, ls.K, closed=True, display=ls.display, mv=ls.mv,
                       cv_rows=ls.cv_rows, theta=ls.theta, dt=float(ls.K.dt or 0.0)).loop
    return _minimal_tf(L)


def _root_locus(Ltf: control.TransferFunction | None, gain_name: str | None, g0: float,
                closed_poles: np.ndarray, closed: bool) -> dict[str, Any] | None:
    """Root locus over the controller gain; marked at the present gain."""
    if Ltf is None:
        return None
    rl = control.root_locus_map(Ltf, gains=_RL_GAINS)
    loci = np.asarray(rl.loci)
    present = closed_poles if closed else loci[int(np.argmin(np.abs(_RL_GAINS - 1.0)))]
    return {
        "gains": _RL_GAINS * g0,
        "gain_name": gain_name or "gain factor",
        "present_gain": g0,
        "branches": [{"re": np.real(loci[:, k]), "im": np.imag(loci[:, k])}
                     for k in range(loci.shape[1])],
        "open_poles": _cx(Ltf.poles()),
        "open_zeros": _cx(Ltf.zeros()),
        "marked": _cx(present),
        "caption": ("closed-loop poles at the present gain" if closed else
                    "closed-loop poles the present gain would give in Auto"),
    }


def _fmt(v: float | None, unit: str = "", digits: int = 4) -> str:
    if v is None or not math.isfinite(v):
        return "none"
    return f"{v:.{digits}g} {unit}".rstrip()


def summary_lines(s: dict[str, Any], closed: bool, pv: str, mv: str) -> list[str]:
    """The summary in words, one sentence a line (the tab and ``vcl analyse`` print these)."""
    what = "The closed loop" if closed else "The plant"
    rows = s["poles"]
    n = len(rows)
    theta = s.get("dead_time") or 0.0
    approx = sum(1 for p in rows if p.get("approximate"))
    count = f"{n} pole{'s' if n != 1 else ''}"
    if theta > 0 and not closed:
        count += f" and a dead time of {theta:.4g} s"  # e^{-theta s} has no poles
    elif approx:
        count += (f": {n - approx} exact roots of the characteristic equation with the dead "
                  f"time, {approx} only of its Padé approximation")
    lines = [f"{what} is {s['stability']} ({count})."]
    grows = s.get("hidden_unstable") or []
    if grows:
        modes = _modes(np.array([complex(p["re"], p["im"]) for p in grows]))
        lines[0] = (f"{what} is unstable: {modes} {'grow' if len(grows) > 1 else 'grows'} "
                    f"although {pv} does not show it ({count} seen, {s['shown_stability']}).")
    for p in rows:
        z = f"{p['re']:.4g}" + (f" {'+' if p['im'] >= 0 else '-'} {abs(p['im']):.4g}j"
                                if p["im"] else "")
        kind = ""
        if closed and theta > 0:
            kind = " (Padé approximation)" if p.get("approximate") else " (exact)"
        lines.append(f"Pole {z}{kind}: damping {_fmt(p['damping'], '', 3)}, natural frequency "
                     f"{_fmt(p['wn'], 'rad/s')}, time constant {_fmt(p['tau'], 's')}.")
    lines.append(f"Dominant time constant: {_fmt(s['dominant_time_constant'], 's')}.")
    if s["stability"] != "unstable":  # an unstable system has neither
        lines.append("DC gain: infinite (integrating)." if s["dc_gain"] is None else
                     f"DC gain: {_fmt(s['dc_gain'], s['dc_gain_unit'])}.")
        lines.append(f"Bandwidth (-3 dB): {_fmt(s['bandwidth'], 'rad/s')}.")
    if s["settling_time"] is not None:
        rise = ("not resolved (within one sample)" if s["rise_time"] is None else
                _fmt(s["rise_time"], "s"))
        lines.append(f"Step response: rise time {rise}, settling time (2 %) "
                     f"{_fmt(s['settling_time'], 's')}, overshoot {s['overshoot']:.3g} %.")
    elif s["dc_gain"] is not None and s["shown_stability"] == "stable":
        lines.append("Step response: not settled within the computed horizon, so no rise or "
                     "settling time.")
    else:
        lines.append("Step response: no steady state, so no rise or settling time.")
    if closed and s["steady_state_error"] is not None:
        err = s["steady_state_error"]
        # 1 - T(0) of a loop with integral action is round-off (1e-15), not an error.
        text = "0" if abs(err) < 1e-9 else f"{100 * err:.3g}"
        lines.append(f"Steady-state error to a unit step: {text} %.")
    m = s.get("margins")
    if closed and m:
        gm = ("infinite (the phase never crosses -180° where the loop has gain)"
              if m["gain_margin"] is None else
              f"{m['gain_margin']:.4g} ({_fmt(m['gain_margin_db'], 'dB', 3)}) at "
              f"{_fmt(m['phase_crossover'], 'rad/s')}")
        pm = ("infinite (the gain never crosses 1)" if m["phase_margin"] is None else
              f"{m['phase_margin']:.4g}° at {_fmt(m['gain_crossover'], 'rad/s')}")
        lines.append(f"Gain margin: {gm}; phase margin: {pm}.")
    return lines
