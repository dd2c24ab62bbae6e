"""A swarm of N unicycle robots in a bounded arena (seed chapter 5, (5-9))."""

from __future__ import annotations

import functools
from dataclasses import replace

import casadi as ca
import numpy as np

from vcl import Parameter, Plant, Variable, read_asset, register_plant
from vcl.columns import column, interleave, split

DOC = r"""
## Robot swarm

$N$ two-wheeled robots, each a unicycle (seed (5-9)): robot $i$ at $(x_{1i}, x_{2i})$ with
heading $x_{3i}$ is driven by its linear speed $v_{1i}$ and turn rate $v_{2i}$,

$$\dot x_{1i} = v_{1i}\cos x_{3i}, \qquad \dot x_{2i} = v_{1i}\sin x_{3i}, \qquad
\dot x_{3i} = v_{2i}, \qquad i = 1 \dots N.$$

The number of robots $N$ (1 to 200) is a structural parameter: changing it rebuilds the plant
and restarts the run. The arena is a rectangle of **width** by **height** metres with its corner
at the origin; it is drawn, and robots may leave it (nothing stops them).

**Manual.** Each robot has its own pair of inputs; with **all as robot 1** on, every robot
moves with robot 1's ($v_{1,1}$, $v_{2,1}$), so one pair of sliders or signals drives the whole
swarm (switch it off before closing a loop that drives each robot).

**Actuator limits.** With **limits** on, each robot's speed is clipped to
$|v_{1i}| \le v_{max}$ and its turn rate to $|v_{2i}| \le \omega_{max}$ (the record keeps the
commanded values; the derived output $n_{sat}$ counts the robots being clipped).

**Obstacles.** Three circular obstacles, each given by its centre and radius as disturbances
$o_{k,x}, o_{k,y}, o_{k,r}$ (a radius of 0: no obstacle). They are signals: a constant places an
obstacle, a sine moves it. Robots pass through them (nothing physical stops them); the
controller sees them and may steer around, and $n_{hit}$ counts the robots inside one. On the
arena an obstacle is dragged to a new place, or placed from the form under it (**Obstacle**,
**obstacle x**, **obstacle y**, **obstacle radius**, **Place obstacle**): either makes its
signals constants there.

**Malfunction.** Robot number **fault robot** (0: none) disobeys its inputs from **fault start**
for **fault for** seconds: it stops, spins at **fault ω**, drives straight on at **fault v**, or is
carried (as by a hand) to $(f_x, f_y)$ at the rate **carry rate**. On the arena, a robot dragged
with the mouse is carried where it is dropped (for 1 s); the form above the arena does the same
from the keyboard and starts the other malfunctions now, for a set time.

**Start.** The poses at $t = 0$: Table 5-1 (the leader at (3, 2), robots 2 and 3 at (2, 2) and
(3.5, 2.5), every heading 0; further robots on a grid), a grid, random (from **seed**) or a ring.

### Derived outputs

Computed from the poses and the inputs in every step (no controller sees them):
the closest distance $d_{min}$ between two robots and which pair it is ($i_{min}, j_{min}$), the
number of pairs closer than the collision distance $d_{col}$ ($n_{col}$), the centroid
$(\bar x_1, \bar x_2)$ and the spread (RMS distance from the centroid), the largest speed and
turn rate commanded ($|v_1|_{max}$, $|v_2|_{max}$), $n_{sat}$ and $n_{hit}$. The centroid is
also an output (a controller may be given set points for it).

**Formation offsets.** With **Drag offsets** pressed, dragging a robot on the arena moves its
place in the flocking law's formation instead of carrying it: its offsets $\delta_{1i},
\delta_{2i}$ become those whose reference lies at the drop (the Controller tab's δ fields are
the keyboard equivalent).

**Arena.** Below the arena, **Distances** plots the distances between robots 1-3 (Figures
5-6 to 5-8 of the seed; or robots 1-5, or the closest pair $d_{min}$) over the last 10 s of
simulated time, with the flocking law's $r$ and $R$ (else $d_{col}$) drawn across. With many
robots, **Charted variables** on the Simulation tab chooses whose variables the chart draws
(robots 1-3 from 11 robots up); all of them stay recorded.

**Record.** The poses of every robot and the inputs of the first ten are recorded by default;
**record** can keep only the first ten robots (a long run of 100 robots; the arena then draws
those ten) or everything.
"""

