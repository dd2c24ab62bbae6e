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
#: ``1 + tanh(y)`` is exactly 0 in double precision for y below about -19.06; the pairs' smooth
#: map is 0 below y = -`CUT`, and its reach is taken at y = -20 (a margin for rounding).
TANH_FLOOR = 20.0
CUT = 19.0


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


def scaled_sigma(kind: int, d, r, R, far: bool = False):
    """``(s, c)`` with ``c s`` the switch `sigma`, in the fewest operations per pair: the smooth
    map ``1 + tanh(y)``, ``y = a - b d`` (``a``, ``b`` computed once), as ``2 / (1 + exp(-2 y))``,
    the same function (to a few units of the last place, and closer where it is small), which
    CasADi evaluates some 3x faster than its tanh (6 against 28 ns a number); where ``1 + tanh``
    rounds to 0 (``y`` below `CUT`), it is 0, as are all pairs beyond the reach; ``c = 1/2``
    is applied after the sums. ``far``: some ``d`` lie far beyond the reach (every pair), where
    ``exp`` would overflow, which takes it 5x as long: ``y`` is floored there (the same numbers)."""
    if kind == 2:
        c = np.pi / (R - r)
        y = c * (R + r) - (2 * c) * d
        return (2 / (1 + ca.exp(-2 * (ca.fmax(y, -CUT - 1) if far else y)))) * (y > -CUT), 0.5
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


