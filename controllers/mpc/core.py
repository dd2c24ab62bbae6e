"""Offset-free MPC numerics (seed chapter 4, Appendix B.2): the 48 variants of Table 4-1.

Pure NumPy, no framework: a `Law` is built from a discrete affine model, a `Variant` (method,
state equation, output equation, estimator), horizons and weights, and is stepped with numbers.

One predictor serves every variant. The seed writes four predictors ((4-22), (4-47), (4-62) and
the table's rows); each is the plain prediction

    x(k+j+1) = A x(k+j) + B u(k+j) + d_eff,    y(k+j) = C x(k+j) + p_eff,   x(k) = x̂(k)

with a constant state and output disturbance chosen by the forms:

* standard state equation: ``d_eff = d̂ + c`` (``c`` the model's affine term, ``d̂ = 0``
  without an estimator); incremental state equation (4-39)-(4-44): ``d_eff = x̂(k) - A x̂(k-1)
  - B u(k-1)``, which is exactly what iterating the incremental equation from ``x̂(k)`` and
  ``x̂(k-1)`` predicts (by induction: each step then satisfies the standard equation with it);
* standard output equation: ``p_eff = p̂ + e``; incremental output equation (4-46):
  ``p_eff = y(k) - C x̂(k)`` (the prediction starts from the measured output).

The decision variable is always the input sequence ``U = [u(k); ...; u(k+Nc-1)]``, held after
``Nc``; methods II and III weight its increments ``ΔU = Δ0 U - Δ1 u(k-1)`` (misprint 5 of
DESIGN.md: for II and III, R weighs Δu), which is the same problem as the seed's ΔU variable
(the map is one-to-one). Integral states (4-17) ``z(k+1) = z(k) + r(k) - y(k)`` and double
integral states (4-76) ``w(k+1) = w(k) + z(k)`` are predicted as (4-23), (4-81). The cost is a
sum of squares of residuals affine in ``U`` and in the information vector ``θ`` (`Layout`), so
the unconstrained law is ``U = K θ`` and the constrained one a QP (`controllers.mpc.qp`).

The estimators are those of the B.2.2 code, which produced Table 4-1: the standard one (4-13)-
(4-15) with ``u(k-1)`` (misprint 3) and the innovation ``y(k-1) - C x̂(k-1) - p̂(k-1)``; the
incremental one advances x̂ by (4-90) but updates d̂ and p̂ with that standard innovation. The
printed (4-91), (4-92), which use the incremental innovation for d̂ and p̂ too, are
``estimator_form="printed"``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["METHODS", "FORMS", "ESTIMATORS", "Variant", "VARIANTS", "Model", "Weights",
           "Layout", "Law", "Memory"]

METHODS = ("I", "II", "III", "IV")
FORMS = ("standard", "incremental")
ESTIMATORS = ("none", "standard", "incremental")
#: Table 4-1's order of (state, output) within a method.
_FORM_ORDER = (("standard", "standard"), ("incremental", "standard"),
               ("standard", "incremental"), ("incremental", "incremental"))


@dataclass(frozen=True)
class Variant:
    """One row of Table 4-1."""

    method: str
    state: str
    output: str
    estimator: str

    @property
    def row(self) -> int:
        """Row number in Table 4-1 (1-48)."""
        return VARIANTS.index(self) + 1

    @classmethod
    def of_row(cls, row: int) -> Variant:
        if not 1 <= row <= len(VARIANTS):
            raise ValueError(f"row must be 1 to {len(VARIANTS)}, not {row}")
        return VARIANTS[row - 1]

    @property
    def integral(self) -> bool:
        return self.method in ("I", "III", "IV")

    @property
    def velocity(self) -> bool:
        """R weighs Δu (methods II, III) rather than u."""
        return self.method in ("II", "III")

    def describe(self) -> str:
        return (f"row {self.row}: method {self.method}, {self.state} state equation, "
                f"{self.output} output equation, estimator {self.estimator}")


VARIANTS: tuple[Variant, ...] = tuple(
    Variant(m, s, o, e) for m in METHODS for s, o in _FORM_ORDER for e in ESTIMATORS)


@dataclass(frozen=True)
class Model:
    """Discrete affine model ``x+ = A x + B u + c``, ``y = C x + e`` (absolute units).

    ``u_ref`` is the input the u-weighting of methods I and IV pulls towards (the point the
    model was linearised at; 0 for a model in deviation variables).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    c: np.ndarray | None = None
    e: np.ndarray | None = None
    u_ref: np.ndarray | None = None

    def __post_init__(self) -> None:
        A, B, C = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (self.A, self.B, self.C))
        n, nu, ny = A.shape[0], B.shape[1], C.shape[0]
        if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n:
            raise ValueError(f"model shapes do not agree: A {A.shape}, B {B.shape}, C {C.shape}")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        for name, size in (("c", n), ("e", ny), ("u_ref", nu)):
            v = getattr(self, name)
            v = np.zeros(size) if v is None else np.asarray(v, dtype=float).ravel()
            if v.shape != (size,):
                raise ValueError(f"model {name} must have {size} entries")
            object.__setattr__(self, name, v)

    @property
    def sizes(self) -> tuple[int, int, int]:
        return self.A.shape[0], self.B.shape[1], self.C.shape[0]


