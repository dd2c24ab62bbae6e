"""The flatness-based flocking law of chapter 5 for a swarm of unicycles, with the corrections
of DESIGN.md section 3 (items 6-12)."""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from vcl import (
    Controller,
    ControlStructure,
    DesignDynamics,
    Parameter,
    Signals,
    register_controller,
)
from vcl.columns import column
from vcl.model import ParameterError

from . import pairs, robots

DOC = r"""
## Flocking: flatness-based tracking in formation

Every robot $i$ runs the single-vehicle law of Buccieri et al. (seed (5-13)-(5-16)) on its own
reference $x^{ref}_i$. Two control states $\chi_i = (\chi_{1i}, \chi_{2i})$, the target velocity,
obey linear dynamics, and the flatness maps turn them into the robot's speed and turn rate:

$$\dot\chi_{1i} = k_1 (x_{1i} - x^{ref}_{1i}) + k_2 (\chi_{1i} - \dot x^{ref}_{1i})
+ \ddot x^{ref}_{1i}, \qquad
\dot\chi_{2i} = k_3 (x_{2i} - x^{ref}_{2i}) + k_4 (\chi_{2i} - \dot x^{ref}_{2i})
+ \ddot x^{ref}_{2i},$$

$$v_{1i} = \sqrt{\chi_{1i}^2 + \chi_{2i}^2}, \qquad
v_{2i} = \frac{\chi_{1i}\dot\chi_{2i} - \chi_{2i}\dot\chi_{1i}}{\chi_{1i}^2 + \chi_{2i}^2}
- k_p\,\mathrm{wrap}\big(x_{3i} - \mathrm{atan2}(\chi_{2i}, \chi_{1i})\big).$$

Corrections used (DESIGN.md section 3): $v_1$ is the length of $\chi$, not of $\dot\chi$ (item 6);
the heading of $\chi$ is `atan2(chi2, chi1)` and the heading error is wrapped to $(-\pi, \pi]$
(item 7). With $\dot x \approx \chi$ the position error obeys $\ddot e = k_2 \dot e + k_1 e$ in
$x_1$ and $\ddot e = k_4 \dot e + k_3 e$ in $x_2$: the loop is stable when every $k$ is negative
(the poles of $s^2 - k_2 s - k_1$ and $s^2 - k_4 s - k_3$). The **Analysis** tab shows these
poles for the present gains, the step response $-k_1/(s^2 - k_2 s - k_1)$ of a robot whose
reference position steps, and a warning when a gain choice makes them unstable; a note under the
gains says so too.

### The leader and its path

A **virtual leader** moves along the **path**, centred at $(c_1, c_2)$ plus the set points of the
centroid $(r_{\bar x_1}, r_{\bar x_2})$ (the signal generators move the path; they are not
differentiated, so a ramp lags by $k_2/k_1$ times its slope; they are shifts from 0, so closing
the loop leaves them as they are, whatever "set point tracks the PV" says):

- **circle**: radius $A$ at angular rate $\omega$, counter-clockwise from the phase $\varphi$:
  $x^{ref}_L = c + A(\cos(\omega t + \varphi), \sin(\omega t + \varphi))$. This is how Table 5-1's
  garbled (5-75)-(5-76) are read (DESIGN.md item 12; its scenario has $c = (2, 2)$, $A = 1$,
  $\omega = 2$, $\varphi = 0$);
- **figure-eight** (a lemniscate of Gerono): $c + A(\sin\phi, \sin\phi\cos\phi)$, $\phi = \omega t +
  \varphi$;
- **line**: from $c$ at $t = 0$ at the speed $v_L$ in the direction $\psi$;
- **drawn**: a closed path drawn with the mouse on the arena (or typed as its 13 waypoints
  **wx j**, **wy j**), traversed once per $2\pi/\omega$ seconds: the trigonometric
  interpolation through the waypoints at the phases $2\pi j/13$, smooth, with analytic
  derivatives. The default waypoints lie on Table 5-1's circle, which the interpolation then
  reproduces exactly.

With **leader** "robot 1", robot 1 tracks the path itself (its offsets are 0, as Table 5-1's
leader); the followers' references are built from the path $x^{ref}_L$, as (5-49)-(5-50) print
them. The path's derivatives are **analytic**, or the **finite differences** (5-63)-(5-68) of
the path over $\tau$ (a virtual leader's position is the path).

### Formation

Robot $i$'s reference is $x^{ref}_i = x^{ref}_L + \Delta_i$ with offsets $\delta_i$ (**d1_i**,
**d2_i**): **non-rotating**, $\Delta_i = \delta_i$ (5-17); **rotating**, $\delta_i$ turned by the
frame angle $\theta$ (5-20)-(5-21),
$\Delta_{1i} = \delta_{1i}\cos\theta - \delta_{2i}\sin\theta$,
$\Delta_{2i} = \delta_{2i}\cos\theta + \delta_{1i}\sin\theta$, with the corrected derivatives
(DESIGN.md item 9) $\dot\Delta_{1i} = -v_{2L}\Delta_{2i}$, $\dot\Delta_{2i} = v_{2L}\Delta_{1i}$,
$\ddot\Delta_{1i} = -\dot v_{2L}\Delta_{2i} - v_{2L}^2\Delta_{1i}$,
$\ddot\Delta_{2i} = \dot v_{2L}\Delta_{1i} - v_{2L}^2\Delta_{2i}$. The turn rate $v_{2L}$ and its
derivative are the path's (item 10: (5-23)-(5-28) are not usable; for the circle $v_{2L} =
\omega$, $\dot v_{2L} = 0$). The **frame** angle $\theta$ is robot 1's measured heading
$x_{3,1}$, as (5-51) prints it (the default: with it the lab reproduces DESIGN.md's independent
simulation of Table 5-1, robot 3's 150 rad/s turn at $t$ = 0.014 s included), or the path's
heading. With $\theta = 0$ the offsets (-0.5, ±0.5) of
Table 5-1 put robots 2 and 3 behind the leader, one on each side. The default offsets
(**shape**, **spacing**) extend Table 5-1's V to any number of robots: up to 9 robots its two
arms, a row behind and aside per pair; from 10 robots the V filled in row by row (row $k$, $k$
spacings behind the leader, holds $k + 1$ robots two spacings apart, its outermost first). Its
arms alone would put the last of 100 robots 35 m from the leader, where a rotating formation
turning at 2 rad/s swings its place round at 71 m/s; filled in, the farthest of 100 robots is
9 m away (18 m/s), of 200 robots 13 m. A line abreast and a ring still grow as $N$.

### Collision avoidance

Within the distance $R$ of another robot $j$, robot $i$'s reference position (not its velocity
or acceleration) is pushed away (5-70)-(5-71), with the corrected index of item 8:

$$x^{ref,c}_i = x^{ref}_L + \Delta_i + \sum_{j \ne i} \frac{\sigma_{ij}}{d_{ij}^2}
(x_i - x_j).$$

The switch $\sigma_{ij}(d_{ij})$ is **none** (0), **nonsmooth** (5-72) (1 below $r$, a ramp to 0
at $R$), **smooth** (5-74) ($\tfrac12 + \tfrac12\tanh\frac{\pi (R + r - 2d)}{R - r}$), or a
**hard switch** at $R$ (1 within $R$, else 0). An obstacle of radius $\rho$ pushes like a robot,
with the clearance $|x_i - o| - \rho$ for the distance. The avoidance applies to the leader too
(**leader avoids**; DESIGN.md section 4 found Table 5-1's claims hold only then).

What the lab shows on Table 5-1's scenario (DESIGN.md section 4, `vcl replicate swarm`): without
avoidance the robots come closer than $r$; with either printed switch they do not. The smooth
map is gentler than the nonsmooth one only in part (lower peaks of the same order, a higher one
for robot 3): (5-72) is already a continuous ramp; the hard switch is what gives the control
spikes the thesis describes. $v_2$ scales with $1/|\chi|^2$: the spikes come when $\chi$ passes
near zero (docs/replications/swarm has the figures).

### Taking over

With **bumpless** on, closing the loop starts $\chi_i$ at robot $i$'s reference velocity and
adds to $(v_{1i}, v_{2i})$ the difference from the inputs applied at that moment, which then
decays with the time constant $\tau_b$. Off, $\chi_i(0) = (\chi_{1,0}, \chi_{2,0})$ (Table 5-1:
(2, 1)) and nothing is added, as in the thesis. **avoid**, **shape** and **spacing** rebuild the
law (in the background; the loop stays closed); everything else is live.
"""

