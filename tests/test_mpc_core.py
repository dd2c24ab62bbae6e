"""The MPC numerics (controllers/mpc/core.py, qp.py) against independent references: the
printed gains of chapter 4, scipy's bounded least squares and SLSQP, the final-value theorem on
closed-loop matrices, and the disturbance and ramp claims of sections 4.3 and 4.5."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear, minimize
from vcl.controllers.mpc.core import VARIANTS, Law, Model, Variant, Weights
from vcl.controllers.mpc.qp import QP, Bounds

# The seed's CSTR at Ts = 1 min (4-97)-(4-99) and its disturbance (4-101).
A_CSTR = np.array([[0.2511, -3.368e-3, -7.056e-4], [11.06, 0.3296, -2.545], [0, 0, 1]])
B_CSTR = np.array([[-5.426e-3, 1.530e-5], [1.297, 0.1218], [0, -6.592e-2]])
D_CSTR = np.array([-1.762e-5, 7.784e-2, 6.592e-2])
# Rawlings plant C (4-106)-(4-108).
A_C = np.diag([0.5, 0.6, 0.5, 0.6])
B_C = np.array([[0.5, 0], [0, 0.4], [0.25, 0], [0, 0.6]])
C_C = np.array([[1.0, 1, 0, 0], [0, 0, 1, 1]])
INF = np.inf


def cstr_law(row: int, Np=10, Nc=3, **kw) -> Law:
    v = Variant.of_row(row)
    w = Weights.of([10, 0, 1], [0.5, 0.5], [10, 0, 1], [5, 0, 0.5])  # Example1.m
    return Law(Model(A_CSTR, B_CSTR, np.eye(3)), v, Np, Nc, w, Lx=0.2 * np.eye(3),
               Ld=0.1 * np.eye(3), Lp=0.03 * np.eye(3), **kw)


def simulate(law: Law, A, B, C, r, d=None, p=None, steps=400):
    """Closed loop on the discrete plant (A, B, C) with state and output disturbances; r, d, p
    are functions of the sample k. Returns the outputs (steps, ny)."""
    n, nu = B.shape
    x = np.zeros(n)
    mem = law.memory(x, np.zeros(nu), C @ x)
    ys = []
    for k in range(steps):
        y = C @ x + (p(k) if p else 0)
        preview = np.array([r(k + j) for j in range(1, law.Np + 1)])
        u = law.step(mem, y, r(k), preview, x_meas=x)
        ys.append(y)
        x = A @ x + B @ u + (d(k) if d else 0)
    return np.array(ys)


def test_table_order():
    assert len(VARIANTS) == 48 and len(set(VARIANTS)) == 48
    assert Variant.of_row(1) == Variant("I", "standard", "standard", "none")
    assert Variant.of_row(5) == Variant("I", "incremental", "standard", "standard")
    assert Variant.of_row(23) == Variant("II", "incremental", "incremental", "standard")
    assert Variant.of_row(34) == Variant("III", "incremental", "incremental", "none")
    assert Variant.of_row(39) == Variant("IV", "standard", "standard", "incremental")
    assert all(Variant.of_row(v.row) == v for v in VARIANTS)


def printed_method_I(A, B, C, Np, Nc, Q, R, S):
    """K_I and K_zI of (4-36), (4-37) with D_I of (4-25), C_I of (4-24), written from the
    printed equations (block rows j = 1..Np; the last column sums the held input)."""
    n, nu = B.shape
    ny = C.shape[0]
    DI = np.zeros((Np * ny, Nc * nu))
    for j in range(1, Np + 1):
        for i in range(1, Nc + 1):
            if i < Nc:
                if j >= i:
                    DI[(j - 1) * ny:j * ny, (i - 1) * nu:i * nu] = \
                        C @ np.linalg.matrix_power(A, j - i) @ B
            elif j >= Nc:
                DI[(j - 1) * ny:j * ny, (i - 1) * nu:i * nu] = sum(
                    C @ np.linalg.matrix_power(A, m) @ B for m in range(j - Nc + 1))
    CI = np.vstack([C @ np.linalg.matrix_power(A, j) for j in range(1, Np + 1)])
    NI = np.kron(np.tril(np.ones((Np, Np)), -1), np.eye(ny))
    MI = np.kron(np.ones((Np, 1)), np.eye(ny))
    Qa = np.kron(np.eye(Np), np.diag(Q))
    Sa = np.kron(np.eye(Np), np.diag(S))
    Ra = np.kron(np.diag([1.0] * (Nc - 1) + [Np - Nc]), np.diag(R))
    Kd = DI.T @ (NI.T @ Sa @ NI + Qa) @ DI + Ra
    KI = np.linalg.solve(Kd, DI.T @ Qa)
    KzI = np.linalg.solve(Kd, DI.T @ NI.T @ Sa)
    return CI, NI, MI, KI, KzI


def test_method_I_gains_are_the_printed_ones_and_the_final_value_theorem_holds():
    """Row 1 on the seed's CSTR: the law (4-35) built from the printed (4-24)-(4-37), closed
    around the plant with a 20 % input-gain mismatch as matrices; its steady state by the
    final-value theorem has no offset, and the simulated loop ends there."""
    Np, Nc = 10, 3
    Q, R, S = [10, 0, 1], [0.5, 0.5], [10, 0, 1]
    CI, NI, MI, KI, KzI = printed_method_I(A_CSTR, B_CSTR, np.eye(3), Np, Nc, Q, R, S)
    law = cstr_law(1, Np, Nc)
    th = np.random.default_rng(0).normal(size=law.layout.size)
    th[law.layout.slices["one"]] = 1.0
    s = law.layout.slices
    th[s["d"]] = th[s["p"]] = 0.0  # no estimator: d̂ = p̂ = 0 (the row's law has no such terms)
    rvec, x, z, r0, y = (th[s[k]] for k in ("r", "x", "z", "r0", "y"))
    U = (KI + KzI @ NI) @ (rvec - CI @ x) + KzI @ MI @ (z + r0 - y)
    assert np.allclose(law.K @ th, U, rtol=1e-9, atol=1e-12)

    # Closed loop [x; z] with u = K0 [r - C_I x] ... under constant r, d, p.
    n, nu = B_CSTR.shape
    Ku = (KI + KzI @ NI)[:nu]
    Kz = (KzI @ MI)[:nu]
    Bp = 1.2 * B_CSTR
    Kx = -Ku @ CI - Kz            # y(k) = x(k) + p
    Kr = Ku @ np.kron(np.ones((Np, 1)), np.eye(3)) + Kz
    Acl = np.block([[A_CSTR + Bp @ Kx, Bp @ Kz], [-np.eye(3), np.eye(3)]])
    r = np.array([0.2, 0.0, 0.2])
    pdist = np.array([0.01, 0.0, -0.02])
    w = np.concatenate([Bp @ (Kr @ r - Kz @ pdist) + D_CSTR, r - pdist])
    # The integral of the uncontrolled temperature (weights 0, as in 4.5) drives nothing and
    # integrates for ever (eigenvalue 1): leave it out.
    keep = [0, 1, 2, 3, 5]
    Acl, w = Acl[np.ix_(keep, keep)], w[keep]
    assert np.max(np.abs(np.linalg.eigvals(Acl))) < 1
    ss = np.linalg.solve(np.eye(5) - Acl, w)
    y_ss = ss[:3] + pdist
    assert y_ss[[0, 2]] == pytest.approx(r[[0, 2]], abs=1e-12)  # no offset on the weighted CVs
    ys = simulate(law, A_CSTR, Bp, np.eye(3), lambda k: r, d=lambda k: D_CSTR,
                  p=lambda k: pdist, steps=600)
    assert np.allclose(ys[-1], y_ss, atol=1e-8)


def closed_loop(law: Law, A, B, C):
    """The loop of `law` on (A, B, C) as matrices, found by stepping it from unit vectors
    (the law and the plant are affine), with constant r, d, p as inputs."""
    n, nu = B.shape
    ny = C.shape[0]
    fields = ("x", "x1", "u1", "u2", "y1", "y2", "d", "p", "z", "w")

    def one(state, r, d, p):
        x, memvec = state[:n], state[n:]
        mem = law.memory(np.zeros(n), np.zeros(nu), np.zeros(ny))
        k = 0
        for f in fields:
            size = getattr(mem, f).size
            setattr(mem, f, memvec[k:k + size].copy())
            k += size
        mem.started = True
        y = C @ x + p
        u = law.step(mem, y, r, np.tile(r, (law.Np, 1)), x_meas=x)
        xn = A @ x + B @ u + d
        return np.concatenate([xn, *(getattr(mem, f) for f in fields)])

    mem0 = law.memory(np.zeros(n), np.zeros(nu), np.zeros(ny))
    size = n + sum(getattr(mem0, f).size for f in fields)
    zero = one(np.zeros(size), np.zeros(ny), np.zeros(n), np.zeros(ny))
    Acl = np.column_stack([one(e, np.zeros(ny), np.zeros(n), np.zeros(ny)) - zero
                           for e in np.eye(size)])
    Bin = np.column_stack(
        [one(np.zeros(size), e[:ny], e[ny:ny + n], e[ny + n:]) - zero
         for e in np.eye(2 * ny + n)])
    return Acl, Bin, zero, one


@pytest.mark.parametrize("row", [1, 4, 10, 16, 22, 23, 28, 34, 37, 46])
def test_final_value_theorem_against_simulation(row):
    """For a sample of rows on plant C with a 20 % input-gain mismatch: the steady state the
    final-value theorem gives from the closed-loop matrices is where the simulation ends, and
    it has no offset to a step where Table 4-1 says 'step' or 'ramp'."""
    v = Variant.of_row(row)
    w = Weights.of([1, 1], [0.5, 0.5], [1, 1], [0.5, 0.5])
    law = Law(Model(A_C, B_C, C_C), v, 5, 4, w, Lx=0.5 * np.linalg.pinv(C_C),
              Ld=0.1 * np.linalg.pinv(C_C), Lp=0.1 * np.eye(2))
    Bp = 1.2 * B_C
    Acl, Bin, zero, _ = closed_loop(law, A_C, Bp, C_C)
    r = np.array([1.0, -0.5])
    inputs = np.concatenate([r, np.zeros(4), np.zeros(2)])
    rho = np.max(np.abs(np.linalg.eigvals(Acl)))
    # Memory entries that only copy others (u(k-2), y(k-2)...) and the integrating modes the
    # incremental forms bring make eigenvalue 1 possible: solve in the least-squares sense and
    # check the result is a fixed point.
    rhs = Bin @ inputs + zero
    ss = np.linalg.lstsq(np.eye(Acl.shape[0]) - Acl, rhs, rcond=None)[0]
    assert np.allclose(Acl @ ss + rhs, ss, atol=1e-9)
    ys = simulate(law, A_C, Bp, C_C, lambda k: r, steps=1500)
    assert rho < 1 + 1e-9
    y_ss = C_C @ ss[:4]
    assert np.allclose(ys[-1], y_ss, atol=1e-6)
    expected_offset_free = not (v.method == "II" and v.state == "standard")
    assert np.allclose(y_ss, r, atol=1e-8) == expected_offset_free


def test_method_I_rejects_a_step_disturbance_with_a_20_percent_gain_mismatch():
    """Figure 4-2's experiment on the seed's CSTR, with the plant's input gain 20 % above the
    model's: set-point steps, then the disturbance (4-101) at k = 175; no offset remains."""
    law = cstr_law(1)
    r = lambda k: np.array([0.0, 0, 0]) if k < 20 else np.array([0.2, 0, 0.2])  # noqa: E731
    d = lambda k: D_CSTR if k >= 175 else np.zeros(3)  # noqa: E731
    ys = simulate(law, A_CSTR, 1.2 * B_CSTR, np.eye(3), r, d=d, steps=500)
    assert abs(ys[170, 0] - 0.2) < 2e-3 and abs(ys[170, 2] - 0.2) < 1e-3  # settled before
    assert np.max(np.abs(ys[180:, 2] - 0.2)) > 1e-2  # the disturbance is felt...
    assert np.allclose(ys[-1, [0, 2]], 0.2, atol=1e-8)  # ...and rejected without offset