@dataclass(frozen=True)
class Weights:
    """Diagonal weights: Q per CV (tracking), R per MV (u for I and IV, Δu for II and III),
    S per CV (integral states), W per CV (double integral states, method IV)."""

    Q: np.ndarray
    R: np.ndarray
    S: np.ndarray
    W: np.ndarray

    @classmethod
    def of(cls, Q, R, S=None, W=None) -> Weights:
        Q = np.asarray(Q, dtype=float).ravel()
        return cls(Q, np.asarray(R, dtype=float).ravel(),
                   np.zeros_like(Q) if S is None else np.asarray(S, dtype=float).ravel(),
                   np.zeros_like(Q) if W is None else np.asarray(W, dtype=float).ravel())


@dataclass(frozen=True)
class Layout:
    """Slices of the information vector θ the law is affine in:
    ``[x̂(k), x̂(k-1), u(k-1), y(k), d̂, p̂, z(k), w(k), r(k), r(k+1..k+Np), 1]``."""

    n: int
    nu: int
    ny: int
    Np: int

    def _edges(self) -> dict[str, slice]:
        sizes = (("x", self.n), ("x1", self.n), ("u1", self.nu), ("y", self.ny),
                 ("d", self.n), ("p", self.ny), ("z", self.ny), ("w", self.ny),
                 ("r0", self.ny), ("r", self.ny * self.Np), ("one", 1))
        out, k = {}, 0
        for name, size in sizes:
            out[name] = slice(k, k + size)
            k += size
        return out

    def __post_init__(self) -> None:
        object.__setattr__(self, "slices", self._edges())

    @property
    def size(self) -> int:
        return self.slices["one"].stop

    def zeros(self, rows: int) -> np.ndarray:
        return np.zeros((rows, self.size))


@dataclass
class Memory:
    """What the law remembers between samples (absolute units)."""

    x: np.ndarray  # x̂(k-1) once a sample is done: the estimate used at the last sample
    x1: np.ndarray  # x̂(k-2)
    u1: np.ndarray  # u(k-1)
    u2: np.ndarray  # u(k-2)
    y1: np.ndarray  # y(k-1)
    y2: np.ndarray  # y(k-2)
    d: np.ndarray
    p: np.ndarray
    z: np.ndarray
    w: np.ndarray
    started: bool = False

    def copy(self) -> Memory:
        return Memory(*(np.array(getattr(self, f)) for f in
                        ("x", "x1", "u1", "u2", "y1", "y2", "d", "p", "z", "w")), self.started)


