"""Replication of Table 4-1: classify every variant by simulation (``vcl replicate mpc``).

Each of the 48 rows is simulated on a discrete linear plant, with the model exact and with the
plant's input gain 20 % above the model's, in four closed-loop experiments from rest:

* a step of every set point (tracking: "offset" when an error remains, else "step"),
* a ramp of every set point after a passed step test ("ramp" when the error vanishes),
* a step of the state disturbance d and one of the output disturbance p with the set points
  held ("both", "d only", "p only", "none" rejected without offset).

A loop whose outputs grow without bound is "unstable"; one that has not settled by the end of the
run is "not settled". Only the controlled CVs (non-zero weights) are judged.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .core import VARIANTS, Law, Model, Variant, Weights

__all__ = ["Case", "Verdict", "CASES", "TABLE", "expected", "classify", "run_all",
           "write_report", "case_from_toml"]


@dataclass(frozen=True)
class Case:
    """A plant and the tuning the rows are run with."""

    name: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Bd: np.ndarray  # the state disturbance's direction (its step is d = 1)
    Dp: np.ndarray  # the output disturbance's direction
    Np: int
    Nc: int
    Q: tuple[float, ...]
    R: tuple[float, ...]
    S: tuple[float, ...]
    W: tuple[float, ...]
    lx: float = 0.2
    ld: float = 0.1
    lp: float = 0.03
    step: tuple[float, ...] = ()
    slope: tuple[float, ...] = ()
    steps: int = 1500
    source: str = ""

    def law(self, v: Variant) -> Law:
        Cp = np.linalg.pinv(self.C)
        return Law(Model(self.A, self.B, self.C), v, self.Np, self.Nc,
                   Weights.of(self.Q, self.R, self.S, self.W), Lx=self.lx * Cp,
                   Ld=self.ld * Cp, Lp=self.lp * np.eye(self.C.shape[0]))

    @property
    def controlled(self) -> np.ndarray:
        q, s, w = (np.asarray(a) for a in (self.Q, self.S, self.W))
        return (q > 0) | (s > 0) | (w > 0)


def _cstr() -> Case:
    A = np.array([[0.2511, -3.368e-3, -7.056e-4], [11.06, 0.3296, -2.545], [0, 0, 1]])
    B = np.array([[-5.426e-3, 1.530e-5], [1.297, 0.1218], [0, -6.592e-2]])
    # Example1.m (B.2.1): weights, horizons, observer gains, steps of 0.2, the disturbance
    # (4-101) and the output disturbance pf.
    return Case("cstr", A, B, np.eye(3), np.array([-1.762e-5, 7.784e-2, 6.592e-2]),
                np.array([-1.762e-5, 0.0, 6.592e-2]), 10, 3, (10, 0, 1), (0.5, 0.5),
                (10, 0, 1), (5, 0, 0.5), 0.2, 0.1, 0.03, (0.2, 0.0, 0.2), (0.002, 0, 0.002),
                source="the seed's CSTR (4-97)-(4-101), tuned as Example1.m")


def _plant_c() -> Case:
    A = np.diag([0.5, 0.6, 0.5, 0.6])
    B = np.array([[0.5, 0], [0, 0.4], [0.25, 0], [0, 0.6]])
    C = np.array([[1.0, 1, 0, 0], [0, 0, 1, 1]])
    # (4-111): the Method IV weights of the section-4.5 example, Np = 5, Nc = 4.
    return Case("plant_c", A, B, C, 0.1 * np.ones(4), 0.1 * np.ones(2), 5, 4, (1, 1),
                (0.5, 0.5), (1, 1), (0.5, 0.5), 0.5, 0.1, 0.1, (1.0, -0.5), (0.01, -0.005),
                source="Rawlings plant C (4-106)-(4-108), weights (4-111)")


CASES: dict[str, Callable[[], Case]] = {"cstr": _cstr, "plant_c": _plant_c}

#: Table 4-1 as DESIGN.md section 4 reads it: (method, state, output) -> (tracking, rejected);
#: "d/both" is "d only" without an estimator and "both" with one.
TABLE = {
    ("I", None, None): ("step", "both"),
    ("II", "standard", "standard"): ("offset", "none"),
    ("II", "incremental", "standard"): ("step", "d/both"),
    ("II", "standard", "incremental"): ("offset", "none"),
    ("II", "incremental", "incremental"): ("step", "both"),
    ("III", "standard", "standard"): ("step", "none"),
    ("III", "incremental", "standard"): ("ramp", "both"),
    ("III", "standard", "incremental"): ("step", "none"),
    ("III", "incremental", "incremental"): ("ramp", "both"),
    ("IV", None, None): ("ramp", "both"),
}


def expected(v: Variant) -> tuple[str, str]:
    """Table 4-1's tracking and disturbance entries for ``v``."""
    key = (v.method, None, None) if v.method in ("I", "IV") else (v.method, v.state, v.output)
    tracking, dist = TABLE[key]
    if dist == "d/both":
        dist = "d only" if v.estimator == "none" else "both"
    return tracking, dist


