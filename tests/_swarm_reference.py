"""An independent closed loop of chapter 5's flocking law (plain NumPy, written from the seed and
DESIGN.md, sharing no code with controllers/flocking.py), for scipy's solve_ivp."""

from __future__ import annotations

import numpy as np

#: Table 5-1: gains, radii, offsets (robot 1 leads with offset 0), poses and chi(0).
GAINS = {"k1": -100.0, "k2": -20.0, "k3": -100.0, "k4": -20.0, "kp": 2.0}
r_IN, R_OUT = 0.3, 0.5
OFFSETS = np.array([[0.0, 0.0], [-0.5, -0.5], [-0.5, 0.5]])
POSES = np.array([[3.0, 2.0, 0.0], [2.0, 2.0, 0.0], [3.5, 2.5, 0.0]])
CHI0 = np.array([2.0, 1.0])


def sigma(kind: str, d: float) -> float:
    r, R = r_IN, R_OUT
    if kind == "nonsmooth":
        return min(max(1 - (d - r) / (R - r), 0.0), 1.0)
    if kind == "smooth":
        return 0.5 + 0.5 * np.tanh(np.pi * (R + r - 2 * d) / (R - r))
    if kind == "hard":
        return 1.0 if d < R else 0.0
    return 0.0


def rhs(t: float, z: np.ndarray, kind: str = "smooth", offsets: np.ndarray = OFFSETS,
        rotating: bool = True, frame: str = "leader") -> np.ndarray:
    """d/dt of [poses (3n); chi (2n)]: circle of radius 1 about (2, 2) at 2 rad/s, CCW from
    phase 0; the formation turned by the leader's (robot 1's) measured heading (5-51), or by
    the path's heading, its turn rate the path's (2 rad/s); avoidance on every robot."""
    n = len(offsets)
    pose = z[: 3 * n].reshape(n, 3)
    chi = z[3 * n :].reshape(n, 2)
    ph = 2.0 * t
    P = np.array([2 + np.cos(ph), 2 + np.sin(ph)])
    V = 2.0 * np.array([-np.sin(ph), np.cos(ph)])
    A = -4.0 * np.array([np.cos(ph), np.sin(ph)])
    th = pose[0, 2] if frame == "leader" else np.arctan2(V[1], V[0])
    w = 2.0
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    g = GAINS
    dz = np.zeros_like(z)
    for i in range(n):
        if rotating:
            D = rot @ offsets[i]
            dD, ddD = w * np.array([-D[1], D[0]]), -w * w * D
        else:
            D, dD, ddD = offsets[i], np.zeros(2), np.zeros(2)
        push = np.zeros(2)
        for j in range(n):
            if j != i:
                dv = pose[i, :2] - pose[j, :2]
                d = float(np.hypot(*dv))
                push += sigma(kind, d) * dv / d**2
        xr, vr, ar = P + D + push, V + dD, A + ddD
        c = chi[i]
        dc = np.array([g["k1"] * (pose[i, 0] - xr[0]) + g["k2"] * (c[0] - vr[0]) + ar[0],
                       g["k3"] * (pose[i, 1] - xr[1]) + g["k4"] * (c[1] - vr[1]) + ar[1]])
        e = pose[i, 2] - np.arctan2(c[1], c[0])
        e = np.arctan2(np.sin(e), np.cos(e))
        v1 = float(np.hypot(*c))
        v2 = (c[0] * dc[1] - c[1] * dc[0]) / (c @ c) - g["kp"] * e
        dz[3 * i : 3 * i + 3] = [v1 * np.cos(pose[i, 2]), v1 * np.sin(pose[i, 2]), v2]
        dz[3 * n + 2 * i : 3 * n + 2 * i + 2] = dc
    return dz


def z0(poses: np.ndarray = POSES) -> np.ndarray:
    return np.concatenate([poses.ravel(), np.tile(CHI0, len(poses))])
