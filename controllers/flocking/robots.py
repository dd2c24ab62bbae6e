"""The per-robot part of the flocking law as vector operations over the robots.

The leader, its derivatives and the formation's rotation are scalars shared by every robot; the
tracking law (5-13)-(5-16) of each robot, its place in the formation (5-17)-(5-21) and its push
(5-70)-(5-71) are the same arithmetic for every robot. `robots_function` does that arithmetic
once for a column of ``n`` robots (CasADi MX), and the compiled step calls it, never inlined,
once per RK stage: one MX operation on ``n`` numbers runs several times faster than ``n``
scalar operations of the step's SX program (a 200-robot step had some 120,000 of them).
"""

from __future__ import annotations

import functools

import casadi as ca

from vcl.columns import interleave, split

from . import pairs

EPS = 1e-12
#: The scalars `robots_function` takes, in order: the clock, the leader's position (with the
#: set points' shift), velocity and acceleration, the rotation's cosine, sine, turn rate, its
#: derivative and square (1, 0, 0, 0, 0 for a non-rotating formation), the gains, the take-over
#: decay, whether robot 1 is pushed, and the radii r, R.
SCALARS = ("t", "P1", "P2", "V1", "V2", "A1", "A2", "cos", "sin", "w", "dw", "w2", "k1", "k2",
           "k3", "k4", "kp", "tau_b", "keep", "r", "R")


@functools.lru_cache(maxsize=16)
def robots_function(n: int, avoid: int, nobs: int) -> ca.Function:
    """``(x (3n), xc (4n), offsets (2n), s, q, obs) -> (u, dxc, u_law, v_ref, dchi)``.

    ``x`` the poses, ``xc`` each robot's chi1, chi2 and take-over offsets of v1, v2, ``offsets``
    each robot's (delta1, delta2) (robot 1's already 0 when it leads), ``s`` the `SCALARS`, ``q``
    a chunk's neighbour lists and ``obs`` the obstacles (`pairs.push_function`; unused without
    avoidance). Out: the MVs (v1, v2 per robot, with the take-over offsets), d/dt of ``xc``,
    the MVs without the offsets, the reference velocities and d(chi)/dt.
    """
    x, xc, off = ca.MX.sym("x", 3 * n), ca.MX.sym("xc", 4 * n), ca.MX.sym("off", 2 * n)
    s = ca.MX.sym("s", len(SCALARS))
    q = ca.MX.sym("q", pairs.chunk_size(n) if avoid else 0)
    obs = ca.MX.sym("obs", 3 * nobs + 1 if avoid else 0)
    g = dict(zip(SCALARS, ca.vertsplit(s), strict=True))
    x1, x2, x3 = split(x, 3)
    c1, c2, b1, b2 = split(xc, 4)
    d1, d2 = split(off, 2)
    ct, st, w, dw, w2 = g["cos"], g["sin"], g["w"], g["dw"], g["w2"]
    D1 = d1 * ct - d2 * st
    D2 = d2 * ct + d1 * st
    dD1 = -w * D2
    dD2 = w * D1
    ddD1 = -dw * D2 - w2 * D1
    ddD2 = dw * D1 - w2 * D2
    xr1, xr2 = g["P1"] + D1, g["P2"] + D2
    if avoid:
        a1, a2 = pairs.push_function(n, avoid, nobs)(x1, x2, g["t"], q, g["r"], g["R"], obs)
        if n > 1:  # robot 1's push switched on or off, the others' as they are
            a1 = ca.vertcat(ca.if_else(g["keep"], a1[0], 0), a1[1:])
            a2 = ca.vertcat(ca.if_else(g["keep"], a2[0], 0), a2[1:])
        else:
            a1, a2 = ca.if_else(g["keep"], a1, 0), ca.if_else(g["keep"], a2, 0)
        xr1, xr2 = xr1 + a1, xr2 + a2
    vr1, vr2 = g["V1"] + dD1, g["V2"] + dD2
    ar1, ar2 = g["A1"] + ddD1, g["A2"] + ddD2
    dc1 = g["k1"] * (x1 - xr1) + g["k2"] * (c1 - vr1) + ar1
    dc2 = g["k3"] * (x2 - xr2) + g["k4"] * (c2 - vr2) + ar2
    n2 = c1 * c1 + c2 * c2
    v1 = ca.sqrt(n2)
    e = x3 - ca.atan2(c2, c1)
    v2 = (c1 * dc2 - c2 * dc1) / ca.fmax(n2, EPS) - g["kp"] * ca.atan2(ca.sin(e), ca.cos(e))
    outs = [interleave(v1 + b1, v2 + b2),
            interleave(dc1, dc2, -b1 / g["tau_b"], -b2 / g["tau_b"]),
            interleave(v1, v2), interleave(vr1, vr2), interleave(dc1, dc2)]
    return ca.Function(f"robots{n}_{avoid}_{nobs}", [x, xc, off, s, q, obs], outs,
                       {"never_inline": True})