#: Robots whose inputs are recorded by default (and whose poses the smallest record keeps).
RECORD_FIRST = 10
#: Obstacle slots (each three disturbances: centre and radius).
OBSTACLES = 3
#: Start layouts, the `start` parameter's values.
STARTS = ("Table 5-1", "grid", "random", "ring")
FAULTS = ("stop", "spin", "drive straight", "carried to (fx, fy)")
RECORDS = ("first 10 robots", "every pose, first 10 inputs", "everything")
#: Table 5-1's initial poses of the leader and robots 2 and 3.
TABLE_5_1 = ((3.0, 2.0, 0.0), (2.0, 2.0, 0.0), (3.5, 2.5, 0.0))
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2",
           "#17becf", "#bcbd22", "#7f7f7f")


def _grid(n: int, width: float, height: float) -> np.ndarray:
    """``n`` points on a grid filling the arena with a margin, row by row."""
    cols = int(np.ceil(np.sqrt(n * width / height)))
    rows = int(np.ceil(n / cols))
    xs = np.linspace(0.1 * width, 0.9 * width, cols) if cols > 1 else np.array([width / 2])
    ys = np.linspace(0.1 * height, 0.9 * height, rows) if rows > 1 else np.array([height / 2])
    return np.array([(xs[k % cols], ys[k // cols]) for k in range(n)])


def start_poses(n: int, start: int, width: float, height: float, seed: int) -> np.ndarray:
    """The (n, 3) poses of a start layout (`STARTS`)."""
    if start == 0:
        poses = np.zeros((n, 3))
        k = min(n, len(TABLE_5_1))
        poses[:k] = TABLE_5_1[:k]
        if n > k:
            poses[k:, :2] = _grid(n, width, height)[k:]
        return poses
    if start == 2:
        rng = np.random.default_rng(int(seed))
        xy = rng.uniform((0.05 * width, 0.05 * height), (0.95 * width, 0.95 * height), (n, 2))
        return np.column_stack([xy, rng.uniform(-np.pi, np.pi, n)])
    if start == 3:
        a = 2 * np.pi * np.arange(n) / n
        rad = 0.4 * min(width, height)
        return np.column_stack([width / 2 + rad * np.cos(a), height / 2 + rad * np.sin(a),
                                a + np.pi / 2])
    return np.column_stack([_grid(n, width, height), np.zeros(n)])


def _clip(v, limit):
    return ca.fmin(ca.fmax(v, -limit), limit)


#: The parameters `motion` takes, in order.
MOTION = ("fault_start", "fault_for", "fault_kind", "same", "limits", "v_max", "w_max",
          "fault_robot", "fault_v", "fault_w", "carry_rate", "fx", "fy")
#: The parameters `derived_outputs` takes, in order.
DERIVE = ("limits", "v_max", "w_max", "d_col")


@functools.lru_cache(maxsize=16)
def motion(n: int) -> ca.Function:
    """``(t, x (3n), u (2n), s) -> dx/dt (3n)`` of ``n`` unicycles, ``s`` the `MOTION`
    parameters: each robot's inputs, clipped when the limits are on, then the malfunction (stop,
    spin, drive straight, or carried to (fx, fy)). Vector operations over the robots (MX),
    called from the compiled step, never inlined (they run some 4x faster than one scalar
    operation per robot)."""
    t, x, u = ca.MX.sym("t"), ca.MX.sym("x", 3 * n), ca.MX.sym("u", 2 * n)
    s = ca.MX.sym("s", len(MOTION))
    q = dict(zip(MOTION, ca.vertsplit(s), strict=True))
    x1, x2, x3 = split(x, 3)
    v, w = split(u, 2)
    same = q["same"] > 0.5
    # Robot 1 keeps its own inputs; with "all as robot 1" every other robot takes them.
    v = ca.if_else(same, ca.repmat(v[0], n, 1), v)
    w = ca.if_else(same, ca.repmat(w[0], n, 1), w)
    lim = q["limits"] > 0.5
    v = ca.if_else(lim, _clip(v, q["v_max"]), v)
    w = ca.if_else(lim, _clip(w, q["w_max"]), w)
    on = ca.logic_and(t >= q["fault_start"], t < q["fault_start"] + q["fault_for"])
    kind = q["fault_kind"]
    bad = ca.logic_and(on, q["fault_robot"] == ca.DM(np.arange(1.0, n + 1)))
    v = ca.if_else(bad, ca.if_else(kind == 2, q["fault_v"], 0), v)
    w = ca.if_else(bad, ca.if_else(kind == 1, q["fault_w"], 0), w)
    carried = ca.logic_and(bad, kind == 3)
    k = q["carry_rate"]
    dx1 = ca.if_else(carried, k * (q["fx"] - x1), v * ca.cos(x3))
    dx2 = ca.if_else(carried, k * (q["fy"] - x2), v * ca.sin(x3))
    dx = interleave(dx1, dx2, w)
    return ca.Function(f"motion{n}", [t, x, u, s], [dx], {"never_inline": True})


@functools.lru_cache(maxsize=16)
def derived_outputs(n: int) -> ca.Function:
    """``(x (3n), u (2n), d (3 OBSTACLES), s) -> g`` of ``n`` robots, ``s`` the `DERIVE`
    parameters: the closest pair (its distance, its robots: the first pair in the order (1, 2),
    (1, 3), ..., (2, 3), ... at that distance) and the pairs closer than d_col, for two robots
    or more; then the spread, the largest speed and turn rate commanded, the robots clipped by
    the limits and those inside an obstacle. Vector operations (MX): the pairs' distances of
    200 robots are some 20,000 scalar operations at each recorded step otherwise."""
    x, u = ca.MX.sym("x", 3 * n), ca.MX.sym("u", 2 * n)
    d, s = ca.MX.sym("d", 3 * OBSTACLES), ca.MX.sym("s", len(DERIVE))
    q = dict(zip(DERIVE, ca.vertsplit(s), strict=True))
    x1, x2, _ = split(x, 3)
    v, w = split(u, 2)
    cx, cy = ca.sum1(x1) / n, ca.sum1(x2) / n
    spread = ca.sqrt(ca.sum1((x1 - cx) ** 2 + (x2 - cy) ** 2) / n)
    lim = q["limits"] > 0.5
    n_sat = ca.sum1(ca.if_else(ca.logic_and(lim, ca.logic_or(ca.fabs(v) > q["v_max"],
                                                             ca.fabs(w) > q["w_max"])), 1, 0))
    inside = ca.MX.zeros(n)
    for k in range(OBSTACLES):
        ox, oy, orad = d[3 * k], d[3 * k + 1], d[3 * k + 2]
        dist2 = (x1 - ox) ** 2 + (x2 - oy) ** 2
        inside = ca.logic_or(inside, ca.logic_and(orad > 0, dist2 < orad ** 2))
    rest = [spread, ca.mmax(ca.fabs(v)), ca.mmax(ca.fabs(w)), n_sat,
            ca.sum1(ca.if_else(inside, 1, 0))]
    if n > 1:
        i, j = np.triu_indices(n, 1)  # row by row: (1, 2), (1, 3), ..., (2, 3), ...
        dij = ca.sqrt((x1[i.tolist()] - x1[j.tolist()]) ** 2
                      + (x2[i.tolist()] - x2[j.tolist()]) ** 2)
        best = ca.mmin(dij)
        at = dij == best
        bi = ca.mmin(ca.if_else(at, ca.DM(i + 1.0), np.inf))
        bj = ca.mmin(ca.if_else(ca.logic_and(at, ca.DM(i + 1.0) == bi), ca.DM(j + 1.0), np.inf))
        n_col = ca.sum1(ca.if_else(dij < q["d_col"], 1, 0))
        rest = [best, bi, bj, n_col, *rest]
    return ca.Function(f"derived{n}", [x, u, d, s], [ca.vertcat(*rest)],
                       {"never_inline": True})


@register_plant
class Swarm(Plant):
    name = "swarm"
    title = "Robot swarm"
    summary = "N unicycle robots in an arena: poses out, speed and turn rate per robot in."
    doc = DOC
    animation = read_asset(__file__, ".js")
    time_scale = 10.0
    measurable_state = True  # the flocking law reads every robot's pose
    parameters = (
        Parameter("N", "N", "", 3, 1, 200, "Number of robots", live=False, kind="int"),
        Parameter("width", "width", "m", 6.0, 1.0, 100.0, "Arena width"),
        Parameter("height", "height", "m", 4.0, 1.0, 100.0, "Arena height"),
        Parameter("limits", "limits", "", 0.0, 0.0, 1.0,
                  "Clip each robot's speed and turn rate", kind="bool"),
        Parameter("v_max", "v_max", "m/s", 3.0, 0.01, 100.0, "Largest speed with limits on",
                  shown_when=(("limits", (1.0,)),)),
        Parameter("w_max", "ω_max", "rad/s", 10.0, 0.01, 1000.0,
                  "Largest turn rate with limits on", shown_when=(("limits", (1.0,)),)),
        Parameter("same", "all as robot 1", "", 0.0, 0.0, 1.0,
                  "Every robot moves with robot 1's inputs (one pair of sliders in Manual)",
                  kind="bool"),
        Parameter("d_col", "d_col", "m", 0.3, 0.0, 10.0,
                  "Collision distance: pairs closer than this are counted as collisions"),
        Parameter("start", "start", "", 0, 0, len(STARTS) - 1,
                  "Poses at t = 0 (applied on Clear)", kind="int", choices=STARTS),
        Parameter("seed", "seed", "", 1, 0, 10**6, "Seed of the random start", kind="int",
                  shown_when=(("start", (2.0,)),)),
        Parameter("fault_robot", "fault robot", "", 0, 0, 200,
                  "Robot that malfunctions (0: none)", kind="int"),
        Parameter("fault_kind", "fault kind", "", 0, 0, len(FAULTS) - 1,
                  "What the malfunctioning robot does", kind="int", choices=FAULTS),
        Parameter("fault_start", "fault start", "s", 5.0, 0.0, 1e6, "When the malfunction starts"),
        Parameter("fault_for", "fault for", "s", 3.0, 0.0, 1e6, "How long it lasts"),
        Parameter("fault_w", "fault ω", "rad/s", 6.0, -100.0, 100.0, "Turn rate of a spin",
                  shown_when=(("fault_kind", (1.0,)),)),
        Parameter("fault_v", "fault v", "m/s", 1.0, -10.0, 10.0,
                  "Speed of a robot that drives straight on",
                  shown_when=(("fault_kind", (2.0,)),)),
        Parameter("fx", "f_x", "m", 1.0, -100.0, 100.0, "Where a carried robot is taken (x)",
                  shown_when=(("fault_kind", (3.0,)),)),
        Parameter("fy", "f_y", "m", 1.0, -100.0, 100.0, "Where a carried robot is taken (y)",
                  shown_when=(("fault_kind", (3.0,)),)),
        Parameter("carry_rate", "carry rate", "1/s", 5.0, 0.1, 100.0,
                  "How fast a carried robot closes on (fx, fy)",
                  shown_when=(("fault_kind", (3.0,)),)),
        Parameter("record", "record", "", 1, 0, len(RECORDS) - 1,
                  "What the record keeps of each robot", live=False, kind="int", choices=RECORDS),
    )

    def build(self) -> None:
        n = self.n = int(self.params["N"])
        rec = int(self.params["record"])
        states, inputs = [], []
        for i in range(1, n + 1):
            c = PALETTE[(i - 1) % len(PALETTE)]
            pose = rec > 0 or i <= RECORD_FIRST
            states += [
                Variable(f"x1_{i}", f"x1_{i}", "m", c, "state", (0.0, 6.0),
                         f"Robot {i}: x position", recorded=pose),
                Variable(f"x2_{i}", f"x2_{i}", "m", c, "state", (0.0, 4.0),
                         f"Robot {i}: y position", recorded=pose),
                Variable(f"x3_{i}", f"x3_{i}", "rad", c, "state", (-np.pi, np.pi),
                         f"Robot {i}: heading", recorded=pose),
            ]
            inp = rec == 2 or i <= RECORD_FIRST
            inputs += [
                Variable(f"v1_{i}", f"v1_{i}", "m/s", c, "mv", (-3.0, 3.0),
                         f"Robot {i}: linear speed", recorded=inp),
                Variable(f"v2_{i}", f"v2_{i}", "rad/s", c, "mv", (-10.0, 10.0),
                         f"Robot {i}: turn rate", recorded=inp),
            ]
        self.states, self.inputs = tuple(states), tuple(inputs)
        self.outputs = (*(replace(v, role="pv") for v in self.states),
                        Variable("cx", "x̄1", "m", "#444444", "pv", (0.0, 6.0), "Centroid x"),
                        Variable("cy", "x̄2", "m", "#777777", "pv", (0.0, 4.0), "Centroid y"))
        self.pairings = {}
        for i in range(1, n + 1):
            self.pairings[f"v1_{i}"] = (f"x1_{i}", f"x2_{i}")
            self.pairings[f"v2_{i}"] = (f"x3_{i}",)
        self.disturbances = tuple(
            Variable(f"o{k}_{c}", f"o{k},{c}", "m", "#555555", "disturbance",
                     (0.0, 6.0 if c != "r" else 1.0), f"Obstacle {k}: {what}")
            for k in range(1, OBSTACLES + 1)
            for c, what in (("x", "centre x"), ("y", "centre y"), ("r", "radius (0: none)")))
        derived = [
            Variable("spread", "spread", "m", "#8c564b", "derived", (0.0, 3.0),
                     "RMS distance of the robots from their centroid"),
            Variable("v1_peak", "|v1|max", "m/s", "#1f77b4", "derived", (0.0, 5.0),
                     "Largest commanded speed of any robot"),
            Variable("v2_peak", "|v2|max", "rad/s", "#d62728", "derived", (0.0, 20.0),
                     "Largest commanded turn rate of any robot"),
            Variable("n_sat", "n_sat", "", "#ff7f0e", "derived", (0.0, float(n)),
                     "Robots whose inputs are clipped by the limits"),
            Variable("n_hit", "n_hit", "", "#7f7f7f", "derived", (0.0, float(n)),
                     "Robots inside an obstacle"),
        ]
        if n > 1:
            derived = [
                Variable("d_min", "d_min", "m", "#2ca02c", "derived", (0.0, 2.0),
                         "Closest distance between two robots"),
                Variable("i_min", "i_min", "", "#98df8a", "derived", (1.0, float(n)),
                         "First robot of the closest pair"),
                Variable("j_min", "j_min", "", "#98df8a", "derived", (1.0, float(n)),
                         "Second robot of the closest pair"),
                Variable("n_col", "n_col", "", "#e377c2", "derived", (0.0, float(n)),
                         "Pairs closer than the collision distance d_col"),
                *derived,
            ]
        self.derived = tuple(derived)

    # -- equations -------------------------------------------------------------------------
    def f(self, t, x, u, d, p):
        # One call of a vector function (`motion`) instead of some 30 scalar operations a robot
        # in every RK stage: the same arithmetic, a third of a 200-robot step's time.
        return motion(self.n)(t, column(x), column(u), ca.vertcat(*[p[k] for k in MOTION]))

    def h(self, t, x, u, d, p):
        n = self.n
        return [x[k] for k in range(3 * n)] + list(self._centroid(x))

    def _centroid(self, x):
        n = self.n
        return (sum(x[3 * i] for i in range(n)) / n, sum(x[3 * i + 1] for i in range(n)) / n)

    def derive(self, t, x, u, d, p):
        return list(ca.vertsplit(derived_outputs(self.n)(
            column(x), column(u), column(d), ca.vertcat(*[p[k] for k in DERIVE]))))

    def x0(self) -> np.ndarray:
        p = self.params
        poses = start_poses(self.n, int(p["start"]), p["width"], p["height"], int(p["seed"]))
        return poses.ravel()