@pytest.mark.parametrize("row", [37, 39, 28, 34])
def test_methods_III_and_IV_follow_a_ramp(row):
    """Rows 37, 39 (method IV) and 28, 34 (method III, incremental state) on plant C with the
    weights of (4-110), (4-111): the tracking error of a ramp set point vanishes."""
    v = Variant.of_row(row)
    if v.method == "IV":
        w = Weights.of([1, 1], [0.5, 0.5], [1, 1], [0.5, 0.5])
    else:
        w = Weights.of([0.5, 0.5], [0.5, 0.5], [0.5, 0.3])
    law = Law(Model(A_C, B_C, C_C), v, 5, 4, w, Lx=0.5 * np.linalg.pinv(C_C),
              Ld=0.1 * np.linalg.pinv(C_C), Lp=0.1 * np.eye(2))
    slope = np.array([0.01, -0.02])
    ys = simulate(law, A_C, 1.2 * B_C, C_C, lambda k: slope * k, steps=2000)
    err = ys[-1] - slope * 1999
    assert np.max(np.abs(err)) < 1e-6
    # Method I only follows steps: the same ramp leaves a constant error.
    law1 = Law(Model(A_C, B_C, C_C), Variant.of_row(1), 5, 4,
               Weights.of([1, 1], [0.5, 0.5], [1, 1]))
    ys1 = simulate(law1, A_C, 1.2 * B_C, C_C, lambda k: slope * k, steps=2000)
    assert np.min(np.abs(ys1[-1] - slope * 1999)) > 1e-4