@dataclass(frozen=True)
class Verdict:
    row: int
    method: str
    state: str
    output: str
    estimator: str
    plant: str
    model: str  # "exact" or "mismatch"
    tracking: str
    disturbances: str
    stable: bool
    table_tracking: str = ""
    table_disturbances: str = ""
    errors: dict[str, float] = field(default_factory=dict)

    @property
    def agrees(self) -> bool:
        return (self.tracking, self.disturbances) == (self.table_tracking,
                                                      self.table_disturbances)


def _run_law(case: Case, law: Law, Bp: np.ndarray, r: Callable[[int], np.ndarray],
             d: float = 0.0, p: float = 0.0) -> np.ndarray:
    """Errors r - y of the controlled CVs over the run (steps, CVs); NaN once diverged."""
    n, nu = Bp.shape
    x = np.zeros(n)
    mem = law.memory(x, np.zeros(nu), case.C @ x)
    sel = case.controlled
    out = np.full((case.steps, int(sel.sum())), np.nan)
    start = 20  # the steps come at k = 20, after a rest
    for k in range(case.steps):
        y = case.C @ x + (p * case.Dp if k >= start else 0)
        preview = np.array([r(k + j) for j in range(1, law.Np + 1)])
        u = law.step(mem, y, r(k), preview, x_meas=x)
        out[k] = (r(k) - y)[sel]
        x = case.A @ x + Bp @ u + (d * case.Bd if k >= start else 0)
        if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > 1e8:
            break
    return out


_FIELDS = ("x", "x1", "u1", "u2", "y1", "y2", "d", "p", "z", "w")


