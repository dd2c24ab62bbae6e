"""The constrained MPC sample as a QP through CasADi's conic interface.

Decision ``v = [U; ε]``: the Nc moves and one slack per CV for its soft output bounds.

    min  U' H U + 2 θ' F' U + ρ (ε' ε + Σ ε)
    s.t. u_min <= U <= u_max                              (hard, every move)
         |U_i - U_{i-1}| <= Δu_max, U_{-1} = u(k-1)       (hard, input rates)
         y_min - ε <= Φ U + Gy θ <= y_max + ε,  ε >= 0     (soft, every predicted output)

The Hessian and the constraint matrix depend on the law and the weights only; each sample
changes the gradient and the bounds. Rows and slacks exist only for the kinds of bound in use,
so an unbounded problem costs nothing beyond the closed-form law.

daqp, the default, is called directly from NumPy through its own package (`daqp.Model`): its
workspace (the factorised Hessian, the constraint matrix) is set up once per law, each sample
updates the gradient and the bounds, and the solve starts from the last sample's active set.
At this size the solve takes microseconds, and one call of a CasADi function around the conic
interface cost about 90 (measured: docs/mpc.md). The other solvers go through CasADi's conic
interface.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import daqp
import numpy as np

from .core import Law

__all__ = ["SOLVERS", "Bounds", "Solution", "QP"]

#: The conic plugins offered, with the options that make each accurate (measured by
#: tests/test_mpc_qp.py against scipy): daqp and qpOASES are exact active-set solvers at their
#: defaults; OSQP's default tolerances (1e-3) are not, so it runs with tight ones here.
SOLVERS: dict[str, dict] = {
    "daqp": {},
    "qpoases": {"printLevel": "none"},
    "osqp": {"osqp": {"verbose": False, "eps_abs": 1e-9, "eps_rel": 1e-9,
                      "max_iter": 20000, "polish": True}},
    "highs": {"highs": {"output_flag": False}},
    "proxqp": {"proxqp": {"eps_abs": 1e-9}},
}


@dataclass(frozen=True)
class Bounds:
    """Per-MV and per-CV bounds (±inf: none). ``rho`` weighs the output slacks."""

    u_min: np.ndarray
    u_max: np.ndarray
    du_max: np.ndarray
    y_min: np.ndarray
    y_max: np.ndarray
    rho: float = 1e4

    @property
    def kinds(self) -> tuple[bool, bool]:
        """(input-rate rows, output rows) needed."""
        rate = bool(np.any(np.isfinite(self.du_max)))
        out = bool(np.any(np.isfinite(self.y_min)) or np.any(np.isfinite(self.y_max)))
        return rate, out

    @property
    def any(self) -> bool:
        return bool(np.any(np.isfinite(self.u_min)) or np.any(np.isfinite(self.u_max))
                    or any(self.kinds))


@dataclass(slots=True)  # not frozen: a frozen one's __init__ costs microseconds a sample
class Solution:
    U: np.ndarray
    ok: bool
    status: str
    #: Plain-words list of the bounds active at the solution ("F at its upper bound at move 1").
    active: tuple[str, ...] = ()
    slack: np.ndarray | None = None


class QP:
    """The QP of one `Law` and one set of bound kinds, solved by one solver.

    daqp is called directly (`_DAQP`). For the others the whole sample (gradient and bounds
    from θ, the solve) is one CasADi function, so a sample costs one call from Python.
    """

    def __init__(self, law: Law, bounds: Bounds, solver: str = "daqp",
                 mv_names: tuple[str, ...] = (), cv_names: tuple[str, ...] = (),
                 fast=None) -> None:
        if solver not in SOLVERS:
            raise ValueError(f"unknown QP solver {solver!r} (known: {', '.join(SOLVERS)})")
        self.law, self.solver_name = law, solver
        n, nu, ny = law.model.sizes
        self.nu, self.ny, self.Nc, self.Np = nu, ny, law.Nc, law.Np
        self.mv_names = mv_names or tuple(f"u{i + 1}" for i in range(nu))
        self.cv_names = cv_names or tuple(f"y{i + 1}" for i in range(ny))
        self.rate, self.out = bounds.kinds
        Nc, Np = self.Nc, self.Np
        nU = Nc * nu
        ne = ny if self.out else 0
        self.nv = nv = nU + ne
        rows = []
        if self.rate:
            rows.append(np.hstack([law.D0, np.zeros((nU, ne))]))
        if self.out:
            E = np.kron(np.ones((Np, 1)), np.eye(ny))
            rows.append(np.hstack([law.Phi, -E]))  # <= y_max + ε
            rows.append(np.hstack([law.Phi, E]))   # >= y_min - ε
        A = np.vstack(rows) if rows else np.zeros((0, nv))
        self._nv, self._nU = nv, nU
        self._last_flags: bytes | None = None
        self._last_active: tuple[str, ...] = ()
        if solver == "daqp":
            self._direct = _DAQP(self, law, A, fast)
            return
        self._direct = None
        self._fast = fast
        opts = dict(SOLVERS[solver])
        opts["error_on_fail"] = False
        conic = ca.conic("mpc_qp", solver, {"h": ca.Sparsity.dense(nv, nv),
                                             "a": ca.Sparsity.dense(*A.shape)}, opts)
        th = ca.MX.sym("theta", law.layout.size)
        u1 = ca.MX.sym("u1", nu)
        bv = ca.MX.sym("bounds", 3 * nu + 2 * ny + 1)
        umin, umax, dumax = bv[:nu], bv[nu:2 * nu], bv[2 * nu:3 * nu]
        ymin, ymax, rho = bv[3 * nu:3 * nu + ny], bv[3 * nu + ny:3 * nu + 2 * ny], bv[-1]
        Hn = np.zeros((nv, nv))
        Hn[:nU, :nU] = 2 * law.H
        H = ca.MX(ca.DM(Hn))
        g = ca.mtimes(ca.DM(2 * law.F), th)
        if self.out:
            H = H + ca.diagcat(ca.MX(nU, nU), 2 * rho * ca.MX.eye(ny))
            g = ca.vertcat(g, ca.repmat(rho, ny, 1))
        lbx = ca.vertcat(ca.repmat(umin, Nc, 1), ca.MX.zeros(ne, 1))
        ubx = ca.vertcat(ca.repmat(umax, Nc, 1), ca.MX.inf(ne, 1))
        lba, uba = [], []
        if self.rate:
            base = ca.vertcat(u1, ca.MX.zeros(nU - nu, 1))
            du = ca.repmat(dumax, Nc, 1)
            lba.append(base - du)
            uba.append(base + du)
        if self.out:
            y_free = ca.mtimes(ca.DM(law.Gy), th)
            lba.append(-ca.MX.inf(Np * ny, 1))
            uba.append(ca.repmat(ymax, Np, 1) - y_free)
            lba.append(ca.repmat(ymin, Np, 1) - y_free)
            uba.append(ca.MX.inf(Np * ny, 1))
        args = {"h": H, "g": g, "lbx": lbx, "ubx": ubx}
        if rows:
            args.update(a=ca.DM(A), lba=ca.vertcat(*lba), uba=ca.vertcat(*uba))
        res = conic(**args)
        # Beside the solution, what Python would otherwise check with a dozen small NumPy
        # calls: whether the first move can meet the hard bounds at all, the largest breach of a
        # hard bound (a failed solve shows as one: its verdict is not visible from inside a
        # CasADi function), and which bounds are active, move by move.
        x = res["x"]
        U = ca.reshape(x[:nU], nu, Nc)  # column j: move j + 1
        tol = 1e-7 * (1 + ca.fabs(U))
        prev = ca.horzcat(u1, U[:, :Nc - 1]) if Nc > 1 else u1
        dU = ca.fabs(U - prev)
        umaxm, uminm, dumm = (ca.repmat(v, 1, Nc) for v in (umax, umin, dumax))
        breach = ca.mmax(ca.vertcat(ca.vec(uminm - U), ca.vec(U - umaxm), ca.vec(dU - dumm), 0))
        blocked = ca.mmax(ca.vertcat(ca.fmax(umin, u1 - dumax) - ca.fmin(umax, u1 + dumax), -1))
        flags = ca.vertcat(ca.vec(U >= umaxm - tol), ca.vec(U <= uminm + tol),
                           ca.vec(dU >= dumm - tol))
        self._fn = ca.Function("mpc_sample", [th, u1, bv],
                               [ca.vertcat(x, breach, blocked, flags)])

    @staticmethod
    def pack(b: Bounds) -> np.ndarray:
        return np.concatenate([b.u_min, b.u_max, b.du_max, b.y_min, b.y_max, [b.rho]])

    def solve(self, theta: np.ndarray, u1: np.ndarray, b: Bounds,
              packed: np.ndarray | None = None, start: np.ndarray | None = None) -> Solution:
        """The moves of the sample ``theta`` after ``u1``. ``start``, the unconstrained
        optimum, is the answer without a solve when it meets every bound (the problem is
        convex; status "unconstrained")."""
        if packed is None:
            packed = self.pack(b)
        if self._direct is not None:
            d = self._direct
            return d.solve(d.Mw @ np.concatenate((theta, u1)), u1, b, packed, start is not None)
        if start is not None and self._meets(start, u1, theta, b):
            return Solution(start, True, "unconstrained")
        nU, nv = self._nU, self._nv
        # Function.call skips __call__'s argument handling (keywords, single-output unpacking).
        out = self._fn.call([theta, u1, packed])[0]
        out = out.full().ravel()
        U = out[:nU]
        if out[nv + 1] > 0:  # no first move meets the input bounds and the rate limits
            return Solution(np.tile(u1, self.Nc), False, self.infeasible(u1, b))
        if not np.isfinite(out[:nv + 1]).all():
            return Solution(U, False, "the solver returned no number")
        breach = out[nv]
        if breach > 1e-6 * (1.0 + np.abs(U).max()):
            return Solution(U, False, f"its answer breaks a hard bound by {breach:.3g}")
        eps = out[nU:nv] if self.out else None
        flags = out[nv + 2:]
        soft = eps is not None and (eps > 1e-7).any()
        if not soft and not flags.any():
            return Solution(U, True, "solved", (), eps)
        key = flags.tobytes() + (eps.round(4).tobytes() if soft else b"")
        if key != self._last_flags:  # the words only when the active set changed
            self._last_flags = key
            nu, Nc = self.nu, self.Nc
            upper, lower, rate = (flags[k * nu * Nc:(k + 1) * nu * Nc].reshape(Nc, nu) > 0.5
                                  for k in range(3))
            self._last_active = self._active(upper, lower, rate, eps)
        return Solution(U, True, "solved", self._last_active, eps)

    def solve_v(self, v: np.ndarray, b: Bounds, packed: np.ndarray) -> Solution:
        """The sample of the controller's vector ``v`` (``θ = T v`` of the `FastStep` given
        at construction), the unconstrained optimum first."""
        d = self._direct
        if d is not None:
            return d.solve(d.Mv @ v, v[d.u1], b, packed, True)
        th = self._fast.T @ v
        return self.solve(th, v[self._fast.u1], b, packed, self.law.K @ th)

    def _meets(self, U: np.ndarray, u1: np.ndarray, th: np.ndarray, b: Bounds) -> bool:
        """Whether the moves ``U`` meet every hard bound and keep the predicted CVs within
        their soft bounds."""
        Um = U.reshape(-1, len(u1))
        if (Um > b.u_max).any() or (Um < b.u_min).any():
            return False
        if self.rate and (np.abs(np.diff(np.vstack([u1, Um]), axis=0)) > b.du_max).any():
            return False
        if self.out:
            Y = (self.law.Phi @ U + self.law.Gy @ th).reshape(-1, len(b.y_max))
            if (Y > b.y_max).any() or (Y < b.y_min).any():
                return False
        return True

    def infeasible(self, u1: np.ndarray, b: Bounds) -> str:
        """Why no input sequence meets the hard bounds, or "": the first move must stay
        within its rate of u(k-1) and within the input bounds (later moves may then hold)."""
        lo = np.maximum(b.u_min, u1 - b.du_max)
        hi = np.minimum(b.u_max, u1 + b.du_max)
        bad = np.nonzero(lo > hi)[0]
        if not bad.size:
            return ""
        i = int(bad[0])
        return (f"{self.mv_names[i]} = {u1[i]:.4g} is further than its rate limit "
                f"{b.du_max[i]:.4g} from its bounds [{b.u_min[i]:.4g}, {b.u_max[i]:.4g}]: "
                "no first move meets both")

    def _active(self, upper: np.ndarray, lower: np.ndarray, rate: np.ndarray, eps,
                y_upper: np.ndarray | None = None,
                y_lower: np.ndarray | None = None) -> tuple[str, ...]:
        """The active bounds in words: ``upper``, ``lower``, ``rate`` are (Nc, MVs) flags,
        ``y_upper``, ``y_lower`` (Np, CVs) flags of the soft output bounds that hold (daqp)."""
        Nc = self.Nc
        out = []
        for j in range(Nc):
            for i, name in enumerate(self.mv_names):
                if upper[j, i]:
                    out.append(f"{name} at its upper bound at move {j + 1}")
                elif lower[j, i]:
                    out.append(f"{name} at its lower bound at move {j + 1}")
                if rate[j, i]:
                    out.append(f"{name}'s rate limit at move {j + 1}")
        if eps is not None:
            for i, name in enumerate(self.cv_names):
                if eps[i] > 1e-7:
                    out.append(f"{name}'s soft bound exceeded by up to {eps[i]:.3g}")
                    continue
                for side, flags in (("upper", y_upper), ("lower", y_lower)):
                    if flags is not None and flags[:, i].any():
                        j = int(np.argmax(flags[:, i]))
                        out.append(f"{name} at its soft {side} bound from step {j + 1} of the "
                                   "horizon")
        return tuple(out)


class _DAQP:
    """The QP of a `QP` solved by daqp's own package, from NumPy.

    daqp's form is ``min ½ v' H v + f' v`` s.t. ``lo <= v <= hi`` (the first entries of the
    bounds) and ``lo <= A v <= hi`` (the rest). Everything a sample changes (the unconstrained
    optimum, the gradient, the θ- and u(k-1)-dependent parts of the rows' bounds) is affine in
    ``w = [θ; u(k-1)]``, or in the controller's ``v`` when the law's `FastStep` is given: one
    product of a precomputed matrix and two in-place additions. The bounds' constant parts
    change only when a bound's value does. daqp keeps its factorisation and its active set in
    its workspace between samples, so a solve starts from the last sample's active set.
    """

    def __init__(self, qp: QP, law: Law, A: np.ndarray, fast=None) -> None:
        nU, nv, nu, Np, ny = qp._nU, qp._nv, qp.nu, qp.Np, qp.ny
        self.qp, self.nU, self.nv = qp, nU, nv
        self.nr = nr = nU if qp.rate else 0  # rate rows
        self.no = no = Np * ny if qp.out else 0  # output rows per side
        self.A = np.ascontiguousarray(A)
        self.AU = np.ascontiguousarray(A[:, :nU])  # the rows on the moves (slacks at 0)
        self.H0 = np.zeros((nv, nv))
        self.H0[:nU, :nU] = 2 * law.H
        nth = law.layout.size
        # w -> [K θ; 2 F θ; the rows' bounds' part in w (the same for both sides)]
        Mw = np.zeros((2 * nU + nr + 2 * no, nth + nu))
        Mw[:nU, :nth] = law.K
        Mw[nU:2 * nU, :nth] = 2 * law.F
        if nr:
            Mw[2 * nU + np.arange(nu), nth + np.arange(nu)] = 1.0  # u(k-1) in the first move
        if no:
            k = 2 * nU + nr
            Mw[k:k + no, :nth] = -law.Gy
            Mw[k + no:k + 2 * no, :nth] = -law.Gy
        self.Mw = Mw
        self.Mv = None
        if fast is not None:
            S = np.zeros((nth + nu, fast.T.shape[1]))
            S[:nth] = fast.T
            S[nth + np.arange(nu), np.arange(fast.u1.start, fast.u1.stop)] = 1.0
            self.Mv = np.ascontiguousarray(Mw @ S)
            self.u1 = fast.u1
        m = nv + A.shape[0]
        self.hi, self.lo = np.empty(m), np.empty(m)
        self.hic, self.loc = np.empty(m - nv), np.empty(m - nv)
        self.f = np.zeros(nv)
        self.sense = np.zeros(m, dtype=np.int32)
        self._packed: bytes | None = None
        self._rho: float | None = None
        self.model: daqp.Model | None = None

    def _set_bounds(self, b: Bounds) -> None:
        """The constant parts of the bounds (and the slacks' weight in H and f)."""
        qp, nU, nv, nr, no = self.qp, self.nU, self.nv, self.nr, self.no
        Nc, Np = qp.Nc, qp.Np
        hi, lo, hic, loc = self.hi, self.lo, self.hic, self.loc
        hi[:nU], lo[:nU] = np.tile(b.u_max, Nc), np.tile(b.u_min, Nc)
        hi[nU:nv], lo[nU:nv] = np.inf, 0.0  # ε >= 0
        if nr:
            hic[:nr] = np.tile(b.du_max, Nc)
            loc[:nr] = -hic[:nr]
        if no:
            hic[nr:nr + no], loc[nr:nr + no] = np.tile(b.y_max, Np), -np.inf
            hic[nr + no:], loc[nr + no:] = np.inf, np.tile(b.y_min, Np)
            self.f[nU:] = b.rho
        if b.rho != self._rho or self.model is None:
            self._rho = b.rho
            H = self.H0.copy()
            if no:
                H[nU:, nU:] = 2 * b.rho * np.eye(nv - nU)
            self.H = H
            self.model = None  # set up again with the new Hessian

    def solve(self, z: np.ndarray, u1: np.ndarray, b: Bounds, packed: np.ndarray,
              check_start: bool) -> Solution:
        """The sample whose affine data is ``z`` (``Mw w`` or ``Mv v``)."""
        qp, nU, nv, no = self.qp, self.nU, self.nv, self.no
        key = packed.tobytes()
        if key != self._packed:
            self._packed = key
            self._set_bounds(b)
        f, hi, lo = self.f, self.hi, self.lo
        f[:nU] = z[nU:2 * nU]
        g = z[2 * nU:]
        np.add(self.hic, g, out=hi[nv:])
        np.add(self.loc, g, out=lo[nv:])
        if check_start:
            start = z[:nU]
            if not ((start > hi[:nU]).any() or (start < lo[:nU]).any()):
                if hi.size == nv:
                    return Solution(start, True, "unconstrained")
                rows = self.AU @ start
                if not ((rows > hi[nv:]).any() or (rows < lo[nv:]).any()):
                    return Solution(start, True, "unconstrained", (),
                                    np.zeros(nv - nU) if no else None)
        if self.model is None:
            self.model = daqp.Model()
            self.model.setup(self.H, f, self.A, hi, lo, self.sense)
        else:
            self.model.update(f=f, bupper=hi, blower=lo)
        x, _, flag, info = self.model.solve()
        if flag < 1 or not math.isfinite(x.sum()):  # (one number: a NaN or inf spreads)
            self.model = None  # the next sample starts afresh
            why = qp.infeasible(u1, b)
            if why:
                return Solution(np.tile(u1, qp.Nc), False, why)
            return Solution(x[:nU], False, _DAQP_FLAGS.get(flag, f"daqp's exit flag {flag}"))
        U = x[:nU]
        eps = x[nU:nv] if no else None
        lam = info["lam"]
        key = np.sign(lam).tobytes() + (eps.round(4).tobytes() if no else b"")
        if key != qp._last_flags:  # the words only when the active set changed
            qp._last_flags = key
            qp._last_active = self._words(lam, eps) if lam.any() or (
                no and (eps > 1e-7).any()) else ()
        return Solution(U, True, "solved", qp._last_active, eps)

    def _words(self, lam: np.ndarray, eps) -> tuple[str, ...]:
        qp, nU, nv, nr, no = self.qp, self.nU, self.nv, self.nr, self.no
        Nc, nu = qp.Nc, qp.nu
        upper = (lam[:nU] > 0).reshape(Nc, nu)
        lower = (lam[:nU] < 0).reshape(Nc, nu)
        rate = (lam[nv:nv + nr] != 0).reshape(Nc, nu) if nr else np.zeros((Nc, nu), bool)
        yu = yl = None
        if no:
            o0 = nv + nr
            yu = (lam[o0:o0 + no] > 0).reshape(qp.Np, qp.ny)
            yl = (lam[o0 + no:o0 + 2 * no] < 0).reshape(qp.Np, qp.ny)
        return qp._active(upper, lower, rate, eps, yu, yl)


#: daqp's exit flags below 1, in words.
_DAQP_FLAGS = {
    -1: "the bounds cannot all be met",
    -2: "the solver cycled",
    -3: "the problem is unbounded",
    -4: "the solver reached its iteration limit",
    -5: "the cost is not convex",
    -6: "the starting active set was overdetermined",
}
