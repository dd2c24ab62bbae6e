"""The system the Analysis tab studies: the plant alone (Manual) or the closed loop (Auto).

Everything here is built with python-control from the plant's linear model (``G``: from the MVs
the controller drives to every plant output) and the controller's linear model (``K``: from
``[r (CVs); y (all outputs)]`` to the MVs, `vcl.Controller.linear_model`). Any linear
controller is closed the same way, by one interconnection (`interconnect`): a decentralised PID
is the case of a block-diagonal ``K`` acting on ``r - y_cv``, an LQR a full one.

Three representations are kept, each used where it is exact:

* **rational** (``model``, ``loop``): state space without dead time, or with the dead time
  replaced by a Padé approximation (continuous) or by ``z^-N`` (discrete). Poles, zeros, the
  displayed transfer function and the root locus come from it.
* **frequency** (`LoopSystem.frequency`): ``G(jw) e^{-jw theta}`` with the exact delay, closed with
  ``K(jw)`` frequency by frequency; Bode, Nyquist, Nichols, bandwidth and margins come from it.
* **time** (`LoopSystem.step`): the exact delayed step response; in closed loop with a dead time
  the delay-differential loop is propagated sample by sample (`_delay_loop_step`).

In Auto the loop transfer function of the displayed loop is the one seen at its MV with every
other MV's loop closed: ``L_j = -(M_jj + M_jo (I - M_oo)^{-1} M_oj)``, ``M = K_y G``, so
``1 + L_j = 0`` gives the poles of the whole multiloop system and its root locus runs through
them at the present gain (for a decentralised controller, ``L_j = C g_jj^eff``: sequential loop
closing).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np
import scipy.linalg

__all__ = ["LoopSystem", "PADE_ORDER", "build_loop", "element", "interconnect", "pade_ss",
           "visible_poles"]

#: Order of the Padé approximation of a dead time, used for poles, zeros and the root locus only.
PADE_ORDER = 4

#: Most samples of the exact-delay closed-loop step grid; beyond it the Padé model is used.
MAX_DELAY_SAMPLES = 20_000


def element(sys: control.StateSpace, i: int, j: int) -> control.StateSpace:
    """SISO state space from input ``j`` to output ``i`` (states kept, possibly hidden)."""
    return control.ss(sys.A, sys.B[:, [j]], sys.C[[i], :], sys.D[[i]][:, [j]], sys.dt)


def _diag(sys: control.StateSpace, n: int) -> control.StateSpace:
    """Block-diagonal ``n`` copies of a SISO system."""
    return control.append(*([sys] * n)) if n > 1 else sys


def _selection(rows: list[int], n: int) -> np.ndarray:
    S = np.zeros((len(rows), n))
    S[np.arange(len(rows)), rows] = 1.0
    return S



def interconnect(G: control.StateSpace, K: control.StateSpace, cv_rows: list[int],
                 open_input: int | None = None) -> control.StateSpace:
    """Close ``u = K [r; y]``, ``y = G u``: from ``r`` to ``y_cv`` (``cv_rows`` of y).

    With ``open_input = j`` the loop is broken at MV ``j``: the plant's input ``j`` is an extra
    input ``v`` and the controller's output ``j`` an extra output ``w``; then ``-w/v`` is the
    loop transfer function at that MV with every other loop closed. Exact algebra on the
    matrices (the D terms included), as python-control's ``interconnect`` would do by names.
    """
    Ap, Bp, Cp, Dp = (np.asarray(M, dtype=float) for M in (G.A, G.B, G.C, G.D))
    Ak, Bk, Ck, Dk = (np.asarray(M, dtype=float) for M in (K.A, K.B, K.C, K.D))
    ncv, ny, m = len(cv_rows), Cp.shape[0], Bp.shape[1]
    Bkr, Bky, Dkr, Dky = Bk[:, :ncv], Bk[:, ncv:], Dk[:, :ncv], Dk[:, ncv:]
    npl, nk = Ap.shape[0], Ak.shape[0]
    sigma = np.eye(m)
    ej = np.zeros((m, 1 if open_input is not None else 0))
    if open_input is not None:
        sigma[open_input, open_input] = 0.0
        ej[open_input, 0] = 1.0
    # up = sigma uk + ej v;  uk = Ck xk + Dkr r + Dky (Cp xp + Dp up)
    E = np.linalg.inv(np.eye(m) - Dky @ Dp @ sigma)
    Cu = E @ np.hstack([Dky @ Cp, Ck])             # uk = Cu x + Dur r + Duv v, x = [xp; xk]
    Dur, Duv = E @ Dkr, E @ Dky @ Dp @ ej
    Cup, Durp, Duvp = sigma @ Cu, sigma @ Dur, sigma @ Duv + ej   # the plant's input up
    Cy = np.hstack([Cp, np.zeros((ny, nk))]) + Dp @ Cup
    Dyr, Dyv = Dp @ Durp, Dp @ Duvp
    A = np.zeros((npl + nk, npl + nk))
    A[:npl] = np.hstack([Ap, np.zeros((npl, nk))]) + Bp @ Cup
    A[npl:] = np.hstack([np.zeros((nk, npl)), Ak]) + Bky @ Cy
    B = np.vstack([np.hstack([Bp @ Durp, Bp @ Duvp]),
                   np.hstack([Bkr + Bky @ Dyr, Bky @ Dyv])])
    S = _selection(cv_rows, ny)
    C = S @ Cy
    D = np.hstack([S @ Dyr, S @ Dyv])
    if open_input is not None:
        C = np.vstack([C, Cu[[open_input]]])
        D = np.vstack([D, np.hstack([Dur[[open_input]], Duv[[open_input]]])])
    return control.ss(A, B, C, D, G.dt)


def pade_ss(theta: float, order: int = PADE_ORDER) -> control.StateSpace:
    """Well-scaled state space of the Padé approximation of ``e^{-theta s}``.

    The companion form of ``pade(theta)`` has coefficients up to ``theta^-order`` (1.7e15 at
    theta = 1 ms), which ruins every eigenvector computed from it. The approximant of a unit
    delay is realised and balanced once; ``s -> theta s`` then scales ``A`` by ``1/theta`` and
    ``B``, ``C`` by ``1/sqrt(theta)`` each, so the entries stay of the order of the poles.
    """
    num, den = control.pade(1.0, order)
    P1 = control.ss(control.tf(num, den))
    A, B, C, D = _balanced(np.asarray(P1.A), np.asarray(P1.B), np.asarray(P1.C),
                           np.asarray(P1.D))
    r = np.sqrt(theta)
    return control.ss(A / theta, B / r, C / r, D)


def _balanced(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Diagonal similarity (and input/output) scaling that balances the system matrix
    ``[[A, B], [C, D]]`` (LAPACK gebal, no permutation); the transfer function is unchanged."""
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    k = max(m, p)
    M = np.zeros((n + k, n + k))
    M[:n, :n], M[:n, n:n + m], M[n:n + p, :n] = A, B, C
    _, (sc, _) = scipy.linalg.matrix_balance(M, permute=False, separate=True)
    sx, su, sy = sc[:n], sc[n:n + m], sc[n:n + p]
    return (A * sx[None, :] / sx[:, None], B * su[None, :] / sx[:, None],
            C * sx[None, :] / sy[:, None], D * su[None, :] / sy[:, None])