class Loop:
    """The closed loop of one law on one plant as matrices, found by stepping the law from unit
    vectors (the law and the plant are affine in everything): ``s(k+1) = Acl s(k) + Bw w(k)``
    with ``s = [x; the law's memory]`` and ``w = [r(k..k+Np); d vector; p vector]``. Simulating
    it is the same difference equations as `_run`, a matrix product per sample instead of a
    Python sample of the law."""

    def __init__(self, case: Case, law: Law, Bp: np.ndarray) -> None:
        self.case, self.law, self.Bp = case, law, Bp
        n, nu = Bp.shape
        ny = case.C.shape[0]
        mem = law.memory(np.zeros(n), np.zeros(nu), np.zeros(ny))
        self.sizes = [getattr(mem, f).size for f in _FIELDS]
        self.ns = n + sum(self.sizes)
        self.nw = (law.Np + 1) * ny + n + ny
        zero = self._one(np.zeros(self.ns), np.zeros(self.nw))
        if np.any(zero != 0):
            raise AssertionError("the loop is not linear at rest")
        self.Acl = np.column_stack([self._one(e, np.zeros(self.nw)) for e in np.eye(self.ns)])
        self.Bw = np.column_stack([self._one(np.zeros(self.ns), e) for e in np.eye(self.nw)])

    def _one(self, s: np.ndarray, w: np.ndarray) -> np.ndarray:
        case, law = self.case, self.law
        n = self.Bp.shape[0]
        ny = case.C.shape[0]
        mem = law.memory(np.zeros(n), np.zeros(self.Bp.shape[1]), np.zeros(ny))
        k = n
        for f, size in zip(_FIELDS, self.sizes, strict=True):
            setattr(mem, f, s[k:k + size].copy())
            k += size
        mem.started = True
        x = s[:n]
        rr = w[:(law.Np + 1) * ny].reshape(law.Np + 1, ny)
        dv, pv = w[(law.Np + 1) * ny:(law.Np + 1) * ny + n], w[-ny:]
        y = case.C @ x + pv
        u = law.step(mem, y, rr[0], rr[1:], x_meas=x)
        xn = case.A @ x + self.Bp @ u + dv
        return np.concatenate([xn, *(getattr(mem, f) for f in _FIELDS)])

    def run(self, r: Callable[[int], np.ndarray], d: float = 0.0, p: float = 0.0) -> np.ndarray:
        """Errors r - y of the controlled CVs, as `_run` gives them."""
        case, law = self.case, self.law
        n = self.Bp.shape[0]
        sel = case.controlled
        T, start = case.steps, 20
        R = np.array([r(k) for k in range(T + law.Np + 1)])
        on = (np.arange(T) >= start)[:, None]
        P = on * (p * case.Dp)[None, :]
        W = np.hstack([np.stack([R[k:k + law.Np + 1].ravel() for k in range(T)]),
                       on * (d * case.Bd)[None, :], P])
        BW = W @ self.Bw.T  # the inputs' effect, for every sample at once
        S = np.zeros((T, self.ns))
        s = np.zeros(self.ns)
        A = self.Acl
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(T):
                S[k] = s
                s = A @ s + BW[k]
                if k % 50 == 0 and not np.max(np.abs(s[:n])) < 1e8:  # diverged (or NaN)
                    S[k + 1:] = np.nan
                    break
        err = (R[:T] - S[:, :n] @ case.C.T - P)[:, sel]
        return np.where(np.isfinite(err), err, np.nan)


def _final(err: np.ndarray, scale: float) -> tuple[str, float]:
    """("diverged" | "unsettled" | "zero" | "offset", final error / scale)."""
    if not np.all(np.isfinite(err)):
        return "diverged", float("inf")
    tail = err[-100:]
    last = float(np.max(np.abs(tail[-1]))) / scale
    drift = float(np.max(np.abs(tail - tail[-1]))) / scale
    if drift > 1e-4 and drift > 1e-3 * last:
        return "unsettled", last
    return ("zero" if last < 1e-6 else "offset"), last


def classify(case: Case, v: Variant, mismatch: bool, fast: bool = True) -> Verdict:
    """``fast``: simulate the loop's matrices (`Loop`); else the law sample by sample."""
    law = case.law(v)
    Bp = 1.2 * case.B if mismatch else case.B
    if fast:
        loop = Loop(case, law, Bp)

        def _run(case, law, Bp, r, d=0.0, p=0.0):  # noqa: F811 - the same experiment, faster
            return loop.run(r, d, p)
    else:
        _run = _run_law
    step = np.asarray(case.step, dtype=float)
    slope = np.asarray(case.slope, dtype=float)
    errors = {}
    e_step = _run(case, law, Bp, lambda k: step if k >= 20 else 0 * step)
    kind, errors["step"] = _final(e_step, float(np.max(np.abs(step))))
    stable = kind != "diverged"
    if kind == "diverged":
        tracking = "unstable"
    elif kind == "unsettled":
        tracking = "not settled"
    elif kind == "offset":
        tracking = "offset"
    else:
        e_ramp = _run(case, law, Bp, lambda k: slope * max(k - 20, 0))
        rk, errors["ramp"] = _final(e_ramp, float(np.max(np.abs(slope))) * case.steps)
        tracking = "ramp" if rk == "zero" else "step"
    rejected = []
    for name, kw in (("d", {"d": 1.0}), ("p", {"p": 1.0})):
        e = _run(case, law, Bp, lambda k: 0 * step, **kw)
        scale = float(np.max(np.abs(case.Bd if name == "d" else case.Dp)))
        dk, errors[name] = _final(e, scale)
        stable = stable and dk != "diverged"
        if dk == "zero":
            rejected.append(name)
    dist = {("d", "p"): "both", ("d",): "d only", ("p",): "p only", (): "none"}[tuple(rejected)]
    if not stable:
        tracking, dist = "unstable", "unstable"
    tt, td = expected(v)
    return Verdict(v.row, v.method, v.state, v.output, v.estimator, case.name,
                   "mismatch" if mismatch else "exact", tracking, dist, stable, tt, td, errors)


