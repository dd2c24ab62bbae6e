"""Two interconnected tanks: a 2x2 MIMO plant for multiloop control (seed B.2.3, case 1).

Written as an instructor would add a plant: this one module (equations, documentation and the
animation as a JavaScript string), nothing else edited.
"""

from __future__ import annotations

import control

from vcl import Parameter, Plant, Variable, register_plant

DOC = r"""
## Two interconnected tanks

Two tanks exchange liquid through a connecting pipe; each has its own inflow $q_1$, $q_2$ (the
manipulated variables) and outflow, and one common disturbance flow $d$ enters both. The levels
$h_1$, $h_2$ are the process variables. All variables are **deviations** from a steady state, in
the scaled units of the seed's model (Coughanowr, *Process Systems Analysis and Control*,
p. 459; seed appendix B.2.3, case 1); time is in seconds. The model gives no steady state nor
pump size to deviate from, so it declares no actuator limits: set a controller's **u_min** and
**u_max** to study saturated pumps.

### Model

$$\dot h = A\,h + B\,q + B_d\,d, \qquad y = h,$$

$$A = \begin{pmatrix} a_{11} & a_{12} \\ a_{21} & a_{22} \end{pmatrix}
    = \begin{pmatrix} -3 & 2 \\ 4 & -5 \end{pmatrix}, \quad
  B = \begin{pmatrix} b_1 & 0 \\ 0 & b_2 \end{pmatrix}
    = \begin{pmatrix} 1 & 0 \\ 0 & 2 \end{pmatrix}, \quad
  B_d = b_d \begin{pmatrix} 1 \\ 1 \end{pmatrix}, \; b_d = 0.7$$

The off-diagonal entries $a_{12}$, $a_{21}$ are the interaction through the connecting pipe:
set them to zero and the tanks become two independent first-order processes.

### Open-loop behaviour

The poles are the eigenvalues of $A$: $-1$ and $-7$ (time constants 1 s and 0.14 s). The
transfer-function matrix is

$$G(s) = \frac{1}{s^2 + 8s + 7}\begin{pmatrix} s + 5 & 4 \\ 4 & 2s + 6 \end{pmatrix}, \qquad
G(0) = \frac{1}{7}\begin{pmatrix} 5 & 4 \\ 4 & 6 \end{pmatrix}.$$

### Pairing (seed 2.2.2)

Each inflow can control either level. The relative gain array of $G(0)$ has
$\lambda_{11} = 1 / \left(1 - \frac{g_{12} g_{21}}{g_{11} g_{22}}\right) = 30/14 \approx 2.14$:
pair $q_1 \to h_1$ and $q_2 \to h_2$ (the default). The crossed pairing has a negative relative
gain ($1 - \lambda_{11} \approx -1.14$): with integral action in both loops it cannot be
stable for every tuning, and closing or opening one loop changes the sign of the other loop's
gain. Try both in the Analysis tab: it shows the selected pair, while its poles and stability
are those of the whole two-loop system.

### Experiments

1. In Manual, step $q_1$ and watch both levels move (interaction); compare with $G(0)$.
2. In Auto with the default pairing and a PI controller, step the set point of $h_1$: the
   other loop rejects the disturbance that the first loop's action causes.
3. Swap the pairing and look for the controller gains that keep the loops stable.
"""