# ------------------------------------------------------------------ the QP
def _random_theta(law: Law, seed: int, scale: float = 1.0) -> np.ndarray:
    th = scale * np.random.default_rng(seed).normal(size=law.layout.size)
    th[law.layout.slices["one"]] = 1.0
    return th


@pytest.mark.parametrize("solver", ["daqp", "qpoases"])
def test_qp_without_active_bounds_is_the_closed_form_law(solver):
    law = cstr_law(1, Np=12, Nc=3)
    th = _random_theta(law, 1)
    b = Bounds(np.full(2, -1e3), np.full(2, 1e3), np.full(2, 1e3), np.full(3, -1e3),
               np.full(3, 1e3))
    sol = QP(law, b, solver).solve(th, np.zeros(2), b)
    assert sol.ok and sol.active == ()
    assert np.allclose(sol.U, law.K @ th, rtol=0, atol=1e-8)


@pytest.mark.parametrize("solver", ["daqp", "qpoases"])
def test_qp_with_input_bounds_against_scipy_lsq_linear(solver):
    """Box bounds only: the QP is a bounded linear least-squares problem, which scipy's
    lsq_linear solves independently."""
    law = cstr_law(1, Np=12, Nc=3)
    b = Bounds(np.array([-2.0, -0.05]), np.array([1.0, 0.05]), np.full(2, INF),
               np.full(3, -INF), np.full(3, INF))
    qp = QP(law, b, solver)
    active = 0
    for seed in range(5):
        th = _random_theta(law, seed, scale=3.0)
        ref = lsq_linear(law.Au, -law.Ath @ th, bounds=(np.tile(b.u_min, 3),
                                                       np.tile(b.u_max, 3)),
                         method="bvls", tol=1e-14)
        sol = qp.solve(th, np.zeros(2), b)
        assert sol.ok
        assert np.allclose(sol.U, ref.x, atol=1e-7), (seed, sol.U, ref.x)
        active += len(sol.active) > 0
    assert active >= 3  # the test exercises active bounds