def _job(args: tuple[str, int, bool, dict | None]) -> Verdict:
    name, row, mismatch, custom = args
    case = case_from_dict(custom) if custom is not None else CASES[name]()
    return classify(case, Variant.of_row(row), mismatch)


def run_all(cases: Iterable[str | Case] = ("cstr", "plant_c"), workers: int | None = None,
            progress: bool = True) -> list[Verdict]:
    """Every row x model (exact, mismatch) x case, spread over the cores."""
    jobs = []
    for c in cases:
        custom = case_to_dict(c) if isinstance(c, Case) else None
        name = c.name if isinstance(c, Case) else c
        jobs += [(name, v.row, mm, custom) for v in VARIANTS for mm in (False, True)]
    workers = workers or os.cpu_count() or 1
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), desc="Table 4-1", unit="variant", leave=False)
    out: list[Verdict] = []
    if workers <= 1:
        for j in jobs:
            out.append(_job(j))
            if bar:
                bar.update()
    else:
        with ProcessPoolExecutor(workers) as pool:
            for res in pool.map(_job, jobs, chunksize=4):
                out.append(res)
                if bar:
                    bar.update()
    if bar:
        bar.close()
    return out


def case_to_dict(c: Case) -> dict:
    d = asdict(c)
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in d.items()}


def case_from_dict(d: dict) -> Case:
    d = dict(d)
    for k in ("A", "B", "C", "Bd", "Dp"):
        d[k] = np.asarray(d[k], dtype=float)
    for k in ("Q", "R", "S", "W", "step", "slope"):
        d[k] = tuple(d[k])
    return Case(**d)


def case_from_toml(path: Path) -> Case:
    """A case for a linear plant file (plants/linear TOML): unit weights, Np = 10, Nc = 3,
    steps of 1 on every output, disturbances in every state and output."""
    from vcl.plants.linear.toml_spec import load_spec

    s = load_spec(path)
    if s.Ts <= 0:
        raise ValueError(f"{path}: the replication needs a discrete plant (Ts > 0)")
    A, B, C = s.model()
    n, nu, ny = s.sizes
    Bd = s.Bd[:, 0] if s.Bd.shape[1] else np.ones(n)
    Dp = s.Dp[:, 0] if s.Dp.shape[1] else np.ones(ny)
    return Case(Path(path).stem, A, B, C, 0.1 * Bd, 0.1 * Dp, 10, 3, (1.0,) * ny, (0.5,) * nu,
                (1.0,) * ny, (0.5,) * ny, 0.5, 0.1, 0.1, (1.0,) * ny, (0.01,) * ny,
                source=str(path))


