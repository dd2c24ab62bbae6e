"""The constrained MPC sample as a QP through CasADi's conic interface.

Decision ``v = [U; ε]``: the Nc moves and one slack per CV for its soft output bounds.

    min  U' H U + 2 θ' F' U + ρ (ε' ε + Σ ε)
    s.t. u_min <= U <= u_max                              (hard, every move)
         |U_i - U_{i-1}| <= Δu_max, U_{-1} = u(k-1)       (hard, input rates)
         y_min - ε <= Φ U + Gy θ <= y_max + ε,  ε >= 0     (soft, every predicted output)

The Hessian and the constraint matrix depend on the law and the weights only; each sample
changes the gradient and the bounds. Rows and slacks exist only for the kinds of bound in use,
so an unbounded problem costs nothing beyond the closed-form law.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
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


@dataclass(frozen=True)
class Solution:
    U: np.ndarray
    ok: bool
    status: str
    #: Plain-words list of the bounds active at the solution ("F at its upper bound at move 1").
    active: tuple[str, ...] = ()
    slack: np.ndarray | None = None


class QP:
    """The QP of one `Law` and one set of bound kinds, solved by one conic plugin.

    The whole sample (gradient and bounds from θ, the solve) is one CasADi function, so a
    sample costs one call from Python: the conic interface's own argument handling costs more
    than the solve at this size.
    """

    def __init__(self, law: Law, bounds: Bounds, solver: str = "daqp",
                 mv_names: tuple[str, ...] = (), cv_names: tuple[str, ...] = ()) -> None:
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
        self._nv, self._nU = nv, nU
        self._last_flags: bytes | None = None
        self._last_active: tuple[str, ...] = ()

    @staticmethod
    def pack(b: Bounds) -> np.ndarray:
        return np.concatenate([b.u_min, b.u_max, b.du_max, b.y_min, b.y_max, [b.rho]])

    def solve(self, theta: np.ndarray, u1: np.ndarray, b: Bounds,
              packed: np.ndarray | None = None) -> Solution:
        nU, nv = self._nU, self._nv
        # Function.call skips __call__'s argument handling (keywords, single-output unpacking).
        out = self._fn.call([theta, u1, self.pack(b) if packed is None else packed])[0]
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
            self._last_active = self._active(flags, eps)
        return Solution(U, True, "solved", self._last_active, eps)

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

    def _active(self, flags: np.ndarray, eps) -> tuple[str, ...]:
        nu, Nc = self.nu, self.Nc
        upper, lower, rate = (flags[k * nu * Nc:(k + 1) * nu * Nc].reshape(Nc, nu) > 0.5
                              for k in range(3))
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
        return tuple(out)