PATHS = ("circle", "figure-eight", "line", "drawn")
#: Waypoints of a drawn path (odd: the trigonometric interpolation through them is unique).
WAYPOINTS = 13
AVOID = ("none", "nonsmooth (5-72)", "smooth (5-74)", "hard switch at R")
SHAPES = ("V (Table 5-1)", "line abreast", "grid", "ring")
#: Per robot: chi1, chi2, and the take-over offsets of v1 and v2; one clock before them all.
PER_ROBOT = 4
EPS = 1e-12


#: Robots up to which the default V is its two arms; from one more, the V filled row by row.
V_OPEN = 9


def _wedge(n: int, spacing: float) -> np.ndarray:
    """A V filled row by row: row k (k spacings behind the leader) holds k + 1 robots at
    2 spacings from each other, its outermost first (left, right), then inwards."""
    pts: list[tuple[float, float]] = []
    row = 0
    while len(pts) < n:
        lo, hi, order = 0, row, []
        while lo <= hi:
            order += [lo] if lo == hi else [lo, hi]
            lo, hi = lo + 1, hi - 1
        pts += [(-spacing * row, spacing * (2 * j - row)) for j in order]
        row += 1
    return np.array(pts[:n])


def default_offsets(n: int, shape: int, spacing: float) -> np.ndarray:
    """(n, 2) offsets of a formation `SHAPES`; robot 1 (the leader) at 0."""
    k = np.arange(n)
    if shape == 0:  # Table 5-1's V: robots 2 and 3 at (-0.5, -0.5), (-0.5, 0.5), then rows behind
        if n > V_OPEN:
            # Its arms alone put robot N some N/2 spacings behind and aside, 35 m at 100 robots,
            # whose place swings round at 71 m/s as the formation turns at 2 rad/s: filled in,
            # the farthest is some sqrt(N) spacings away (9 m at 100 robots).
            return _wedge(n, spacing)
        row = (k + 1) // 2
        side = np.where(k % 2 == 1, -1.0, 1.0)
        return np.column_stack([-spacing * row, side * spacing * row])
    if shape == 1:  # abreast: alternately left and right of the leader
        row = (k + 1) // 2
        side = np.where(k % 2 == 1, -1.0, 1.0)
        return np.column_stack([np.zeros(n), side * spacing * row])
    if shape == 2:  # a square grid behind the leader
        cols = max(1, math.ceil(math.sqrt(n)))
        g = np.column_stack([-(k // cols) * spacing, (k % cols - (cols - 1) / 2) * spacing])
        return g - g[0]
    # a ring around the leader's reference, robot 1 on it too
    if n == 1:
        return np.zeros((1, 2))
    a = 2 * np.pi * k / n
    rad = spacing * n / (2 * np.pi) if n > 6 else spacing
    return np.column_stack([rad * np.cos(a), rad * np.sin(a)])


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def path_point(p: dict, t) -> tuple[tuple, tuple, tuple, tuple]:
    """Position and its first three derivatives of the virtual leader's path at ``t``
    (without the set-point shift), each a pair of expressions."""
    A, w = p["A"], p["omega"]
    ph = w * t + p["phase"]
    c, s = ca.cos(ph), ca.sin(ph)
    c2, s2 = ca.cos(2 * ph), ca.sin(2 * ph)
    circle = ((A * c, A * s), (-A * w * s, A * w * c), (-A * w**2 * c, -A * w**2 * s),
              (A * w**3 * s, -A * w**3 * c))
    eight = ((A * s, A * s * c), (A * w * c, A * w * c2), (-A * w**2 * s, -2 * A * w**2 * s2),
             (-A * w**3 * c, -4 * A * w**3 * c2))
    ux, uy = ca.cos(p["psi"]), ca.sin(p["psi"])
    v = p["v_line"]
    line = ((v * t * ux, v * t * uy), (v * ux, v * uy), (0, 0), (0, 0))
    drawn = drawn_path(p, ph, w)
    kind = p["path"]
    out = []
    for a, b, cc, dd in zip(circle, eight, line, drawn, strict=True):
        out.append(tuple(ca.if_else(kind == 0, a[m], ca.if_else(
            kind == 1, b[m], ca.if_else(kind == 2, cc[m], dd[m]))) for m in range(2)))
    (P, V, Acc, J) = out
    shifted = kind < 2.5  # a drawn path's waypoints are where they are drawn
    P = (P[0] + ca.if_else(shifted, p["c1"], 0), P[1] + ca.if_else(shifted, p["c2"], 0))
    return P, V, Acc, J


def drawn_path(p: dict, ph, w) -> tuple[tuple, ...]:
    """The closed path through the waypoints (wx_j, wy_j) at the phases 2 pi j / K: their
    trigonometric interpolation (K odd, harmonics 1 to (K - 1) / 2), smooth with analytic
    derivatives; position and three derivatives at the phase ``ph`` turning at ``w``."""
    K = WAYPOINTS
    phis = [2 * np.pi * j / K for j in range(K)]
    out = []
    for axis in "xy":
        pts = [p[f"w{axis}_{j + 1}"] for j in range(K)]
        x = sum(pts) / K
        dx = d2x = d3x = 0
        for k in range(1, (K - 1) // 2 + 1):
            a = 2 / K * sum(v * math.cos(k * f) for v, f in zip(pts, phis, strict=True))
            b = 2 / K * sum(v * math.sin(k * f) for v, f in zip(pts, phis, strict=True))
            ck, sk = ca.cos(k * ph), ca.sin(k * ph)
            x += a * ck + b * sk
            dx += w * k * (b * ck - a * sk)
            d2x -= w**2 * k**2 * (a * ck + b * sk)
            d3x += w**3 * k**3 * (a * sk - b * ck)
        out.append((x, dx, d2x, d3x))
    return tuple((out[0][m], out[1][m]) for m in range(4))


def _turn(V, Acc):
    """Heading and turn rate of a path with velocity ``V`` and acceleration ``Acc``."""
    n2 = ca.fmax(V[0] ** 2 + V[1] ** 2, EPS)
    return ca.atan2(V[1], V[0]), _cross(V, Acc) / n2


def leader(p: dict, t) -> dict[str, Any]:
    """The virtual leader at ``t``: position, velocity, acceleration, heading, turn rate and
    its derivative, analytic or by the finite differences (5-63)-(5-68)."""
    P, V, Acc, J = path_point(p, t)
    n2 = ca.fmax(V[0] ** 2 + V[1] ** 2, EPS)
    heading, w = _turn(V, Acc)
    dw = _cross(V, J) / n2 - 2 * _cross(V, Acc) * (V[0] * Acc[0] + V[1] * Acc[1]) / n2**2
    tau = p["tau"]
    Ps = [path_point(p, t - k * tau)[0] for k in range(4)]

    def fd(k):  # velocity and acceleration at t - k tau from backward differences
        v = tuple((Ps[k][m] - Ps[k + 1][m]) / tau for m in range(2))
        a = tuple((Ps[k][m] - 2 * Ps[k + 1][m] + Ps[k + 2][m]) / tau**2 for m in range(2))
        return v, a

    Vf, Af = fd(0)
    Vf1, Af1 = fd(1)
    head_f, w_f = _turn(Vf, Af)
    w_f1 = _turn(Vf1, Af1)[1]
    dw_f = (w_f - w_f1) / tau  # (5-63)
    use_fd = p["derivs"] > 0.5

    def pick(a, b):
        return ca.if_else(use_fd, b, a)

    return {"P": P, "V": tuple(pick(V[m], Vf[m]) for m in range(2)),
            "A": tuple(pick(Acc[m], Af[m]) for m in range(2)),
            "heading": pick(heading, head_f), "w": pick(w, w_f), "dw": pick(dw, dw_f)}


def _swarm_size(plant: Any) -> int:
    """N of a plant laid out like `plants/swarm.py` (poses x1_i, x2_i, x3_i; inputs v1_i, v2_i);
    raise ValueError otherwise."""
    states = [v.name for v in plant.states]
    inputs = [v.name for v in plant.inputs]
    n = len(inputs) // 2
    want_x = [f"x{k}_{i}" for i in range(1, n + 1) for k in (1, 2, 3)]
    want_u = [f"v{k}_{i}" for i in range(1, n + 1) for k in (1, 2)]
    if n < 1 or states != want_x or inputs != want_u or not plant.measurable_state:
        raise ValueError("the flocking law drives a swarm of unicycles (the plant swarm)")
    return n


@register_controller
class Flocking(Controller):
    name = "flocking"
    title = "Flocking (flatness-based, chapter 5)"
    summary = "Each robot tracks its place in a formation behind a virtual leader; avoidance."
    decentralised = False
    # r_cx, r_cy shift the path: set to the centroid on closing the loop, they moved Table 5-1's
    # circle from (2, 2) to (4.83, 4.17), off the arena.
    setpoint_tracking = False
    doc = DOC
    parameters = (
        Parameter("k1", "k1", "1/s²", -100.0, -1e4, 1e4, "Position gain in x1"),
        Parameter("k2", "k2", "1/s", -20.0, -1e3, 1e3, "Velocity gain in x1"),
        Parameter("k3", "k3", "1/s²", -100.0, -1e4, 1e4, "Position gain in x2"),
        Parameter("k4", "k4", "1/s", -20.0, -1e3, 1e3, "Velocity gain in x2"),
        Parameter("kp", "kp", "1/s", 2.0, 0.0, 1e3, "Heading gain"),
        Parameter("path", "path", "", 0, 0, len(PATHS) - 1, "The virtual leader's path",
                  kind="int", choices=PATHS),
        Parameter("c1", "c1", "m", 2.0, -100.0, 100.0, "Path centre (start of a line), x"),
        Parameter("c2", "c2", "m", 2.0, -100.0, 100.0, "Path centre (start of a line), y"),
        Parameter("A", "A", "m", 1.0, 0.0, 100.0, "Radius of the circle, size of the eight",
                  shown_when=(("path", (0.0, 1.0)),)),
        Parameter("omega", "ω", "rad/s", 2.0, -50.0, 50.0, "Angular rate along the path",
                  shown_when=(("path", (0.0, 1.0, 3.0)),)),
        Parameter("phase", "φ", "rad", 0.0, -10.0, 10.0, "Phase at t = 0",
                  shown_when=(("path", (0.0, 1.0, 3.0)),)),
        Parameter("v_line", "v_L", "m/s", 0.5, -10.0, 10.0, "Speed along the line",
                  shown_when=(("path", (2.0,)),)),
        Parameter("psi", "ψ", "rad", 0.0, -10.0, 10.0, "Direction of the line",
                  shown_when=(("path", (2.0,)),)),
        *(Parameter(f"w{axis}_{j}", f"w{axis} {j}", "m",
                    round(2.0 + (math.cos if axis == "x" else math.sin)(
                        2 * math.pi * (j - 1) / WAYPOINTS), 6), -100.0, 100.0,
                    f"Waypoint {j} of a drawn path, {axis}", shown_when=(("path", (3.0,)),))
          for j in range(1, WAYPOINTS + 1) for axis in "xy"),
        Parameter("leader", "leader", "", 1, 0, 1, "Who leads: a virtual leader, or robot 1 "
                  "on the path with offset 0", kind="int", choices=("virtual", "robot 1")),
        Parameter("formation", "formation", "", 1, 0, 1, "Offsets fixed in the arena or turning "
                  "with the path", kind="int", choices=("non-rotating", "rotating")),
        Parameter("frame", "frame", "", 1, 0, 1, "Angle that turns a rotating formation",
                  kind="int", choices=("path heading", "robot 1's heading (5-51)"),
                  shown_when=(("formation", (1.0,)),)),
        Parameter("derivs", "derivatives", "", 0, 0, 1, "The path's derivatives", kind="int",
                  choices=("analytic", "finite differences (5-63)-(5-68)")),
        Parameter("tau", "τ", "s", 0.01, 1e-4, 1.0, "Step of the finite differences",
                  log=True, shown_when=(("derivs", (1.0,)),)),
        Parameter("avoid", "avoidance", "", 2, 0, len(AVOID) - 1, "Collision avoidance switch",
                  live=False, kind="int", choices=AVOID),
        Parameter("r", "r", "m", 0.3, 0.0, 10.0, "Inner radius: full avoidance within it"),
        Parameter("R", "R", "m", 0.5, 0.01, 20.0, "Outer radius: avoidance starts within it"),
        Parameter("leader_avoids", "leader avoids", "", 1.0, 0.0, 1.0,
                  "Robot 1 avoids too when it leads", kind="bool"),
        Parameter("obstacles", "avoid obstacles", "", 1.0, 0.0, 1.0,
                  "Obstacles push like robots", kind="bool"),
        Parameter("bumpless", "bumpless", "", 1.0, 0.0, 1.0,
                  "Take over from the inputs applied (else start chi at chi_0)", kind="bool"),
        Parameter("tau_b", "τ_b", "s", 0.2, 1e-3, 100.0,
                  "Decay of the take-over difference", log=True,
                  shown_when=(("bumpless", (1.0,)),)),
        Parameter("chi1_0", "χ1(0)", "m/s", 2.0, -100.0, 100.0, "chi1 at take-over",
                  shown_when=(("bumpless", (0.0,)),)),
        Parameter("chi2_0", "χ2(0)", "m/s", 1.0, -100.0, 100.0, "chi2 at take-over",
                  shown_when=(("bumpless", (0.0,)),)),
        Parameter("shape", "shape", "", 0, 0, len(SHAPES) - 1,
                  "Formation the default offsets make", live=False, kind="int", choices=SHAPES),
        Parameter("spacing", "spacing", "m", 0.5, 0.01, 10.0, "Distance between neighbours "
                  "in the default offsets", live=False),
    )

    @classmethod
    def structure_for(cls, plant: Any) -> ControlStructure | None:
        try:
            _swarm_size(plant)
        except ValueError:
            return None
        return ControlStructure(tuple(v.name for v in plant.inputs), ("cx", "cy"))

    @classmethod
    def contract_plants(cls) -> list[Any]:
        from vcl.plants.swarm import Swarm

        return [Swarm({"N": 1}), Swarm({"N": 3})]

    @classmethod
    def check_params(cls, params):
        if params["r"] >= params["R"]:
            raise ParameterError("r", f"r = {params['r']:g} m must be below R = "
                                 f"{params['R']:g} m")

    def build(self, plant: Any) -> None:
        n = self.n = _swarm_size(plant)
        if tuple(self.structure.mvs) != tuple(v.name for v in plant.inputs):
            raise ValueError("the flocking law drives every robot's v1 and v2, in order")
        outs = [v.name for v in plant.outputs]
        self._shift = [outs.index(c) if c in outs else None for c in ("cx", "cy")]
        self._cv = {c: k for k, c in enumerate(self.structure.cvs)}
        dist = [v.name for v in plant.disturbances if v.measured]
        self._obst = [tuple(dist.index(f"o{k}_{c}") for c in "xyr")
                      for k in range(1, 10) if all(f"o{k}_{c}" in dist for c in "xyr")]
        params = getattr(self, "params", None) or {}
        shape = int(params.get("shape", type(self)._default("shape")))
        spacing = float(params.get("spacing", type(self)._default("spacing")))
        offs = default_offsets(n, shape, spacing)
        per_robot = []
        for i in range(1, n + 1):
            for k in (1, 2):
                per_robot.append(Parameter(
                    f"d{k}_{i}", f"δ{k} {i}", "m", round(float(offs[i - 1, k - 1]), 6),
                    -100.0, 100.0, f"Robot {i}'s offset {'along' if k == 1 else 'across'} "
                    "the formation"))
        self.parameters = (*type(self).parameters, *per_robot)
        self.nx = 1 + PER_ROBOT * n
        self._numeric = None
        avoid = int(params.get("avoid", type(self)._default("avoid")))
        self.chunk_size = pairs.chunk_size(n) if avoid and n > 1 else 0

    @classmethod
    def _default(cls, name: str) -> float:
        return next(p.default for p in cls.parameters if p.name == name)

    def __init__(self, params=None, plant=None, structure=None, *, carry=False):
        # The default offsets follow shape and spacing: build reads them from the given params.
        self.params = dict(params or {})
        super().__init__(params, plant, structure, carry=carry)

    @classmethod
    def convert_params(cls, old, changes):
        """A new shape or spacing gives new default offsets: drop the old ones."""
        new = {**old, **changes}
        if "shape" in changes or "spacing" in changes:
            new = {k: v for k, v in new.items() if not (k[:1] == "d" and "_" in k)}
        return new, []

    # -- the law ---------------------------------------------------------------------------
    def law(self, xc, sig: Signals, p) -> list:
        """``[u, d(xc)/dt, u without the take-over offsets, reference velocities, d(chi)/dt]``
        (columns, robot after robot): the leader and the formation's rotation here, once for
        all robots; each robot's arithmetic in one call of `robots.robots_function`."""
        n = self.n
        t = xc[0]
        L = leader(p, t)
        shift = [sig.r[self._cv[c]] if c in self._cv else 0 for c in ("cx", "cy")]
        P = (L["P"][0] + shift[0], L["P"][1] + shift[1])
        rotating = p["formation"] > 0.5
        theta = ca.if_else(p["frame"] > 0.5, sig.x[2], L["heading"])
        w, dw = L["w"], L["dw"]
        # A non-rotating formation is the rotating one's arithmetic with the angle 0 and the
        # turn rate 0 (the same numbers: d1 * 1 - d2 * 0 is d1), switched once for all robots.
        turn = [ca.if_else(rotating, ca.cos(theta), 1), ca.if_else(rotating, ca.sin(theta), 0),
                ca.if_else(rotating, w, 0), ca.if_else(rotating, dw, 0),
                ca.if_else(rotating, w**2, 0)]
        robot1_leads = p["leader"] > 0.5
        keep = ca.logic_or(ca.logic_not(robot1_leads), p["leader_avoids"] > 0.5)
        scalars = [t, *P, *L["V"], *L["A"], *turn, p["k1"], p["k2"], p["k3"], p["k4"], p["kp"],
                   p["tau_b"], keep, p["r"], p["R"]]
        offsets = [ca.if_else(robot1_leads, 0, p["d1_1"]), ca.if_else(robot1_leads, 0, p["d2_1"])]
        offsets += [p[f"d{k}_{i}"] for i in range(2, n + 1) for k in (1, 2)]
        avoid = int(self.params["avoid"])
        q = obs = ca.DM(0, 1)
        if avoid:
            # The pairs' and obstacles' push sums only the pairs on the neighbour lists of this
            # chunk (`pairs`): the same numbers as the sum over every pair, which it runs
            # without lists (`numeric`).
            q = sig.chunk if sig.chunk is not None else ca.DM.zeros(pairs.chunk_size(n))
            on = ca.if_else(p["obstacles"] > 0.5, 1, 0)
            obs = ca.vertcat(*[sig.d[j[m]] for m in range(3) for j in self._obst], on)
        fn = robots.robots_function(n, avoid, len(self._obst))
        return fn(column(sig.x), ca.vertcat(*[xc[k] for k in range(1, self.nx)]),
                  ca.vertcat(*offsets), ca.vertcat(*scalars), q, obs)

    def _traced(self, xc, sig, p):
        """`law` for these symbols, traced once: the engine asks for `output` and `deriv` of
        the same stage."""
        memo = getattr(self, "_memo", None)
        if memo is not None and memo[0] is xc and memo[1] is sig and memo[2] is p:
            return memo[3]
        out = self.law(xc, sig, p)
        self._memo = (xc, sig, p, out)
        return out

    def output(self, xc, sig, p, dt):
        return ca.vertsplit(self._traced(xc, sig, p)[0])

    def deriv(self, xc, sig, p, dt):
        dxc = self._traced(xc, sig, p)[1]
        self._memo = None  # the stage is traced: keep no expression graph alive
        return [1, *ca.vertsplit(dxc)]  # the clock, then each robot's four

    def chunk_values(self, x, xc, p, seconds):
        """The neighbour lists (`pairs.neighbours`) for a chunk of ``seconds``: each robot on
        the straight path of its present velocity, within a margin of 1 cm plus twice what its
        present acceleration would take it off that path (``a T^2``, ``a`` from the law at the
        chunk's start, without set points or obstacles); a robot that strays further makes the
        step sum every pair until the next chunk."""
        n = self.n
        names = [q.name for q in self.parameters]
        r, R = float(p[names.index("r")]), float(p[names.index("R")])
        per = np.asarray(xc[1:], dtype=float).reshape(n, PER_ROBOT)
        poses = np.asarray(x, dtype=float).reshape(n, 3)
        nr = len(self.structure.cvs)
        nd = sum(1 for v in self.plant.disturbances if v.measured)
        u, _, dchi = self.numeric()(xc, x, np.zeros(nr), np.zeros(nd), p)
        u = np.asarray(u, dtype=float).reshape(n, 2) + per[:, 2:4]
        dchi = np.asarray(dchi, dtype=float).reshape(n, 2)
        vel = u[:, :1] * np.column_stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])])
        # The acceleration's parts along and across the heading, v1' and v1 v2 (v1 = |chi| + b1,
        # b1' = -b1 / tau_b): half the bound |chi'| + |v1 v2| on a circle, which kept the
        # lists of 200 robots in the V at 16 instead of 8.
        chi = per[:, :2]
        tau_b = float(p[names.index("tau_b")])
        along = (chi * dchi).sum(axis=1) / np.maximum(np.hypot(chi[:, 0], chi[:, 1]), EPS) \
            - per[:, 2] / tau_b
        accel = np.hypot(along, u[:, 0] * u[:, 1])
        margin = 0.01 + accel * seconds**2
        ok = np.isfinite(vel).all(axis=1) & np.isfinite(margin)
        vel[~ok], margin[~ok] = 0.0, 0.0  # the check fails for it: every pair is summed
        reach = pairs.reach(int(self.params["avoid"]), r, R)
        return pairs.neighbours(poses[:, :2], vel, margin, reach, float(xc[0]),
                                seconds).vector()

    # -- numbers ---------------------------------------------------------------------------
    def numeric(self) -> ca.Function:
        """``(xc, x, r, d, p) -> (u without offsets, reference velocities (2N), d(chi)/dt
        (2N))``, every pair summed."""
        if self._numeric is None:
            plant = self.plant
            xc = ca.SX.sym("xc", self.nx)
            x = ca.SX.sym("x", len(plant.states))
            r = ca.SX.sym("r", len(self.structure.cvs))
            nd = sum(1 for v in plant.disturbances if v.measured)
            d = ca.SX.sym("d", nd)
            ps = {q.name: ca.SX.sym(q.name) for q in self.parameters}
            sig = Signals(r=r, y=None, bias=None, d=d, x=x)
            out = self.law(xc, sig, ps)
            self._numeric = ca.Function("flock", [xc, x, r, d, ca.vertcat(*ps.values())],
                                        out[2:])
        return self._numeric

    def initial_state(self, sig: Signals, p, dt):
        n = self.n
        pv = np.array([p[q.name] for q in self.parameters], dtype=float)
        xc = np.zeros(self.nx)
        old = sig.xc
        carried = old is not None and len(old) == self.nx
        if carried:
            xc[:] = old
        else:
            xc[0] = sig.t
        x, r = np.asarray(sig.x, dtype=float), np.asarray(sig.r, dtype=float)
        d = np.asarray(sig.d if sig.d is not None else np.zeros(0), dtype=float)
        if not carried:
            if p["bumpless"]:
                _, vr, _ = self.numeric()(xc, x, r, d, pv)
                vr = np.asarray(vr).reshape(n, 2)
                for i in range(n):
                    v = vr[i]
                    if np.hypot(*v) < 1e-6:  # a reference at rest: chi along the heading
                        v = 1e-3 * np.array([np.cos(x[3 * i + 2]), np.sin(x[3 * i + 2])])
                    xc[1 + PER_ROBOT * i : 3 + PER_ROBOT * i] = v
            else:
                for i in range(n):
                    xc[1 + PER_ROBOT * i : 3 + PER_ROBOT * i] = (p["chi1_0"], p["chi2_0"])
        if p["bumpless"]:
            u_law = np.asarray(self.numeric()(xc, x, r, d, pv)[0]).ravel()
            b = np.asarray(sig.u, dtype=float) - u_law
            for i in range(n):
                xc[3 + PER_ROBOT * i : 5 + PER_ROBOT * i] = b[2 * i : 2 * i + 2]
        elif not carried:
            for i in range(n):
                xc[3 + PER_ROBOT * i : 5 + PER_ROBOT * i] = 0.0
        return xc, np.asarray(sig.bias, dtype=float)

    # -- analysis --------------------------------------------------------------------------
    @staticmethod
    def error_poles(p) -> tuple[np.ndarray, np.ndarray]:
        """Roots of s² - k2 s - k1 and s² - k4 s - k3: the linear position-error dynamics."""
        return (np.roots([1.0, -p["k2"], -p["k1"]]), np.roots([1.0, -p["k4"], -p["k3"]]))

    def design_dynamics(self, p) -> list[DesignDynamics]:
        """The position error per axis with ``x' = chi``: ``e'' = k2 e' + k1 e`` (x1) and
        ``e'' = k4 e' + k3 e`` (x2); as the robot's response to a step of its reference
        position alone, ``X/X_ref = -k1 / (s^2 - k2 s - k1)``."""
        out = []
        for axis, kp_, kv in (("x1", "k1", "k2"), ("x2", "k3", "k4")):
            out.append(DesignDynamics(
                f"Position error in {axis} (s² - {kv} s - {kp_})",
                (-float(p[kp_]),), (1.0, -float(p[kv]), -float(p[kp_])),
                step=f"a unit step of the reference position {axis}_ref (its derivatives not "
                     "fed forward): the robot's position",
                advice=f"make both {kp_} and {kv} negative"))
        return out

    def notes(self) -> list[str]:
        out = list(super().notes())
        for axis, poles in zip(("x1", "x2"), self.error_poles(self.params), strict=True):
            worst = float(np.max(poles.real))
            if worst >= 0:
                out.append(f"The {axis} error dynamics are unstable (a pole at Re s = "
                           f"{worst:.3g}): make both gains of {axis} negative.")
        return out