# The animation: two tanks with animated levels, their inflow valves, the connecting pipe and,
# in Auto, the level-sensor wires to the controller with a draggable set-point marker per loop.
ANIMATION = r"""
export default function create(root, ctx) {
  const { svg, fmt, variables: vars } = ctx;
  const col = (n, f) => vars[n]?.color ?? f;
  const el = svg("svg", { viewBox: "0 0 560 300", role: "group",
    "aria-label": "Two interconnected tanks: inflows, levels, connecting pipe and controller" });
  root.append(el);
  const add = (p, tag, a) => { const n = svg(tag, a); p.append(n); return n; };
  const T = [{ x: 120, name: "h1", mv: "q1" }, { x: 330, name: "h2", mv: "q2" }];
  const W = 110, TOP = 70, BOT = 230;
  let values = {}, state = {}, loops = [];
  // Each tank is empty at 0 and full at the top of its declared range (a deviation below zero
  // cannot be drawn as a level); the scale grows, as the DC motor's gauge does, when a value
  // leaves it, and a zero line then marks the steady state.
  const nice = (x) => { const p = 10 ** Math.floor(Math.log10(x));
    return [1, 2, 5, 10].find((k) => k * p >= x) * p; };
  const scales = {};
  const span = (name) => (scales[name] ??= [0, (vars[name]?.range ?? [-2, 2])[1] > 0
    ? vars[name].range[1] : 1]);
  const grow = (name, v) => {
    const s = span(name);
    if (!Number.isFinite(v) || (v >= s[0] && v <= s[1])) return;
    if (v > s[1]) s[1] = nice(v); else s[0] = -nice(-v);
  };
  const yOf = (name, v) => {
    const [lo, hi] = span(name);
    const f = Math.max(0, Math.min(1, (v - lo) / (hi - lo)));
    return BOT - f * (BOT - TOP);
  };
  const vOf = (name, y) => {
    const [lo, hi] = span(name);
    return lo + (BOT - Math.max(TOP, Math.min(BOT, y))) / (BOT - TOP) * (hi - lo);
  };
  function svgPoint(x, y) {
    const p = el.createSVGPoint(); p.x = x; p.y = y;
    return p.matrixTransform(el.getScreenCTM().inverse());
  }
  add(el, "rect", { x: 20, y: 10, width: 80, height: 40, rx: 6, fill: "#f3f5f8", stroke: "#556" });
  const ctlMode = add(el, "text", { x: 60, y: 35, "text-anchor": "middle", "font-size": 12,
    "font-weight": "bold", text: "MANUAL" });
  // connecting pipe between the tanks, at the bottom
  add(el, "rect", { x: T[0].x + W, y: BOT - 18, width: T[1].x - T[0].x - W, height: 10,
    fill: "#9fb4c8", stroke: "#556" });
  const flowText = add(el, "text", { x: (T[0].x + W + T[1].x) / 2, y: BOT + 10,
    "text-anchor": "middle", "font-size": 11, text: "" });
  const parts = T.map((t, k) => {
    const g = add(el, "g", {});
    add(g, "rect", { x: t.x, y: TOP - 10, width: W, height: BOT - TOP + 10, fill: "#fff",
      stroke: "#334", "stroke-width": 2 });
    const water = add(g, "rect", { x: t.x + 2, width: W - 4, fill: col(t.name, "#1f77b4"),
      opacity: 0.55 });
    // inflow pipe from above with its valve
    add(g, "path", { d: `M${t.x + 30} 20 V${TOP - 10}`, stroke: col(t.mv, "#d62728"),
      "stroke-width": 6, fill: "none" });
    add(g, "path", { d: `M${t.x + 22} 30 l16 12 v-12 l-16 12 z`, fill: col(t.mv, "#d62728") });
    const qText = add(g, "text", { x: t.x + 42, y: 38, "font-size": 12,
      fill: col(t.mv, "#d62728"), text: "" });
    const topText = add(g, "text", { x: t.x - 4, y: TOP + 4, "text-anchor": "end",
      "font-size": 10, fill: "#556", text: "" });
    const botText = add(g, "text", { x: t.x - 4, y: BOT + 4, "text-anchor": "end",
      "font-size": 10, fill: "#556", text: "" });
    const zero = add(g, "line", { x1: t.x, x2: t.x + W, stroke: "#556", "stroke-dasharray": "2 3",
      visibility: "hidden" });
    const hText = add(g, "text", { x: t.x + W / 2, y: BOT + 28, "text-anchor": "middle",
      "font-size": 13, fill: col(t.name, "#1f77b4"), text: "" });
    add(g, "text", { x: t.x + W / 2, y: BOT + 44, "text-anchor": "middle", "font-size": 11,
      text: `Tank ${k + 1}` });
    // the level-sensor wire back to the controller (cut in Manual)
    const wire = add(el, "path", { fill: "none", "stroke-width": 2 });
    // The handle's accessible name is this label alone; its value is announced as the slider's
    // value, and shown beside the label.
    const spText = add(el, "text", { x: t.x + W + 4, y: 0, "font-size": 11 });
    const spLabel = add(spText, "tspan", { id: `tt-sp-label-${k}`, text: "" });
    // The value on a second line: one line ran over the next tank's wall (100 units apart).
    const spValue = add(spText, "tspan", { x: t.x + W + 4, dy: "1.15em", text: "" });
    const sp = add(el, "rect", { x: t.x - 6, width: W + 12, height: 6, fill: "#fff",
      stroke: "#111", "stroke-width": 1.5, cursor: "ns-resize" });
    const o = {
      pv: t.name, labelId: `tt-sp-label-${k}`, unit: vars[t.name]?.unit ?? "",
      orientation: "vertical",
      min: () => span(o.pv)[0], max: () => span(o.pv)[1],
      step: () => (span(o.pv)[1] - span(o.pv)[0]) / 100,
      fromPointer: (x, y) => vOf(o.pv, svgPoint(x, y).y),
      current: () => values[o.r ?? "r"],
    };
    const handle = ctx.bindSetpoint(sp, o);
    return { t, water, qText, hText, topText, botText, zero, wire, sp, spText, spLabel, spValue,
      o, handle };
  });
  const loopText = add(el, "text", { x: 280, y: 292, "text-anchor": "middle", "font-size": 12,
    text: "" });
  return {
    update(vals, st) {
      values = vals; state = st;
      const auto = st.mode === "auto";
      loops = ctx.loops(st);
      ctlMode.textContent = auto ? "AUTO" : "MANUAL";
      const h = T.map((t) => vals[t.name] ?? 0);
      parts.forEach((p) => {
        const v = vals[p.t.name] ?? 0;
        const loopHere = loops.find((l) => l.pv === p.t.name);
        grow(p.t.name, v);
        if (auto && loopHere) grow(p.t.name, vals[loopHere.r]);
        const [lo, hi] = span(p.t.name);
        p.topText.textContent = fmt(hi, 3);
        p.botText.textContent = fmt(lo, 3);
        const y0 = yOf(p.t.name, 0);
        p.zero.setAttribute("y1", y0);
        p.zero.setAttribute("y2", y0);
        p.zero.setAttribute("visibility", lo < 0 ? "visible" : "hidden");
        const y = yOf(p.t.name, v);
        p.water.setAttribute("y", y);
        p.water.setAttribute("height", Math.max(0, BOT - y));
        // the filled share of the tank (read by the tests)
        p.water.dataset.fraction = String((BOT - y) / (BOT - TOP));
        p.hText.textContent = `${vars[p.t.name]?.label ?? p.t.name} = ${fmt(v, 3)}`;
        p.qText.textContent = `${vars[p.t.mv]?.label ?? p.t.mv} = ${fmt(vals[p.t.mv] ?? 0, 3)}`;
        // The loop whose PV is this tank's level, if any.
        const loop = loops.find((l) => l.pv === p.t.name);
        const on = auto && !!loop;
        p.o.pv = p.t.name;
        p.o.r = loop?.r;
        const xs = p.t.x + W / 2 + 20;
        // Closed: the sensor wire reaches the controller; open: it stops short (cut).
        p.wire.setAttribute("d", `M${xs} ${TOP - 10} V${52 + 6 * parts.indexOf(p)} ` +
          `H${on ? 100 : xs - 25}`);
        p.wire.setAttribute("stroke", on ? col(p.t.name, "#1f77b4") : "#aab");
        p.wire.setAttribute("stroke-dasharray", on ? "" : "4 4");
        p.sp.style.display = on ? "" : "none";
        p.spText.style.display = on ? "" : "none";
        const r = p.handle.value();
        if (on && Number.isFinite(r)) {
          const y = yOf(p.t.name, r);
          p.sp.setAttribute("y", y - 3);
          p.spText.setAttribute("y", y + 4);
          p.spLabel.textContent = `Set point ${vars[p.t.name]?.label ?? ""}`;
          p.spValue.textContent = `= ${fmt(r, 3)}`;
          p.handle.refresh();
        }
      });
      flowText.textContent = `h1 - h2 = ${fmt(h[0] - h[1], 3)}`;
      loopText.textContent = auto
        ? "Closed loop: " + loops.map((l) => `${vars[l.mv]?.label ?? l.mv} controls ` +
          `${vars[l.pv]?.label ?? l.pv}`).join(", ")
        : "Open loop: the level-sensor wires are cut";
    },
  };
}
"""