def _slsqp(law: Law, b: Bounds, u1: np.ndarray, th: np.ndarray):
    """The same QP written for scipy's SLSQP: cost, its value at a point, the constraints."""
    nU = law.Nc * law.model.sizes[1]
    Np, ny = law.Np, law.model.sizes[2]
    E = np.kron(np.ones((Np, 1)), np.eye(ny))
    yf = law.Gy @ th
    base = np.zeros(nU)
    base[:u1.size] = u1
    du = np.tile(b.du_max, law.Nc)
    ymax, ymin = np.tile(b.y_max, Np), np.tile(b.y_min, Np)
    up, lo = np.isfinite(ymax), np.isfinite(ymin)

    def cost(v):
        res = law.Au @ v[:nU] + law.Ath @ th
        e = v[nU:]
        return res @ res + b.rho * (e @ e + e.sum())

    def grad(v):
        res = law.Au @ v[:nU] + law.Ath @ th
        return np.concatenate([2 * law.Au.T @ res, b.rho * (2 * v[nU:] + 1)])

    cons = [
        {"type": "ineq", "fun": lambda v: du - (law.D0 @ v[:nU] - base)},
        {"type": "ineq", "fun": lambda v: du + (law.D0 @ v[:nU] - base)},
        {"type": "ineq", "fun": lambda v: (ymax - yf - law.Phi @ v[:nU] + E @ v[nU:])[up]},
        {"type": "ineq", "fun": lambda v: (law.Phi @ v[:nU] + E @ v[nU:] + yf - ymin)[lo]},
    ]
    bnds = [(lo_, hi_) for lo_, hi_ in zip(np.tile(b.u_min, law.Nc), np.tile(b.u_max, law.Nc),
                                            strict=True)] + [(0, None)] * ny
    start = np.concatenate([np.tile(u1, law.Nc), np.ones(ny)])  # feasible: the slack covers
    ref = minimize(cost, start, method="SLSQP", jac=grad, bounds=bnds, constraints=cons,
                   options={"ftol": 1e-13, "maxiter": 2000})
    return ref, cost, cons