@dataclass
class Law:
    """The MPC law of one variant for one model, horizon and weights.

    Attributes
    ----------
    Phi, Gy
        Predicted outputs ``y(k+1..k+Np) = Phi U + Gy θ``.
    H, F
        The cost is ``U' H U + 2 θ' F' U + const``.
    K
        The unconstrained optimum ``U = K θ`` (all Nc moves).
    """

    model: Model
    variant: Variant
    Np: int
    Nc: int
    weights: Weights
    Lx: np.ndarray | None = None
    Ld: np.ndarray | None = None
    Lp: np.ndarray | None = None
    estimator_form: str = "code"
    layout: Layout = field(init=False)

    def __post_init__(self) -> None:
        n, nu, ny = self.model.sizes
        if not 1 <= self.Nc <= self.Np:
            raise ValueError(f"the control horizon Nc ({self.Nc}) must lie in 1..Np ({self.Np})")
        if self.estimator_form not in ("code", "printed"):
            raise ValueError("estimator_form must be 'code' or 'printed'")
        w = self.weights
        for name, v, size in (("Q", w.Q, ny), ("R", w.R, nu), ("S", w.S, ny), ("W", w.W, ny)):
            if v.shape != (size,) or np.any(v < 0) or not np.all(np.isfinite(v)):
                raise ValueError(f"weight {name} must be {size} non-negative numbers")
        self.layout = Layout(n, nu, ny, self.Np)
        Cp = np.linalg.pinv(self.model.C)
        self.Lx = 0.5 * Cp if self.Lx is None else np.asarray(self.Lx, dtype=float)
        self.Ld = np.zeros((n, ny)) if self.Ld is None else np.asarray(self.Ld, dtype=float)
        self.Lp = np.zeros((ny, ny)) if self.Lp is None else np.asarray(self.Lp, dtype=float)
        self._build()

    # ------------------------------------------------------------------ prediction and cost
    def _build(self) -> None:
        m, v, lay = self.model, self.variant, self.layout
        A, B, C = m.A, m.B, m.C
        n, nu, ny = m.sizes
        Np, Nc = self.Np, self.Nc
        s = lay.slices
        # d_eff and p_eff as rows acting on θ.
        Td = lay.zeros(n)
        if v.state == "standard":
            Td[:, s["d"]] = np.eye(n)
            Td[:, s["one"]] = m.c[:, None]
        else:
            Td[:, s["x"]] = np.eye(n)
            Td[:, s["x1"]] = -A
            Td[:, s["u1"]] = -B
        Tp = lay.zeros(ny)
        if v.output == "standard":
            Tp[:, s["p"]] = np.eye(ny)
            Tp[:, s["one"]] = m.e[:, None]
        else:
            Tp[:, s["y"]] = np.eye(ny)
            Tp[:, s["x"]] = -C
        # x(k+j) = Xth θ + Xu U, j = 1..Np.
        Xth = lay.zeros(n)
        Xth[:, s["x"]] = np.eye(n)
        Xu = np.zeros((n, Nc * nu))
        Phi = np.zeros((Np * ny, Nc * nu))
        Gy = lay.zeros(Np * ny)
        for j in range(Np):
            blk = min(j, Nc - 1)
            Xth = A @ Xth + Td
            Xu = A @ Xu
            Xu[:, blk * nu:(blk + 1) * nu] += B
            Phi[j * ny:(j + 1) * ny] = C @ Xu
            Gy[j * ny:(j + 1) * ny] = C @ Xth + Tp
        self.Phi, self.Gy = Phi, Gy
        # Predicted set points and the residuals of the cost.
        Rsel = lay.zeros(Np * ny)
        Rsel[:, s["r"]] = np.eye(Np * ny)
        Nmat = np.kron(np.tril(np.ones((Np, Np)), -1), np.eye(ny))
        Mmat = np.kron(np.ones((Np, 1)), np.eye(ny))
        w = self.weights
        blocks_u, blocks_th = [], []
        q = np.tile(np.sqrt(w.Q), Np)
        blocks_u.append(-q[:, None] * Phi)
        blocks_th.append(q[:, None] * (Rsel - Gy))
        # z = M (z(k) + r(k) - y(k)) + N (r - y)
        z0 = lay.zeros(ny)
        z0[:, s["z"]] = np.eye(ny)
        z0[:, s["r0"]] = np.eye(ny)
        z0[:, s["y"]] = -np.eye(ny)
        Zth = Mmat @ z0 + Nmat @ (Rsel - Gy)
        Zu = -Nmat @ Phi
        if v.integral and np.any(w.S > 0):
            sq = np.tile(np.sqrt(w.S), Np)
            blocks_u.append(sq[:, None] * Zu)
            blocks_th.append(sq[:, None] * Zth)
        if v.method == "IV" and np.any(w.W > 0):
            w0 = lay.zeros(ny)
            w0[:, s["w"]] = np.eye(ny)
            w0[:, s["z"]] = np.eye(ny)
            Wth = Mmat @ w0 + Nmat @ Zth
            Wu = Nmat @ Zu
            sw = np.tile(np.sqrt(w.W), Np)
            blocks_u.append(sw[:, None] * Wu)
            blocks_th.append(sw[:, None] * Wth)
        # Input weight: R_a = diag(R, ..., R, R max(Np - Nc, 1)) as printed in (4-33) (the last
        # move is held over the rest of the horizon).
        scale = np.ones(Nc)
        scale[-1] = max(Np - Nc, 1)
        r_diag = np.sqrt(np.kron(scale, w.R))
        D0 = np.eye(Nc * nu) - np.eye(Nc * nu, k=-nu)  # Δ0 of (4-52)
        if v.velocity:
            Ru = D0
            Rth = lay.zeros(Nc * nu)
            Rth[:nu, s["u1"]] = -np.eye(nu)
        else:
            Ru = np.eye(Nc * nu)
            Rth = lay.zeros(Nc * nu)
            Rth[:, s["one"]] = -np.tile(m.u_ref, Nc)[:, None]
        blocks_u.append(r_diag[:, None] * Ru)
        blocks_th.append(r_diag[:, None] * Rth)
        Au, Ath = np.vstack(blocks_u), np.vstack(blocks_th)
        self.Au, self.Ath = Au, Ath  # the cost is |Au U + Ath θ|²
        self.H = Au.T @ Au
        self.F = Au.T @ Ath
        self.D0 = D0
        try:
            self.K = -np.linalg.solve(self.H, self.F)
        except np.linalg.LinAlgError:
            raise ValueError("the MPC cost has no unique minimum with these weights (give "
                             "every MV a positive R or weight enough CVs)") from None
        if not np.all(np.isfinite(self.K)) or np.linalg.cond(self.H) > 1e14:
            raise ValueError("the MPC cost is singular with these weights (give every MV a "
                             "positive R or weight enough CVs)")
        self.K0 = np.ascontiguousarray(self.K[:nu])

    # ------------------------------------------------------------------ running
    def memory(self, x: np.ndarray, u: np.ndarray, y: np.ndarray) -> Memory:
        """Memory for a bumpless start: at rest at the state ``x``, with ``u`` applied and
        ``y`` measured; the disturbance estimate explains the present output."""
        n, nu, ny = self.model.sizes
        x = np.asarray(x, dtype=float).ravel()
        u = np.asarray(u, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
        m = self.model
        p = y - m.C @ x - m.e
        return Memory(x.copy(), x.copy(), u.copy(), u.copy(), y.copy(), y.copy(),
                      np.zeros(n), p if self.variant.estimator != "none" else np.zeros(ny),
                      np.zeros(ny), np.zeros(ny))

    def estimate(self, mem: Memory, x_meas: np.ndarray | None) -> tuple[np.ndarray, ...]:
        """``(x̂(k), d̂(k), p̂(k))`` from the memory of the last sample (B.2.2's estimators)."""
        m, est = self.model, self.variant.estimator
        if est == "none":
            if x_meas is None:
                raise ValueError("the estimator 'none' needs the plant state")
            n, _, ny = m.sizes
            return np.asarray(x_meas, dtype=float), np.zeros(n), np.zeros(ny)
        A, B, C = m.A, m.B, m.C
        innov = mem.y1 - C @ mem.x - m.e - mem.p
        if est == "standard":
            x = A @ mem.x + B @ mem.u1 + m.c + mem.d + self.Lx @ innov
        else:
            dinnov = mem.y1 - mem.y2 - C @ mem.x + C @ mem.x1
            x = mem.x + A @ (mem.x - mem.x1) + B @ (mem.u1 - mem.u2) + self.Lx @ dinnov
            if self.estimator_form == "printed":
                innov = dinnov
        return x, mem.d + self.Ld @ innov, mem.p + self.Lp @ innov

    def theta(self, mem: Memory, xhat: np.ndarray, dhat: np.ndarray, phat: np.ndarray,
              y: np.ndarray, r0: np.ndarray, r: np.ndarray) -> np.ndarray:
        """The information vector; ``r`` holds r(k+1..k+Np) row by row (Np, ny)."""
        return np.concatenate([xhat, mem.x, mem.u1, y, dhat, phat, mem.z, mem.w, r0,
                               np.asarray(r, dtype=float).ravel(), (1.0,)])

    def advance(self, mem: Memory, xhat, dhat, phat, y, r0, u) -> None:
        """Store this sample in the memory once ``u`` is chosen."""
        # Only the integrals a method uses are kept: an unused one would integrate an offset
        # for ever.
        if self.variant.method == "IV":
            mem.w = mem.w + mem.z
        if self.variant.integral:
            mem.z = mem.z + r0 - y
        mem.x1, mem.x = mem.x, xhat
        mem.u2, mem.u1 = mem.u1, np.asarray(u, dtype=float).copy()
        mem.y2, mem.y1 = mem.y1, np.asarray(y, dtype=float).copy()
        mem.d, mem.p = dhat, phat
        mem.started = True

    def step(self, mem: Memory, y, r0, r, x_meas=None) -> np.ndarray:
        """One unconstrained sample: the MVs ``u(k)`` (the memory is advanced)."""
        xhat, dhat, phat = self.estimate(mem, x_meas)
        th = self.theta(mem, xhat, dhat, phat, y, r0, r)
        u = self.K0 @ th
        self.advance(mem, xhat, dhat, phat, y, r0, u)
        return u


_MEMORY = ("x", "x1", "u1", "u2", "y1", "y2", "d", "p", "z", "w")


@dataclass(frozen=True)
class FastStep:
    """One sample of a `Law` as matrices: the estimator, θ and the memory's advance are affine
    in ``v = [memory; y(k); r(k); r(k+1..k+Np); x(k); 1]`` (and the memory in the chosen u):

        θ = T v,    u = KT v (no bound),    memory(k+1) = N v + Nu u.

    Found by running the law's own `Law.estimate`, `Law.theta` and `Law.advance` on unit
    vectors, so it is the same arithmetic, in two or three products instead of dozens of small
    NumPy calls (a sample in microseconds)."""

    T: np.ndarray
    KT: np.ndarray
    N: np.ndarray
    Nu: np.ndarray
    sizes: tuple[int, ...]
    nm: int
    u1: slice

    def pack(self, mem: Memory) -> np.ndarray:
        return np.concatenate([getattr(mem, f) for f in _MEMORY])

    def unpack(self, m: np.ndarray, mem: Memory) -> Memory:
        k = 0
        for f, size in zip(_MEMORY, self.sizes, strict=True):
            setattr(mem, f, m[k:k + size].copy())
            k += size
        mem.started = True
        return mem


def fast_step(law: Law) -> FastStep:
    """The `FastStep` of ``law`` (some milliseconds; once per law)."""
    n, nu, ny = law.model.sizes
    proto = law.memory(np.zeros(n), np.zeros(nu), np.zeros(ny))
    sizes = tuple(getattr(proto, f).size for f in _MEMORY)
    nm = sum(sizes)
    starts = np.cumsum((0,) + sizes)
    u1 = slice(int(starts[2]), int(starts[3]))
    nw = ny + ny + law.Np * ny + n
    nv = nm + nw + 1
    packer = FastStep(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0), sizes, nm, u1)

    def run(v: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mem = packer.unpack(v[:nm], law.memory(np.zeros(n), np.zeros(nu), np.zeros(ny)))
        w = v[nm:nm + nw]
        y, r0 = w[:ny], w[ny:2 * ny]
        rows = w[2 * ny:2 * ny + law.Np * ny].reshape(law.Np, ny)
        x = w[2 * ny + law.Np * ny:]
        one = v[-1]
        # The constant terms of the model scale with the last entry ("1"), so that a probe of
        # any other entry with it at 0 sees the linear part alone.
        saved = law.model
        if one != 1.0:
            object.__setattr__(law, "model", Model(saved.A, saved.B, saved.C, saved.c * one,
                                                   saved.e * one, saved.u_ref * one))
        try:
            xhat, dhat, phat = law.estimate(mem, x)
            th = law.theta(mem, xhat, dhat, phat, y, r0, rows)
            th[law.layout.slices["one"]] = one
            law.advance(mem, xhat, dhat, phat, y, r0, u)
        finally:
            object.__setattr__(law, "model", saved)
        return th, packer.pack(mem)

    eye = np.eye(nv)
    zero_u = np.zeros(nu)
    cols = [run(eye[:, j], zero_u) for j in range(nv)]
    T = np.column_stack([c[0] for c in cols])
    N = np.column_stack([c[1] for c in cols])
    zero_v = np.zeros(nv)
    Nu = np.column_stack([run(zero_v, e)[1] for e in np.eye(nu)])
    return FastStep(T, law.K0 @ T, N, Nu, sizes, nm, u1)