def visible_poles(sys: control.StateSpace, rtol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Poles split into those seen from the inputs to the outputs and the hidden ones.

    A mode is hidden when its right eigenvector is not seen by ``C`` (unobservable: the rotor
    angle from the speed) or its left eigenvector is not reached by ``B`` (uncontrollable).
    Only modes hidden by the structure (to round-off) are removed. The test is made on the
    balanced realisation: in badly scaled coordinates (a Padé approximation of a short dead
    time in series with a slow plant) a perfectly visible mode looks hidden.
    """
    A, B, C = np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)
    if A.shape[0] == 0:
        return np.zeros(0, complex), np.zeros(0, complex)
    A, B, C, _ = _balanced(A, B, C, np.asarray(sys.D))
    lam, W, V = scipy.linalg.eig(A, left=True, right=True)
    nb, nc = max(np.linalg.norm(B), 1e-300), max(np.linalg.norm(C), 1e-300)
    seen, hidden = [], []
    for k, p in enumerate(lam):
        v = V[:, k] / np.linalg.norm(V[:, k])
        w = W[:, k] / np.linalg.norm(W[:, k])
        obs = np.linalg.norm(C @ v) / nc
        ctr = np.linalg.norm(w.conj() @ B) / nb
        (hidden if min(obs, ctr) < rtol else seen).append(p)
    return np.array(seen, dtype=complex), np.array(hidden, dtype=complex)


@dataclass
class LoopSystem:
    """The analysed system for one configuration (see the module docstring).

    Attributes
    ----------
    closed
        True in Auto (closed loop from set point to PV).
    display
        Index of the CV shown; ``mv`` the index of the MV it is paired with (for the plant's
        element and the loop transfer function). Poles are those of all loops.
    dt
        0 for continuous time, else the controller's sample time.
    theta
        Plant dead time in seconds; ``delay_steps`` is it in samples in discrete time.
    G
        Continuous plant from the controller's MVs to every output, without dead time.
    cv_rows
        Rows of ``G`` that are the CVs.
    model
        Rational analysed system (all loops): the plant from the MVs to the CVs, or the closed
        loop r -> y_cv.
    H
        SISO rational element shown (``model`` from the display MV / set point to its CV).
    loop
        Rational loop transfer function of the displayed loop (Auto), or None.
    K
        The controller ``[r; y] -> u`` (`vcl.Controller.linear_model`), or None.
    """

    closed: bool
    display: int
    mv: int
    dt: float
    theta: float
    delay_steps: int
    pade_order: int | None
    G: control.StateSpace
    cv_rows: list[int]
    model: control.StateSpace
    H: control.StateSpace
    loop: control.StateSpace | None
    K: control.StateSpace | None
    notes: list[str] = field(default_factory=list)
    #: Largest ``|(K_y G)_ik(jw)|`` seen by `frequency`: the size the loop transfer function
    #: would have without cancellations (to tell a loop gain from round-off).
    loop_scale: float | None = None

    @property
    def discrete(self) -> bool:
        return self.dt > 0

    @property
    def n(self) -> int:
        return self.G.ninputs

    @property
    def cv_row(self) -> int:
        """The plant output that is the displayed CV."""
        return self.cv_rows[self.display]

    # ---------------------------------------------------------------- frequency responses
    def _plant_jw(self, omega: np.ndarray) -> np.ndarray:
        """Plant frequency response with the exact delay, shape (n_omega, ny, nu)."""
        if self.discrete:
            g = self._Gd(omega)
        else:
            g = np.asarray(self.G(1j * omega, squeeze=False)) * np.exp(-1j * omega * self.theta)
        return np.moveaxis(g, -1, 0)

    def _Gd(self, omega: np.ndarray) -> np.ndarray:
        Gd = self.G if self.G.dt else control.c2d(self.G, self.dt, "zoh")  # a discrete plant
        z = np.exp(1j * omega * self.dt)
        return np.asarray(Gd(z, squeeze=False)) * z ** (-self.delay_steps)

    def frequency(self, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Exact ``H(jw)`` of the displayed element and the loop ``L(jw)`` (None in Manual)."""
        Gjw = self._plant_jw(omega)
        j, c = self.mv, self.cv_row
        if not self.closed or self.K is None:
            return Gjw[:, c, j], None
        var = np.exp(1j * omega * self.dt) if self.discrete else 1j * omega
        Kjw = np.moveaxis(np.asarray(self.K(var, squeeze=False)), -1, 0)
        ncv = len(self.cv_rows)
        Kr, Ky = Kjw[:, :, :ncv], Kjw[:, :, ncv:]
        M = Ky @ Gjw  # u -> u around the loop (positive feedback convention)
        self.loop_scale = float(np.max(np.abs(M))) if M.size else 0.0
        eye = np.eye(self.n)[None]
        U = np.linalg.solve(eye - M, Kr)  # r -> u
        T = (Gjw @ U)[:, c, self.display]
        o = [k for k in range(self.n) if k != j]
        Mjj = M[:, j, j]
        if o:
            Mjo, Moj, Moo = M[:, [j]][:, :, o], M[:, o][:, :, [j]], M[:, o][:, :, o]
            Mjj = Mjj + (Mjo @ np.linalg.solve(np.eye(len(o))[None] - Moo, Moj))[:, 0, 0]
        return T, -Mjj

    # ---------------------------------------------------------------- step response
    def step(self, t_end: float, points: int = 600) -> tuple[np.ndarray, np.ndarray]:
        """Unit-step response of the displayed element (exact dead time) on ``[0, t_end]``."""
        if self.discrete:
            k = max(2, min(int(np.ceil(t_end / self.dt)), 4000))
            T = np.arange(k + 1) * self.dt
            return T, _step_y(self.H, T)
        if self.theta <= 0:
            return _refined_step(self.H, t_end, points)
        if not self.closed:
            # Open loop: the delay-free response shifted by theta is exact.
            T, y = _refined_step(element(self.G, self.cv_row, self.mv), t_end - self.theta,
                                 points)
            return np.concatenate([[0.0], T + self.theta]), np.concatenate([[0.0], y])
        return self._closed_step_with_delay(t_end)

    def _closed_step_with_delay(self, t_end: float) -> tuple[np.ndarray, np.ndarray]:
        """Closed loop with the dead time as an exact shift of N samples of h = theta/N; between
        samples the delayed MV is taken as linear (see `_delay_loop_step`), which the note says
        together with the size of that approximation, measured by halving N."""
        # Even, so that the grid of N/2 (the error estimate) shares every second sample.
        n_delay = 2 * int(min(200, max(10, np.ceil(self.theta / (t_end / 3000) / 2))))
        ts = self.theta / n_delay
        if t_end / ts > MAX_DELAY_SAMPLES:
            # theta is tiny beside the response's time scale: the exact grid would need
            # millions of samples, while the Padé model is then exact to plot scale.
            T, y = _refined_step(self.H, t_end, 600)
            self.notes.append(f"closed-loop step response with the Padé approximation of the "
                              f"dead time (θ = {self.theta:g} s is under 1/"
                              f"{MAX_DELAY_SAMPLES // n_delay} of the {t_end:.3g} s horizon)")
            return T, y
        steps = int(np.ceil(t_end / ts))
        y = _delay_loop_step(self.K, self.G, n_delay, ts, steps, self.display, self.cv_rows)
        coarse = _delay_loop_step(self.K, self.G, n_delay // 2, 2 * ts, steps // 2,
                                  self.display, self.cv_rows)
        scale = max(float(np.max(np.abs(y))), 1e-300)
        change = float(np.max(np.abs(y[: 2 * coarse.size: 2] - coarse))) / scale
        self.notes.append(
            f"closed-loop step response of the delay-differential loop: the dead time is an "
            f"exact shift of {n_delay} samples of {ts:.3g} s, and between samples the delayed "
            f"MV is interpolated linearly (exact for a piecewise-linear MV, otherwise an error "
            f"of order h²: halving the samples changes the response by {change:.1g} of its "
            f"largest value)")
        T = np.arange(steps + 1) * ts
        stride = max(1, len(T) // 3000)
        return T[::stride], y[::stride]


def _delay_loop_matrices(K: control.StateSpace, G: control.StateSpace, ncv: int
                         ) -> tuple[np.ndarray, ...]:
    """The loop u = K [r; y], y = G w, w(t) = u(t - theta) as z' = A z + Bw w + Br r,
    u = Cu z + Dur r + Duw w, y = Cy z + Dy w, with z = (controller states, plant states)."""
    Ak, Bk, Ck, Dk = (np.asarray(M, dtype=float) for M in (K.A, K.B, K.C, K.D))
    Ap, Bp, Cp, Dp = (np.asarray(M, dtype=float) for M in (G.A, G.B, G.C, G.D))
    Bkr, Bky, Dkr, Dky = Bk[:, :ncv], Bk[:, ncv:], Dk[:, :ncv], Dk[:, ncv:]
    nk, npl = Ak.shape[0], Ap.shape[0]
    A = np.block([[Ak, Bky @ Cp], [np.zeros((npl, nk)), Ap]])
    Bw = np.vstack([Bky @ Dp, Bp])
    Br = np.vstack([Bkr, np.zeros((npl, ncv))])
    Cy = np.hstack([np.zeros((Cp.shape[0], nk)), Cp])
    return A, Bw, Br, np.hstack([Ck, Dky @ Cp]), Dkr, Dky @ Dp, Cy, Dp


def exact_delay_poles(ls: LoopSystem, guesses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roots of the closed loop's exact characteristic equation, from the Padé model's poles.

    With the dead time exact the poles are the roots of det M(s) = 0,
    M(s) = sI - A - Bw Q(s) Cu, Q(s) = e^{-theta s} (I - e^{-theta s} Duw)^{-1}: a
    quasi-polynomial with infinitely many roots. Each Padé pole starts Newton's iteration on
    it (d ln det M/ds = tr(M^{-1} M'), M' = I - Bw Q' Cu, Q' = -theta Q (I - e^{-theta s}
    Duw)^{-1}); a pole is replaced by the root it converges to when that root is near it and
    not already found. The slow, dominant poles converge; the fast ones that only model the
    delay's phase stay as they were. Returns the poles and a mask of those that are exact.
    """
    A, Bw, _, Cu, _, Duw, _, _ = _delay_loop_matrices(ls.K, ls.G, len(ls.cv_rows))
    n, m = A.shape[0], Bw.shape[1]
    eye_n, eye_m = np.eye(n), np.eye(m)
    out = np.array(guesses, dtype=complex)
    exact = np.zeros(out.size, dtype=bool)
    # Slowest first, so that a fast start that wanders to a slow root finds it taken.
    for k in sorted(range(out.size), key=lambda i: -out[i].real):
        s0 = out[k]
        s = s0
        ok = False
        for _ in range(60):
            if -ls.theta * s.real > 700:
                break  # e^{-theta s} overflows: a pole far to the left, kept as Padé's
            E = np.exp(-ls.theta * s)
            R = np.linalg.inv(eye_m - E * Duw)
            Q = E * R
            M = s * eye_n - A - Bw @ Q @ Cu
            dM = eye_n + ls.theta * (Bw @ (Q @ R) @ Cu)
            try:
                g = np.trace(np.linalg.solve(M, dM))
            except np.linalg.LinAlgError:
                ok = True  # M singular: s is a root to working precision
                break
            if not np.isfinite(g) or g == 0:
                break
            step = 1.0 / g
            s = s - step
            if abs(step) < 1e-12 * max(1.0, abs(s)):
                ok = True
                break
        near = abs(s - s0) <= 0.25 * abs(s0) + 1e-9
        fresh = not any(abs(s - out[j]) <= 1e-7 * max(1.0, abs(s)) for j in np.nonzero(exact)[0])
        if ok and near and fresh and np.isfinite(s):
            out[k], exact[k] = s, True
    return out, exact


def _delay_loop_step(K: control.StateSpace, G: control.StateSpace, n_delay: int, h: float,
                     steps: int, display: int, cv_rows: list[int]) -> np.ndarray:
    """Step of the set point ``display`` of the loop u = K [r; y], y = G u(t - theta), with
    theta = ``n_delay`` h, sampled at k h, k = 0..``steps``, from rest; the response of the
    CV ``display`` (plant output ``cv_rows[display]``).

    The state z = (controller, plant) obeys z' = A z + Bw w + Br r with w(t) = u(t - theta).
    Over each sample w is taken linear between its values at the ends (a first-order hold on
    the delayed MV; u's jumps, at t = 0 and then every theta, fall on samples, so the left and
    right values are kept apart), and z is propagated exactly for that input by the matrix
    exponential of the augmented system. The only approximation is that interpolation: error
    O(h²), and none at all where u is linear in t.
    """
    A, Bw, Br, Cu, Dur, Duw, Cy_all, Dp = _delay_loop_matrices(K, G, len(cv_rows))
    n, m = A.shape[0], Bw.shape[1]
    # exp(h [[A, B, 0], [0, 0, I/h], [0, 0, 0]]) = [[Phi, G0, G1], ...]: z(h) = Phi z(0)
    # + G0 v(0) + G1 (v(h) - v(0)) for a linear input v, here v = (w, r).
    B = np.hstack([Bw, Br])
    q = B.shape[1]
    M = np.zeros((n + 2 * q, n + 2 * q))
    M[:n, :n], M[:n, n:n + q], M[n:n + q, n + q:] = A * h, B * h, np.eye(q)
    E = scipy.linalg.expm(M)
    Phi, G0, G1 = E[:n, :n], E[:n, n:n + q], E[:n, n + q:]
    Gw0, Gw1, Gr0 = G0[:, :m] - G1[:, :m], G1[:, :m], G0[:, m:]  # r = e_display from t = 0+
    r = np.zeros(len(cv_rows))
    r[display] = 1.0
    drive = Gr0 @ r  # r is constant over every sample from t = 0 on
    Cy, Dy = Cy_all[cv_rows[display]], Dp[cv_rows[display]]
    z = np.zeros(n)
    # u at each sample, from the right and from the left (they differ where u jumps).
    u_right = np.zeros((steps + 1, m))
    u_left = np.zeros((steps + 1, m))
    y = np.zeros(steps + 1)
    zero = np.zeros(m)
    for k in range(steps + 1):
        w_right = u_right[k - n_delay] if k >= n_delay else zero
        w_left = u_left[k - n_delay] if k >= n_delay else zero
        u_right[k] = Cu @ z + Dur @ r + Duw @ w_right
        u_left[k] = (Cu @ z + Duw @ w_left + (Dur @ r if k > 0 else 0.0))
        y[k] = Cy @ z + Dy @ w_right
        if k == steps:
            break
        j = k + 1 - n_delay
        w_next = u_left[j] if j >= 0 else zero  # w at the end of the sample, from the left
        z = Phi @ z + Gw0 @ w_right + Gw1 @ w_next + drive
    return y


def _step_y(sys: control.StateSpace, T: np.ndarray) -> np.ndarray:
    resp = control.step_response(sys, T)
    return np.asarray(resp.outputs, dtype=float).reshape(-1)


def _refined_step(sys: control.StateSpace, t_end: float, points: int,
                  min_rise_samples: int = 100, rounds: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Step response on ``[0, t_end]``, with extra samples where it rises.

    The horizon is set by the slowest mode; a fast rise (a high gain, a short integral time)
    would fall inside one sample of a uniform grid and read as a rise time of 0. While the
    response reaches 90 % of its end value in fewer than ``min_rise_samples`` samples, a
    uniform grid of ``points`` more is laid over ``[0, t90]`` (at most ``rounds`` times). A
    step response from rest is a function of t alone, so the grids merge exactly.
    """
    T = np.linspace(0.0, t_end, points)
    y = _step_y(sys, T)
    for _ in range(rounds):
        ref = y[-1]
        if not np.isfinite(ref) or ref == 0:
            break
        above = np.nonzero(np.sign(ref) * (y - 0.9 * ref) >= 0)[0]
        if above.size == 0 or above[0] >= min_rise_samples or T[above[0]] <= 0:
            break
        Tf = np.linspace(0.0, T[above[0]], points)
        T, first = np.unique(np.concatenate([Tf, T]), return_index=True)
        y = np.concatenate([_step_y(sys, Tf), y])[first]
    return T, y


def build_loop(
    G: control.StateSpace,
    K: control.StateSpace | None,
    *,
    closed: bool,
    display: int,
    mv: int,
    cv_rows: list[int],
    theta: float,
    dt: float,
) -> LoopSystem:
    """Assemble the analysed system.

    Parameters
    ----------
    G
        Continuous plant from the controller's MVs to every output, without dead time.
    K
        The controller ``[r (CVs); y (all outputs)]`` -> MVs; continuous, or discrete with
        sample time ``dt``; None when it has no linear model.
    closed
        Analyse the closed loop (Auto) rather than the plant (Manual).
    display, mv
        Index of the CV whose response is shown, and of the MV it is paired with.
    cv_rows
        Rows of ``G`` that are the CVs.
    theta
        Dead time of the plant, seconds.
    dt
        0 for a continuous controller; else its sample time (the plant is discretised by
        zero-order hold at it).
    """
    notes: list[str] = []
    n = G.ninputs
    pade_order: int | None = None
    delay_steps = 0
    if G.dt:
        # A discrete plant (plants/linear with Ts > 0): its own model, taken a whole number of
        # its samples at a time when the controller samples slower.
        ts_p = float(G.dt)
        if dt > 0 and abs(dt - ts_p) > 1e-12 * max(1.0, dt):
            m = max(1, int(round(dt / ts_p)))
            A, B = np.asarray(G.A), np.asarray(G.B)
            Bm = sum(np.linalg.matrix_power(A, i) for i in range(m)) @ B
            G = control.ss(np.linalg.matrix_power(A, m), Bm, G.C, G.D, m * ts_p)
        Grat = G
        dt = float(G.dt)
        notes.append(f"discrete plant: its own model at Ts = {dt:g} s (no discretisation)")
        if K is not None and K.dt == 0:
            K = control.c2d(K, dt, "tustin")
    elif dt > 0:
        Grat = control.c2d(G, dt, "zoh")
        notes.append(f"discrete time: the plant is discretised by zero-order hold at the "
                     f"controller's sample time Ts = {dt:g} s")
        if theta > 0:
            delay_steps = int(round(theta / dt))
            if abs(delay_steps * dt - theta) > 1e-9 * max(1.0, theta):
                notes.append(f"dead time {theta:g} s rounded to {delay_steps} samples")
            if delay_steps:
                zN = control.ss(control.tf([1.0], [1.0] + [0.0] * delay_steps, dt))
                Grat = control.series(_diag(zN, n), Grat)
        if K is not None and K.dt == 0:
            K = control.c2d(K, dt, "tustin")
    else:
        Grat = G
        if theta > 0:
            pade_order = PADE_ORDER
            P = pade_ss(theta, PADE_ORDER)
            Grat = control.series(_diag(P, n), G)
            notes.append(f"dead time θ = {theta:g} s: exact in the Bode, Nyquist and Nichols "
                         f"plots and the step response; the root locus and the closed-loop "
                         f"transfer function and zeros use a Padé approximation of order "
                         f"{PADE_ORDER}, and the closed-loop poles are refined from it to exact "
                         f"roots where Newton's method converges (the others are marked)")
    loop = None
    if closed and K is not None:
        model = interconnect(Grat, K, cv_rows)
        broken = interconnect(Grat, K, cv_rows, open_input=mv)
        ncv = len(cv_rows)
        loop = -control.ss(broken.A, broken.B[:, [ncv]], broken.C[[ncv]],
                           broken.D[[ncv]][:, [ncv]], broken.dt)
        H = element(model, display, display)
    else:
        model = control.ss(Grat.A, Grat.B, Grat.C[cv_rows], Grat.D[cv_rows], Grat.dt)
        H = element(model, display, mv)
    return LoopSystem(closed and K is not None, display, mv, dt, theta, delay_steps,
                      pade_order, G, list(cv_rows), model, H, loop, K, notes)