@pytest.mark.parametrize("solver", ["daqp", "qpoases"])
def test_qp_with_rates_and_soft_outputs_against_scipy_slsqp(solver):
    law = cstr_law(1, Np=12, Nc=3)
    b = Bounds(np.array([-2.0, -0.05]), np.array([1.0, 0.05]), np.array([0.5, 0.02]),
               np.array([-INF, -INF, -0.05]), np.array([0.05, INF, 0.05]), rho=50.0)
    qp = QP(law, b, solver)
    u1 = np.array([0.1, 0.0])
    for seed in range(3):
        th = _random_theta(law, 10 + seed, scale=0.3)
        ref, cost, cons = _slsqp(law, b, u1, th)
        # SLSQP may stop on "positive directional derivative" at this precision: its point must
        # be feasible, and the QP's no worse and the same to 1e-5.
        assert ref.status in (0, 8), ref.message
        assert all(np.all(c["fun"](ref.x) >= -1e-8) for c in cons)
        sol = qp.solve(th, u1, b)
        assert sol.ok
        assert cost(np.concatenate([sol.U, sol.slack])) <= ref.fun + 1e-8 * (1 + abs(ref.fun))
        assert np.allclose(sol.U, ref.x[:6], atol=1e-5), (sol.U, ref.x[:6])


def test_qp_infeasible_rates_are_said_in_plain_words():
    law = cstr_law(1)
    b = Bounds(np.array([-1.0, -1.0]), np.array([1.0, 1.0]), np.array([0.1, 0.1]),
               np.full(3, -INF), np.full(3, INF))
    sol = QP(law, b, "daqp", mv_names=("Tc", "F")).solve(_random_theta(law, 0),
                                                          np.array([3.0, 0.0]), b)
    assert not sol.ok and "Tc" in sol.status and "rate limit" in sol.status


@pytest.mark.parametrize(("solver", "options", "worst"), [
    ("daqp", None, 1e-10), ("qpoases", None, 1e-10), ("osqp", None, 1e-8),
    ("highs", None, 1e-8), ("proxqp", None, 1e-8),
    ("osqp", {"osqp": {"verbose": False}}, None),  # OSQP at its defaults
])
def test_solver_accuracy(solver, options, worst, monkeypatch):
    """Box-bounded problems against lsq_linear: the offered solvers with their options are
    exact; OSQP at its default tolerances is off by more than 1e-5 (docs/mpc.md)."""
    import vcl.controllers.mpc.qp as qpmod

    if options is not None:
        monkeypatch.setitem(qpmod.SOLVERS, solver, options)
    law = cstr_law(1, Np=12, Nc=3)
    b = Bounds(np.array([-2.0, -0.05]), np.array([1.0, 0.05]), np.full(2, INF),
               np.full(3, -INF), np.full(3, INF))
    qp = QP(law, b, solver)
    err = 0.0
    for seed in range(10):
        th = _random_theta(law, seed, scale=3.0)
        ref = lsq_linear(law.Au, -law.Ath @ th, bounds=(np.tile(b.u_min, 3),
                                                       np.tile(b.u_max, 3)),
                         method="bvls", tol=1e-14)
        err = max(err, float(np.max(np.abs(qp.solve(th, np.zeros(2), b).U - ref.x))))
    if worst is None:
        assert err > 1e-5
    else:
        assert err < worst