@functools.lru_cache(maxsize=16)
def _upper(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The pairs ``i < j`` of ``n`` robots (read-only)."""
    i, j = np.triu_indices(n, 1)
    i.flags.writeable = j.flags.writeable = False
    return i, j


def neighbours(pos: np.ndarray, vel: np.ndarray, margin: np.ndarray, reach_: float,
               t0: float, seconds: float) -> Chunk:
    """The neighbour lists of robots at ``pos`` moving at ``vel`` (n, 2) for ``seconds``, each
    within ``margin`` (n) of its straight path: robot j is on i's list when their paths come
    within ``reach + margin_i + margin_j`` of each other during the chunk."""
    n = len(pos)
    caps = capacities(n)
    margin = np.asarray(margin, dtype=float)
    # Each pair once (i < j), the x and y parts apart: the pair (j, i) has the same closest
    # approach to the bit (its differences are negated), in a tenth of the time of the whole
    # (n, n, 2) arrays (4 ms a chunk at 200 robots).
    i, j = _upper(n)
    dx, dy = pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1]
    wx, wy = vel[i, 0] - vel[j, 0], vel[i, 1] - vel[j, 1]
    ww = wx * wx + wy * wy
    dw = dx * wx + dy * wy
    # The closest approach of the two straight paths within [0, seconds].
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.clip(np.where(ww > 0, -dw / ww, 0.0), 0.0, seconds)
    cx, cy = dx + wx * tau, dy + wy * tau
    d2 = cx * cx + cy * cy
    # A little beyond: the compiled check and this list round differently.
    cut = (reach_ + margin[i] + margin[j]) * (1 + 1e-9) + 1e-12
    close = ~(d2 >= cut * cut)  # a NaN counts as near
    near = np.zeros((n, n), dtype=bool)
    near[i[close], j[close]] = True
    near |= near.T
    most = int(near.sum(axis=1).max(initial=0))
    fits = [k for k in caps if most <= k]
    nb = np.repeat(np.arange(n)[:, None], caps[-1], axis=1)
    if fits:
        rows, cols = np.nonzero(near)  # row by row, each row's columns ascending
        starts = np.searchsorted(rows, np.arange(n))
        nb[rows, np.arange(len(rows)) - starts[rows]] = cols
    return Chunk(nb, pos.copy(), vel.copy(), margin.copy(), float(t0),
                 float(seconds), caps.index(fits[0]) + 1 if fits else 0)


def _sums(X1, X2, nb, k: int, kind: int, r, R, far: bool = False):
    """Per robot, the sum over its ``k`` slots, in slot order, of ``s(d) / d^2 (x_i - x_j)``,
    ``nb`` holding the ``j`` slot after slot (robot i's slot m at ``m n + i``, a NumPy or MX
    column); and the scale ``c`` of `scaled_sigma`. Columns throughout: no transposes."""
    n = X1.numel()
    idx = nb.tolist() if isinstance(nb, np.ndarray) else nb
    dx = ca.repmat(X1, k, 1) - X1[idx]
    dy = ca.repmat(X2, k, 1) - X2[idx]
    d2 = ca.fmax(dx * dx + dy * dy, EPS)
    s, scale = scaled_sigma(kind, ca.sqrt(d2), r, R, far)
    g = s / d2
    return _slot_sum(g * dx, n, k), _slot_sum(g * dy, n, k), scale


def _every_pair(X1, X2, kind: int, r, R):
    """`_sums` over every pair (robot i's slot m holding the m-th robot other than i), each
    pair's ``s(d) / d^2`` computed once for both its robots: the same numbers, as
    ``(x_j - x_i)^2`` is ``(x_i - x_j)^2`` to the bit, in some 60 % of the time."""
    n = X1.numel()
    full = np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=int)
    ii, jj = np.triu_indices(n, 1)
    pair = np.zeros((n, n), dtype=int)
    pair[ii, jj] = pair[jj, ii] = np.arange(len(ii))
    dx, dy = X1[ii.tolist()] - X1[jj.tolist()], X2[ii.tolist()] - X2[jj.tolist()]
    d2 = ca.fmax(dx * dx + dy * dy, EPS)
    s, scale = scaled_sigma(kind, ca.sqrt(d2), r, R, far=True)
    g = ca.vec((s / d2)[pair[np.arange(n)[:, None], full].ravel(order="F").tolist()])
    idx = full.ravel(order="F").tolist()
    k = n - 1
    ex, ey = ca.repmat(X1, k, 1) - X1[idx], ca.repmat(X2, k, 1) - X2[idx]
    return _slot_sum(g * ex, n, k), _slot_sum(g * ey, n, k), scale


def _slot_sum(v, n: int, k: int):
    """Per robot, the sum of its ``k`` slots of ``v`` (slot after slot, ``n`` robots each) in
    slot order: ``k - 1`` additions of columns of ``n``, which CasADi runs some 4x faster than
    the product with a column of ones that `casadi.sum2` is. Dropping exact zeros from such a
    sum changes at most the sign of a zero result."""
    total = v[:n]
    for m in range(1, k):
        total = total + v[m * n : (m + 1) * n]
    return total


def _obstacles(X1, X2, obs, nobs: int, kind: int, r, R):
    """The obstacles' push on every robot, ``(push1, push2)``: obstacle k of radius rho at
    ``o`` pushes robot i by ``sigma(|x_i - o| - rho) / (|x_i - o| (|x_i - o| - rho)) (x_i - o)``
    (the clearance floored at 1 mm), when it has a radius and ``obs[-1]`` (on); zeros, computed
    without a tanh per robot and obstacle, when none does."""
    n = X1.numel()
    on = obs[3 * nobs] > 0.5
    out1, out2 = ca.MX.zeros(n), ca.MX.zeros(n)
    there = 0
    for k in range(nobs):
        ox, oy, orad = obs[k], obs[nobs + k], obs[2 * nobs + k]
        dx, dy = X1 - ox, X2 - oy
        dc = ca.sqrt(ca.fmax(dx * dx + dy * dy, EPS))
        clear = ca.fmax(dc - orad, 1e-3)
        g = ca.if_else(ca.logic_and(on, orad > 0), sigma(kind, clear, r, R) / (dc * clear), 0)
        out1, out2 = out1 + g * dx, out2 + g * dy
        there = ca.logic_or(there, orad > 0)
    if not nobs:
        return out1, out2
    # Short-circuited: with no obstacle on the arena (or their push off) nothing of it is
    # computed (a tanh per robot and obstacle, a tenth of the push of 200 robots).
    both = ca.if_else(ca.logic_and(on, there), ca.vertcat(out1, out2), ca.MX.zeros(2 * n), True)
    return both[:n], both[n:]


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
        a1, a2, scale = _every_pair(X1, X2, kind, r, R)
        cases = [ca.Function("every", args, [a1, a2])]
        for c in caps:
            b1, b2, _ = _sums(X1, X2, lists[: n * c], c, kind, r, R)
            cases.append(ca.Function(f"listed{c}", args, [b1, b2]))
        # Only the case taken is run.
        pick = ca.Function.conditional("pick", cases[:-1], cases[-1])
        tau = t - t0
        ex, ey = X1 - (p0x + tau * v0x), X2 - (p0y + tau * v0y)
        strayed = ca.mmax(ex * ex + ey * ey - m2)
        inside = ca.logic_and(ca.logic_and(tau >= 0, tau <= seconds * (1 + 1e-9) + 1e-12),
                              strayed <= 0)
        o1, o2 = pick(ca.if_else(inside, level, 0), X1, X2, nb, r, R)
        push1, push2 = scale * o1, scale * o2
    else:
        push1, push2 = ca.MX.zeros(1), ca.MX.zeros(1)
    if nobs:
        o1, o2 = _obstacles(X1, X2, obs, nobs, kind, r, R)
        push1, push2 = push1 + o1, push2 + o2
    return ca.Function(f"push{n}_{kind}_{nobs}", [X1, X2, t, q, r, R, obs], [push1, push2],
                       {"never_inline": True})