# ---------------------------------------------------------------------- the report
def explain(v: Verdict) -> str:
    """Why a verdict differs from Table 4-1 (empty when it agrees)."""
    if v.agrees:
        return ""
    if v.tracking in ("unstable", "not settled"):
        return (f"the loop is {v.tracking} with this tuning on {v.plant}; the table's entry is "
                "a steady state, which this loop does not reach")
    why = []
    velocity_std = v.method in ("II", "III") and v.state == "standard"
    if velocity_std and v.model == "exact" and v.tracking != v.table_tracking:
        why.append("with an exact model a standard state equation predicts exactly, so the "
                   "velocity cost holds still only where y = r: it adds an integrator to "
                   "tracking (no offset for II, a ramp for III); with a model mismatch it does "
                   "not, which is what the table records")
    if velocity_std and v.estimator == "standard" and v.disturbances != v.table_disturbances:
        why.append("the standard estimator integrates the innovation into d̂ and p̂ (Ld, Lp "
                   "non-zero): an integrating disturbance model, offset-free by itself (Muske "
                   "and Badgwell), whatever the method")
    if v.method == "III" and v.state == "standard" and v.disturbances == "both":
        why.append("integral states on the measured output force y = r in any stable loop "
                   "(section 4.6), so the table's 'none' contradicts the seed's own rule")
    if v.method == "II" and v.output == "incremental" and v.disturbances == "p only":
        why.append("an incremental output equation rejects a constant p (section 4.6's rule), "
                   "which shows once the exact model leaves no offset to tracking")
    if v.method == "III" and v.tracking == "ramp" and v.model == "mismatch":
        why.append("the standard estimator's integrating d̂ and p̂ add the second integrator "
                   "that the velocity cost on a standard state equation lacks")
    if not why:
        why.append("a behaviour of this plant and tuning that the table does not state")
    return "; ".join(why)