def test_fast_step_is_the_law_on_every_row():
    """The matrices of `fast_step` give the same MVs and memory as the law's own estimate,
    theta and advance, on every row, with affine model terms and random signals."""
    from vcl.controllers.mpc.core import fast_step

    rng = np.random.default_rng(0)
    C = np.eye(3)[[0, 2]]
    worst = 0.0
    for v in VARIANTS:
        law = Law(Model(A_CSTR, B_CSTR, C, c=rng.normal(size=3), e=rng.normal(size=2),
                        u_ref=rng.normal(size=2)), v, 12, 3,
                  Weights.of([1, 1], [0.5, 0.5], [1, 1], [0.5, 0.5]),
                  Lx=0.2 * np.linalg.pinv(C), Ld=0.1 * np.linalg.pinv(C), Lp=0.03 * np.eye(2))
        F = fast_step(law)
        x = rng.normal(size=3)
        mem = law.memory(x, rng.normal(size=2), C @ x + rng.normal(size=2))
        m = F.pack(mem)
        for _ in range(10):
            y, r, xm = rng.normal(size=2), rng.normal(size=(13, 2)), rng.normal(size=3)
            vv = np.concatenate([m, y, r.ravel(), xm, [1.0]])
            u_fast = F.KT @ vv
            u = law.step(mem, y, r[0], r[1:], x_meas=xm)
            m = F.N @ vv + F.Nu @ u_fast
            scale = 1 + np.max(np.abs(F.pack(mem)))
            worst = max(worst, np.max(np.abs(u - u_fast)) / scale,
                        np.max(np.abs(m - F.pack(mem))) / scale)
    assert worst < 1e-12


def test_printed_incremental_estimator_telescopes():
    """(4-91) as printed: d̂(k) = d̂(k-1) + Ld [Δy - C Δx̂] sums to d̂(0) + Ld [y(k-1) - y(-1)
    - C (x̂(k-1) - x̂(-1))], a plain observer (DESIGN.md section 4); the B.2 code's form
    integrates the standard innovation and does not."""
    C = np.eye(3)
    Ld = 0.1 * np.eye(3)
    rng = np.random.default_rng(3)
    for form, telescopes in (("printed", True), ("code", False)):
        law = Law(Model(A_CSTR, B_CSTR, C), Variant.of_row(3), 10, 3,
                  Weights.of([10, 0, 1], [0.5, 0.5], [10, 0, 1]), Lx=0.2 * C, Ld=Ld,
                  Lp=0.03 * C, estimator_form=form)
        mem = law.memory(np.zeros(3), np.zeros(2), np.zeros(3))
        y0, x0, d0 = mem.y1.copy(), mem.x.copy(), mem.d.copy()
        for _ in range(15):
            law.step(mem, rng.normal(size=3), np.zeros(3), np.zeros((10, 3)))
        # After the steps, mem.d = d̂(k) was formed from y(k-1) = mem.y2 and x̂(k-1) = mem.x1.
        closed = d0 + Ld @ (mem.y2 - y0 - C @ (mem.x1 - x0))
        assert np.allclose(mem.d, closed, atol=1e-12) == telescopes


def test_a_soft_output_bound_that_holds_is_named_with_its_step():
    """With a high price the soft bound holds exactly (an exact penalty): no slack, the bound
    active, named with the first step of the horizon where it binds; SLSQP on the problem with
    the bound hard agrees."""
    law = cstr_law(1, Np=12, Nc=3)
    b = Bounds(np.full(2, -INF), np.full(2, INF), np.full(2, 1e6),  # (SLSQP: no inf rates)
               np.full(3, -INF), np.array([INF, INF, 0.02]), rho=1e6)
    th = _random_theta(law, 3, scale=0.3)
    free = law.Phi @ (law.K @ th) + law.Gy @ th
    assert free.reshape(12, 3)[:, 2].max() > 0.03  # the unconstrained prediction breaks it
    sol = QP(law, b, "daqp", cv_names=("c", "T", "h")).solve(th, np.zeros(2), b)
    assert sol.ok and np.all(sol.slack < 1e-9)
    Y = (law.Phi @ sol.U + law.Gy @ th).reshape(12, 3)
    first = int(np.argmax(Y[:, 2] > 0.02 - 1e-7))
    assert f"h at its soft upper bound from step {first + 1} of the horizon" in sol.active
    # The same problem with the bound hard, in SLSQP (analytic gradients).
    rows = law.Phi[2::3]
    free_h = (law.Gy @ th)[2::3]

    def cost(U):
        res = law.Au @ U + law.Ath @ th
        return res @ res

    ref = minimize(cost, np.zeros(6), jac=lambda U: 2 * law.Au.T @ (law.Au @ U + law.Ath @ th),
                   method="SLSQP", constraints=[{"type": "ineq",
                                                 "fun": lambda U: 0.02 - free_h - rows @ U,
                                                 "jac": lambda U: -rows}],
                   options={"ftol": 1e-14, "maxiter": 1000})
    assert np.all(0.02 - free_h - rows @ ref.x >= -1e-9)
    assert cost(sol.U) <= ref.fun * (1 + 1e-9)
    np.testing.assert_allclose(sol.U, ref.x, atol=1e-5)
