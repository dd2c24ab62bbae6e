"""The flocking law's pairwise push (5-70)-(5-71), with only the pairs that can act evaluated.

Robot i's push is ``sum_j sigma(d_ij) / d_ij^2 (x_i - x_j)``. Every switch is exactly 0 beyond a
reach `reach` (the smooth one where ``1 + tanh`` rounds to 0), so the pairs farther apart than
that add exact zeros. Before each chunk of steps, `neighbours` lists, per robot, the robots
within ``reach + 2 m`` of it (``m`` a margin for how far a robot moves during the chunk); the
compiled `push_function` then sums over those slots only. At every RK stage it checks that no
robot has moved more than ``m`` from where the list was made: a robot off the list is then
farther than ``reach`` from every other, and its terms would be zeros. When the check fails, or
a robot had more candidates than the slots hold, the same stage sums over every pair instead.

Both branches sum robot i's terms in ascending ``j``: the culled sum is the full sum without
some exact zeros, so the two agree to the last bit (and a run does not depend on where its
chunks were cut).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

EPS = 1e-12
#: ``1 + tanh(y)`` is exactly 0 in double precision for y below about -19.06; the smooth map's
#: reach is taken at y = -20.
TANH_FLOOR = 20.0


def reach(kind: int, r: float, R: float) -> float:
    """Distance from which the switch of ``kind`` (1 nonsmooth, 2 smooth, 3 hard) is exactly 0."""
    if kind == 2:
        c = math.pi / (R - r)
        return (c * (R + r) + TANH_FLOOR) / (2 * c)
    return R


def sigma(kind: int, d, r, R):
    """The switch of (5-72), (5-74) or the hard switch at R (``kind`` 1, 2, 3; else 0)."""
    if kind == 1:
        return ca.fmin(ca.fmax(1 - (d - r) / (R - r), 0), 1)
    if kind == 2:
        return 0.5 + 0.5 * ca.tanh(np.pi * (R + r - 2 * d) / (R - r))
    if kind == 3:
        return ca.if_else(d < R, 1, 0)
    return 0


def scaled_sigma(kind: int, d, r, R):
    """``(s, c)`` with ``c s`` the switch `sigma`, in the fewest operations per pair: the smooth
    map as ``1 + tanh(a - b d)`` (``a``, ``b`` computed once) and ``c = 1/2`` applied after the
    sums."""
    if kind == 2:
        c = np.pi / (R - r)
        return 1 + ca.tanh(c * (R + r) - (2 * c) * d), 0.5
    return sigma(kind, d, r, R), 1.0


#: The lengths a robot's neighbour list may have: the shortest that holds every robot's
#: neighbours is used (a V needs 4; a grid at 0.5 m within the smooth map's reach of 1.1 m,
#: some 20; 200 robots strewn over 6 x 4 m, some 40), and beyond the longest every pair.
CAPACITIES = (4, 8, 16, 24, 40)


def capacities(n: int) -> tuple[int, ...]:
    """`CAPACITIES` for ``n`` robots (none longer than ``n - 1``)."""
    return tuple(sorted({min(k, n - 1) for k in CAPACITIES}))


@dataclass(frozen=True)
class Chunk:
    """What `neighbours` gives the compiled push for one chunk: per robot the indices of its
    neighbours, ascending, padded with its own index (whose term is exactly 0); the straight
    paths the lists were made for (positions ``p0`` and velocities ``v0`` at the clock time
    ``t0``, for ``seconds``) and how far from its path each robot may stray (``margin``); the
    list length to use (0: every pair)."""

    nb: np.ndarray  # (n, longest capacity) int
    p0: np.ndarray  # (n, 2)
    v0: np.ndarray  # (n, 2)
    margin: np.ndarray  # (n,)
    t0: float
    seconds: float
    level: int

    def vector(self) -> np.ndarray:
        """The values in the order `push_function` takes them: ``nb`` (slot after slot),
        ``p0x, p0y, v0x, v0y, margin^2`` (n each), ``t0, seconds, level``."""
        return np.concatenate([self.nb.ravel(order="F").astype(float), self.p0[:, 0],
                               self.p0[:, 1], self.v0[:, 0], self.v0[:, 1], self.margin ** 2,
                               [self.t0, self.seconds, float(self.level)]])


def chunk_size(n: int) -> int:
    """Length of `Chunk.vector` for ``n`` robots (0 for one robot: no pairs)."""
    return n * capacities(n)[-1] + 5 * n + 3 if n > 1 else 0


def neighbours(pos: np.ndarray, vel: np.ndarray, margin: np.ndarray, reach_: float,
               t0: float, seconds: float) -> Chunk:
    """The neighbour lists of robots at ``pos`` moving at ``vel`` (n, 2) for ``seconds``, each
    within ``margin`` (n) of its straight path: robot j is on i's list when their paths come
    within ``reach + margin_i + margin_j`` of each other during the chunk."""
    n = len(pos)
    caps = capacities(n)
    D = pos[:, None, :] - pos[None, :, :]
    W = vel[:, None, :] - vel[None, :, :]
    ww = np.einsum("ijk,ijk->ij", W, W)
    dw = np.einsum("ijk,ijk->ij", D, W)
    # The closest approach of the two straight paths within [0, seconds].
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.clip(np.where(ww > 0, -dw / ww, 0.0), 0.0, seconds)
    C = D + W * tau[:, :, None]
    d2 = np.einsum("ijk,ijk->ij", C, C)
    # A little beyond: the compiled check and this list round differently.
    cut = (reach_ + margin[:, None] + margin[None, :]) * (1 + 1e-9) + 1e-12
    near = ~(d2 >= cut * cut)  # a NaN counts as near
    np.fill_diagonal(near, False)
    most = int(near.sum(axis=1).max(initial=0))
    fits = [k for k in caps if most <= k]
    nb = np.repeat(np.arange(n)[:, None], caps[-1], axis=1)
    if fits:
        rows, cols = np.nonzero(near)  # row by row, each row's columns ascending
        starts = np.searchsorted(rows, np.arange(n))
        nb[rows, np.arange(len(rows)) - starts[rows]] = cols
    return Chunk(nb, pos.copy(), vel.copy(), np.asarray(margin, dtype=float), float(t0),
                 float(seconds), caps.index(fits[0]) + 1 if fits else 0)


def _sums(X1, X2, nb, kind, r, R):
    """Per robot (columns of the (k, n) index matrix ``nb``), the sums over its k slots, in
    slot order, of ``s(d) / d^2 (x_i - x_j)``; and the scale ``c`` of `scaled_sigma`."""
    k, n = nb.shape if isinstance(nb, np.ndarray) else (nb.size1(), nb.size2())
    flat = nb.ravel(order="F").tolist() if isinstance(nb, np.ndarray) else ca.vec(nb)
    dx = ca.repmat(ca.transpose(X1), k, 1) - ca.reshape(X1[flat], k, n)
    dy = ca.repmat(ca.transpose(X2), k, 1) - ca.reshape(X2[flat], k, n)
    d2 = ca.fmax(dx * dx + dy * dy, EPS)
    s, scale = scaled_sigma(kind, ca.sqrt(d2), r, R)
    g = s / d2
    return ca.sum1(g * dx), ca.sum1(g * dy), scale


def _obstacles(X1, X2, obs, nobs: int, kind: int, r, R):
    """The obstacles' push on every robot, one obstacle after another: obstacle k of radius
    rho at ``o`` pushes robot i by ``sigma(|x_i - o| - rho) / (|x_i - o| (|x_i - o| - rho))
    (x_i - o)`` (the clearance floored at 1 mm), when it has a radius and ``obs[-1]`` (on)."""
    on = obs[3 * nobs] > 0.5
    out1, out2 = [], []
    for k in range(nobs):
        ox, oy, orad = obs[k], obs[nobs + k], obs[2 * nobs + k]
        dx, dy = X1 - ox, X2 - oy
        dc = ca.sqrt(ca.fmax(dx * dx + dy * dy, EPS))
        clear = ca.fmax(dc - orad, 1e-3)
        g = ca.if_else(ca.logic_and(on, orad > 0), sigma(kind, clear, r, R) / (dc * clear), 0)
        out1.append(g * dx)
        out2.append(g * dy)
    return out1, out2


@functools.lru_cache(maxsize=16)
def push_function(n: int, kind: int, nobs: int) -> ca.Function:
    """``(X1, X2, t, q, r, R, obs) -> (push1, push2)`` (each n) at the clock time ``t``, ``q`` a
    `Chunk.vector`, ``obs`` the obstacles' centres x, centres y and radii (nobs each) and
    whether they push: the push on every robot. The pairs' part is culled to the first
    ``capacities(n)[level - 1]`` slots of each robot's list when ``level`` > 0, ``t`` lies
    within the chunk and every robot is within its margin of its straight path; else it runs
    over every pair. Called from the compiled step, never inlined (its indexing by the lists
    exists in MX only; and vector operations run some 4x faster than the step's scalar ones)."""
    X1, X2, t, r, R = ca.MX.sym("X1", n), ca.MX.sym("X2", n), ca.MX.sym("t"), *(
        ca.MX.sym(s) for s in ("r", "R"))
    q = ca.MX.sym("q", chunk_size(n))
    obs = ca.MX.sym("obs", 3 * nobs + 1)
    if n > 1:
        caps = capacities(n)
        k = n * caps[-1]
        nb = q[:k]
        p0x, p0y, v0x, v0y, m2 = (q[k + j * n : k + (j + 1) * n] for j in range(5))
        t0, seconds, level = q[k + 5 * n], q[k + 5 * n + 1], q[k + 5 * n + 2]
        lists = ca.MX.sym("nb", k)
        args = [X1, X2, lists, r, R]
        full = np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=int).T
        a1, a2, scale = _sums(X1, X2, full, kind, r, R)
        cases = [ca.Function("every", args, [a1, a2])]
        for c in caps:
            b1, b2, _ = _sums(X1, X2, ca.transpose(ca.reshape(lists[: n * c], n, c)), kind, r,
                              R)
            cases.append(ca.Function(f"listed{c}", args, [b1, b2]))
        # Only the case taken is run.
        pick = ca.Function.conditional("pick", cases[:-1], cases[-1])
        tau = t - t0
        ex, ey = X1 - (p0x + tau * v0x), X2 - (p0y + tau * v0y)
        strayed = ca.mmax(ex * ex + ey * ey - m2)
        inside = ca.logic_and(ca.logic_and(tau >= 0, tau <= seconds * (1 + 1e-9) + 1e-12),
                              strayed <= 0)
        o1, o2 = pick(ca.if_else(inside, level, 0), X1, X2, nb, r, R)
        push1, push2 = scale * ca.transpose(o1), scale * ca.transpose(o2)
    else:
        push1, push2 = ca.MX.zeros(1), ca.MX.zeros(1)
    for g1, g2 in zip(*_obstacles(X1, X2, obs, nobs, kind, r, R), strict=True):
        push1, push2 = push1 + g1, push2 + g2
    return ca.Function(f"push{n}_{kind}_{nobs}", [X1, X2, t, q, r, R, obs], [push1, push2],
                       {"never_inline": True})