def write_report(verdicts: list[Verdict], out: Path, seconds: float,
                 cases: dict[str, Case] | None = None) -> Path:
    """README.md (the table beside Table 4-1, differences explained), verdicts.json, figures."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "verdicts.json").write_text(
        json.dumps([{**asdict(v), "agrees": v.agrees} for v in verdicts], indent=1) + "\n")
    plants = sorted({v.plant for v in verdicts}, key=lambda p: (p != "cstr", p))
    by = {(v.row, v.plant, v.model): v for v in verdicts}
    lines = ["# Replication of Table 4-1 (offset-free MPC, seed chapter 4)", "",
             "Written by `vcl replicate mpc` (controllers/mpc/replicate.py). Every row of "
             "Table 4-1 is simulated from rest on each plant, with the model exact and with the "
             "plant's input gain 20 % above the model's, in four experiments: a step of every "
             "set point, a ramp of every set point, a step of the state disturbance d and a "
             "step of the output disturbance p. Tracking: 'offset' (an error remains after the "
             "step), 'step' (none remains after the step but one after the ramp), 'ramp' (none "
             "after either); disturbances rejected without offset: both, d only, p only, none. "
             "Only the controlled CVs are judged (the CSTR's temperature has zero weights, as "
             "in 4.5).", ""]
    for name in plants:
        case = (cases or {}).get(name)
        if case is None and name in CASES:
            case = CASES[name]()
        if case is not None:
            lines.append(f"- **{name}**: {case.source}; Np = {case.Np}, Nc = {case.Nc}, "
                         f"Q = {list(case.Q)}, R = {list(case.R)}, S = {list(case.S)}, "
                         f"W = {list(case.W)}, lx = {case.lx}, ld = {case.ld}, lp = {case.lp}.")
    n_agree = {(p, m): sum(1 for v in verdicts if v.plant == p and v.model == m and v.agrees)
               for p in plants for m in ("exact", "mismatch")}
    lines += ["", "Rows agreeing with Table 4-1: " + ", ".join(
        f"{p} {m} {n_agree[p, m]}/48" for p in plants for m in ("exact", "mismatch")) + ".",
              "", f"The {len(verdicts)} classifications took {seconds:.1f} s.", ""]
    head = "| row | method | state | output | estimator | Table 4-1 |"
    sep = "|---|---|---|---|---|---|"
    for p in plants:
        head += f" {p} exact | {p} mismatch |"
        sep += "---|---|"
    lines += ["## The table", "", head, sep]
    for v in VARIANTS:
        tt, td = expected(v)
        cells = [str(v.row), v.method, v.state, v.output, v.estimator, f"{tt}, {td}"]
        for p in plants:
            for m in ("exact", "mismatch"):
                got = by.get((v.row, p, m))
                if got is None:
                    cells.append("")
                    continue
                text = f"{got.tracking}, {got.disturbances}"
                cells.append(text if got.agrees else f"**{text}**")
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Bold: differs from Table 4-1.", "", "## The differences, explained", ""]
    groups: dict[str, list[str]] = {}
    for v in verdicts:
        why = explain(v)
        if why:
            groups.setdefault(why, []).append(f"{v.row} ({v.plant}, {v.model}: {v.tracking}, "
                                              f"{v.disturbances})")
    if not groups:
        lines.append("None: every row agrees.")
    for why, rows in groups.items():
        lines.append(f"- Rows {', '.join(rows)}: {why}.")
    (out / "README.md").write_text("\n".join(lines) + "\n")
    try:
        _figures(out, cases)
    except ImportError:  # matplotlib is optional (the 'report' extra)
        pass
    return out / "README.md"


def _figures(out: Path, cases: dict[str, Case] | None) -> None:
    """Figures like 4-2 (row 1 on the CSTR), 4-3 (row 23), 4-4 (row 34 on plant C) and 4-5
    (row 39), each with the 20 % input-gain mismatch."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    specs = [("figure4-2", "cstr", 1), ("figure4-3", "cstr", 23), ("figure4-4", "plant_c", 34),
             ("figure4-5", "plant_c", 39)]
    for fname, cname, row in specs:
        case = CASES[cname]()
        if cname == "plant_c" and row == 34:  # (4-110): Method III weights
            case = Case(**{**asdict(case), "Q": (0.5, 0.5), "R": (0.5, 0.5), "S": (0.5, 0.3)})
        v = Variant.of_row(row)
        law = case.law(v)
        step = np.asarray(case.step)
        n, nu = case.B.shape
        x = np.zeros(n)
        mem = law.memory(x, np.zeros(nu), case.C @ x)
        T = 400
        ys, us, rs = [], [], []

        ramp = np.asarray(case.slope) if cname == "plant_c" else 0 * step

        def r(k, step=step, ramp=ramp):
            return step * (k >= 20) + ramp * max(k - 200, 0)

        for k in range(T):
            y = case.C @ x
            u = law.step(mem, y, r(k), np.array([r(k + j) for j in range(1, law.Np + 1)]),
                         x_meas=x)
            ys.append(y)
            us.append(u)
            rs.append(r(k))
            x = case.A @ x + 1.2 * case.B @ u + (case.Bd if k >= 175 else 0)
        ys, us, rs = np.array(ys), np.array(us), np.array(rs)
        sel = np.nonzero(case.controlled)[0]
        fig, axes = plt.subplots(len(sel) + 1, 1, figsize=(7, 5), sharex=True)
        for ax, i in zip(axes, sel, strict=False):
            ax.step(range(T), rs[:, i], "k-", where="post", label=f"r{i + 1}")
            ax.step(range(T), ys[:, i], "k--", where="post", label=f"y{i + 1}")
            ax.legend(loc="lower right")
        for j in range(nu):
            axes[-1].step(range(T), us[:, j], where="post", label=f"u{j + 1}")
        axes[-1].legend(loc="lower right")
        axes[-1].set_xlabel("k")
        axes[0].set_title(f"Row {row} ({v.method}, {v.state} state, {v.output} output, "
                          f"estimator {v.estimator}) on {cname}\n20 % input-gain mismatch, "
                          "state disturbance from k = 175", fontsize=8)
        fig.tight_layout()
        fig.savefig(out / f"{fname}.png", dpi=110)
        fig.savefig(out / f"{fname}.svg")
        plt.close(fig)