@register_plant
class TwoTanks(Plant):
    name = "two_tanks"
    title = "Two interconnected tanks"
    summary = "2x2 MIMO: two inflows, two levels, coupled through a pipe; choose the pairing."
    parameters = (
        Parameter("a11", "a11", "1/s", -3.0, -100.0, 100.0, "Tank 1 self-regulation (A[0,0])"),
        Parameter("a12", "a12", "1/s", 2.0, -100.0, 100.0, "Effect of h2 on tank 1 (A[0,1])"),
        Parameter("a21", "a21", "1/s", 4.0, -100.0, 100.0, "Effect of h1 on tank 2 (A[1,0])"),
        Parameter("a22", "a22", "1/s", -5.0, -100.0, 100.0, "Tank 2 self-regulation (A[1,1])"),
        Parameter("b1", "b1", "", 1.0, -100.0, 100.0, "Gain of inflow q1 into tank 1"),
        Parameter("b2", "b2", "", 2.0, -100.0, 100.0, "Gain of inflow q2 into tank 2"),
        Parameter("bd", "bd", "", 0.7, -100.0, 100.0, "Gain of the disturbance into both"),
    )
    states = (
        Variable("h1", "h₁", "", "#1f77b4", "state", (-2.0, 2.0), "Level of tank 1 (deviation)"),
        Variable("h2", "h₂", "", "#17becf", "state", (-2.0, 2.0), "Level of tank 2 (deviation)"),
    )
    inputs = (
        Variable("q1", "q₁", "", "#d62728", "mv", (-5.0, 5.0), "Inflow to tank 1 (deviation)"),
        Variable("q2", "q₂", "", "#e377c2", "mv", (-5.0, 5.0), "Inflow to tank 2 (deviation)"),
    )
    outputs = (
        Variable("h1", "h₁", "", "#1f77b4", "pv", (-2.0, 2.0), "Level of tank 1 (deviation)"),
        Variable("h2", "h₂", "", "#17becf", "pv", (-2.0, 2.0), "Level of tank 2 (deviation)"),
    )
    disturbances = (
        Variable("d", "d", "", "#ff7f0e", "disturbance", (-2.0, 2.0),
                 "Disturbance flow into both tanks"),
    )
    pairings = {"q1": ("h1", "h2"), "q2": ("h2", "h1")}
    doc = DOC
    animation = ANIMATION
    time_scale = 30.0  # slowest pole at -1 1/s by default: a step settles in about 5 s

    def f(self, t, x, u, d, p):
        return [
            p["a11"] * x[0] + p["a12"] * x[1] + p["b1"] * u[0] + p["bd"] * d[0],
            p["a21"] * x[0] + p["a22"] * x[1] + p["b2"] * u[1] + p["bd"] * d[0],
        ]

    def linear_model(self, p):
        A = [[p["a11"], p["a12"]], [p["a21"], p["a22"]]]
        B = [[p["b1"], 0.0, p["bd"]], [0.0, p["b2"], p["bd"]]]
        return control.ss(A, B, [[1.0, 0.0], [0.0, 1.0]], 0, inputs=["q1", "q2", "d"],
                          outputs=["h1", "h2"], states=["h1", "h2"])
