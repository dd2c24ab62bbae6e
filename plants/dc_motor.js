// DC motor animation (seed 2.3.3, Figure 2-2): a controller wired to the motor's armature, a
// stator with a turning rotor disc, a speedometer for omega and a round dial for theta. In
// Manual the PV wire is cut (open loop); in Auto it runs from the chosen indicator back to the
// controller (closed loop) and a white set-point needle appears on that indicator. The needle
// is dragged with the mouse or moved with the arrow keys. Loaded by static/js/animation.js.

const TAU = 2 * Math.PI;

function nice(x) {
  const p = 10 ** Math.floor(Math.log10(x));
  return [1, 2, 5, 10].find((k) => k * p >= x) * p;
}

export default function create(root, ctx) {
  const { svg, fmt, variables: vars } = ctx;
  const col = (n, fallback) => vars[n]?.color ?? fallback;
  const C = {
    theta: col("theta", "#1f77b4"), omega: col("omega", "#2ca02c"), V: col("V", "#d62728"),
    TL: col("TL", "#ff7f0e"), i: col("i", "#9467bd"),
  };
  const el = svg("svg", {
    viewBox: "0 0 660 300", class: "dc-motor", role: "group",
    "aria-label": "DC motor: controller, motor, speed gauge and angle dial",
  });
  root.append(el);
  const add = (parent, tag, attrs) => {
    const n = svg(tag, attrs);
    parent.append(n);
    return n;
  };

  // -- defs: gradients for a metallic stator and rotor ----------------------------------------
  const defs = add(el, "defs", {});
  const grad = add(defs, "linearGradient", { id: "dcm-stator", x1: 0, y1: 0, x2: 0, y2: 1 });
  [["0", "#8a97a8"], ["0.35", "#e6ebf1"], ["0.6", "#b5c0cd"], ["1", "#5d6977"]].forEach(([o, c]) =>
    add(grad, "stop", { offset: o, "stop-color": c }));
  const rg = add(defs, "radialGradient", { id: "dcm-rotor" });
  [["0", "#f4f6f9"], ["1", "#7b8796"]].forEach(([o, c]) => add(rg, "stop", { offset: o, "stop-color": c }));

  // -- controller box ----------------------------------------------------------------------------
  const ctl = add(el, "g", { class: "dcm-controller" });
  add(ctl, "rect", { x: 10, y: 58, width: 118, height: 92, rx: 10, class: "box" });
  const ctlTitle = add(ctl, "text", { x: 69, y: 84, class: "box-title", "text-anchor": "middle", text: "Controller" });
  const ctlMode = add(ctl, "text", { x: 69, y: 108, class: "box-mode", "text-anchor": "middle", text: "MANUAL" });
  const ctlMV = add(ctl, "text", { x: 69, y: 130, class: "box-sub", "text-anchor": "middle", text: "" });
  add(ctl, "text", { x: 122, y: 100, class: "port", "text-anchor": "end", text: "MV" });
  add(ctl, "text", { x: 82, y: 146, class: "port", "text-anchor": "middle", text: "PV" });

  // -- armature wire (MV) -------------------------------------------------------------------------
  add(el, "path", { d: "M128 104 H190", class: "wire", stroke: C.V });
  // The value above the wire and its name below, both between the MV port and the motor.
  const vText = add(el, "text", { x: 159, y: 97, class: "wire-label", "text-anchor": "middle", fill: C.V, text: "" });
  add(el, "text", { x: 159, y: 123, class: "wire-label", "text-anchor": "middle", fill: C.V, text: vars.V?.label ?? "V" });

  // -- motor: stator cylinder, rotor disc with spokes, shaft ---------------------------------
  const motor = add(el, "g", { class: "dcm-motor" });
  add(motor, "rect", { x: 200, y: 62, width: 120, height: 84, rx: 6, fill: "url(#dcm-stator)", stroke: "#4a5563" });
  for (let k = 0; k < 5; k++) add(motor, "line", { x1: 214 + 22 * k, y1: 64, x2: 214 + 22 * k, y2: 144, class: "fins" });
  add(motor, "ellipse", { cx: 200, cy: 104, rx: 10, ry: 42, fill: "#77828f", stroke: "#4a5563" });
  add(motor, "rect", { x: 330, y: 100, width: 36, height: 8, fill: "#6b7684" });
  const disc = add(motor, "ellipse", { cx: 338, cy: 104, rx: 18, ry: 50, fill: "url(#dcm-rotor)", stroke: "#3e4854", "stroke-width": 1.5 });
  const spokes = [0, 1, 2].map(() => add(motor, "line", { x1: 338, y1: 104, x2: 338, y2: 54, class: "spoke" }));
  const mark = add(motor, "circle", { cx: 338, cy: 54, r: 4.5, fill: C.theta, stroke: "#fff" });
  add(motor, "text", { x: 260, y: 160, "text-anchor": "middle", class: "caption", text: "DC motor" });
  const iText = add(motor, "text", { x: 260, y: 176, "text-anchor": "middle", class: "small", fill: C.i, text: "" });
  // load torque: an arrow curling against the rotation
  add(defs, "marker", { id: "dcm-arrow", viewBox: "0 0 10 10", refX: 8, refY: 5, markerWidth: 6, markerHeight: 6, orient: "auto-start-reverse" })
    .append(svg("path", { d: "M0 0 L10 5 L0 10 z", fill: C.TL }));
  const tlArrow = add(motor, "path", { d: "M360 158 A26 14 0 0 0 312 158", fill: "none", stroke: C.TL, "stroke-width": 3, "marker-end": "url(#dcm-arrow)" });
  const tlText = add(motor, "text", { x: 338, y: 190, "text-anchor": "middle", class: "small", fill: C.TL, text: "" });

  // -- sensor wiring from the motor to both indicators --------------------------------------
  add(el, "path", { d: "M366 104 H392 V30 H466 V46 M392 30 H596 V48", class: "sensor-wire" });

  // -- speedometer (omega) and angle dial (theta) -------------------------------------------
  const G = { cx: 466, cy: 106, r: 60 };
  const D = { cx: 596, cy: 106, r: 58 };
  const gauge = add(el, "g", { class: "dcm-gauge" });
  add(gauge, "circle", { cx: G.cx, cy: G.cy, r: G.r, class: "dial-face" });
  const gaugeArc = add(gauge, "path", { class: "gauge-arc", stroke: C.omega });
  const ticks = add(gauge, "g", {});
  const spdNeedle = add(gauge, "line", { x1: G.cx, y1: G.cy, x2: G.cx, y2: G.cy - G.r + 10, stroke: C.omega, class: "needle" });
  add(gauge, "circle", { cx: G.cx, cy: G.cy, r: 5, fill: C.omega });
  add(gauge, "text", { x: G.cx, y: G.cy + G.r + 20, "text-anchor": "middle", class: "caption", fill: C.omega, text: `${vars.omega?.label ?? "ω"} speed` });
  const spdText = add(gauge, "text", { x: G.cx, y: G.cy + G.r + 35, "text-anchor": "middle", class: "readout", fill: C.omega, text: "" });

  const dial = add(el, "g", { class: "dcm-dial" });
  add(dial, "circle", { cx: D.cx, cy: D.cy, r: D.r, class: "dial-face" });
  for (let k = 0; k < 12; k++) {
    const a = (k * TAU) / 12;
    add(dial, "line", {
      x1: D.cx + (D.r - 8) * Math.cos(a), y1: D.cy - (D.r - 8) * Math.sin(a),
      x2: D.cx + D.r * Math.cos(a), y2: D.cy - D.r * Math.sin(a), class: k % 3 ? "tick" : "tick major",
    });
  }
  const angNeedle = add(dial, "line", { x1: D.cx, y1: D.cy, x2: D.cx + D.r - 10, y2: D.cy, stroke: C.theta, class: "needle" });
  add(dial, "circle", { cx: D.cx, cy: D.cy, r: 5, fill: C.theta });
  add(dial, "text", { x: D.cx, y: D.cy + D.r + 20, "text-anchor": "middle", class: "caption", fill: C.theta, text: `${vars.theta?.label ?? "θ"} angle` });
  const angText = add(dial, "text", { x: D.cx, y: D.cy + D.r + 35, "text-anchor": "middle", class: "readout", fill: C.theta, text: "" });

  // -- the PV wire back to the controller (cut in Manual) ------------------------------------
  const pvWire = add(el, "path", { class: "pv-wire" });
  const pvCut = add(el, "g", { class: "pv-cut" });
  add(pvCut, "path", { d: "M-8 -10 L0 10 M4 -10 L12 10", class: "cut-mark" });
  const loopText = add(el, "text", { x: 330, y: 292, "text-anchor": "middle", class: "loop-text", text: "" });

  // -- set-point needle (white), on the PV indicator in Auto --------------------------------
  const sp = add(el, "g", { class: "sp" });
  const spLine = add(sp, "line", { class: "sp-needle" });
  // A transparent disc around the knob: a touch target of at least 24 px on a phone.
  const spHit = add(sp, "circle", { r: 18, class: "sp-hit", fill: "transparent", "data-touch-target": "true" });
  const spKnob = add(sp, "circle", { r: 8, class: "sp-knob" });
  const spLabel = add(el, "text", { id: "dcm-sp-label", class: "sp-label", "text-anchor": "end", text: "Set point" });
  const spValue = add(el, "text", { class: "sp-value", "text-anchor": "end", text: "" });

  // -- state of the drawing ----------------------------------------------------------------------
  let range = [...(vars.omega?.range ?? [-2, 2])];
  let pv = "omega";
  let values = {};
  let loop = null;
  const GA0 = (225 * Math.PI) / 180; // the speedometer sweeps 270 degrees, min at lower left
  const GSWEEP = (270 * Math.PI) / 180;
  const gAngle = (v) => GA0 - GSWEEP * Math.max(0, Math.min(1, (v - range[0]) / (range[1] - range[0])));
  const polar = (c, r, a) => [c.cx + r * Math.cos(a), c.cy - r * Math.sin(a)];

  function drawGaugeScale() {
    const [x0, y0] = polar(G, G.r - 4, GA0);
    const [x1, y1] = polar(G, G.r - 4, GA0 - GSWEEP);
    gaugeArc.setAttribute("d", `M${x0} ${y0} A${G.r - 4} ${G.r - 4} 0 1 1 ${x1} ${y1}`);
    ticks.replaceChildren();
    for (let k = 0; k <= 4; k++) {
      const v = range[0] + ((range[1] - range[0]) * k) / 4;
      const a = gAngle(v);
      const [a1, b1] = polar(G, G.r - 12, a);
      const [a2, b2] = polar(G, G.r - 4, a);
      const [tx, ty] = polar(G, G.r - 22, a);
      ticks.append(svg("line", { x1: a1, y1: b1, x2: a2, y2: b2, class: "tick major" }));
      ticks.append(svg("text", { x: tx, y: ty + 4, "text-anchor": "middle", class: "tick-label", text: fmt(v, 2) }));
    }
  }
  drawGaugeScale();

  function grow(v) {
    if (!Number.isFinite(v) || (v >= range[0] && v <= range[1])) return;
    const m = nice(Math.abs(v));
    range = [Math.min(range[0], -m), Math.max(range[1], m)];
    drawGaugeScale();
  }

  function svgPoint(clientX, clientY) {
    const p = el.createSVGPoint();
    p.x = clientX;
    p.y = clientY;
    return p.matrixTransform(el.getScreenCTM().inverse());
  }

  const spOptions = {
    pv: "omega",
    labelId: "dcm-sp-label",
    unit: "",
    min: () => (pv === "omega" ? range[0] : -1e6),
    max: () => (pv === "omega" ? range[1] : 1e6),
    step: () => (pv === "omega" ? (range[1] - range[0]) / 100 : Math.PI / 36),
    fromPointer: (x, y) => {
      const q = svgPoint(x, y);
      if (pv === "omega") {
        let a = Math.atan2(G.cy - q.y, q.x - G.cx);
        // angles below the dial's gap belong to the nearer end of the scale
        if (a < -Math.PI / 2) a += TAU;
        const f = (GA0 - a) / GSWEEP;
        return range[0] + Math.max(0, Math.min(1, f)) * (range[1] - range[0]);
      }
      // the angle dial turns without end: take the angle nearest the current set point
      const a = Math.atan2(D.cy - q.y, q.x - D.cx);
      const cur = Number.isFinite(handle.value()) ? handle.value() : 0;
      return a + TAU * Math.round((cur - a) / TAU);
    },
    current: () => values[loop?.r ?? "r"],
  };
  const handle = ctx.bindSetpoint(sp, spOptions);

  function drawSetpoint(auto) {
    sp.style.display = auto ? "" : "none";
    spLabel.style.display = spValue.style.display = auto ? "" : "none";
    if (!auto) return;
    const v = handle.value();
    const c = pv === "omega" ? G : D;
    const a = pv === "omega" ? gAngle(v) : v;
    const [x, y] = polar(c, c.r - 6, Number.isFinite(a) ? a : 0);
    spLine.setAttribute("x1", c.cx);
    spLine.setAttribute("y1", c.cy);
    spLine.setAttribute("x2", x);
    spLine.setAttribute("y2", y);
    spKnob.setAttribute("cx", x);
    spKnob.setAttribute("cy", y);
    spHit.setAttribute("cx", x);
    spHit.setAttribute("cy", y);
    spLabel.setAttribute("x", c.cx - 6);
    spLabel.setAttribute("y", c.cy + c.r + 56);
    spValue.setAttribute("x", c.cx - 6);
    spValue.setAttribute("y", c.cy + c.r + 71);
    spValue.textContent = `${fmt(v)} ${vars[pv]?.unit ?? ""}`;
    handle.refresh();
  }

  return {
    update(vals, state) {
      values = vals;
      const auto = state.mode === "auto";
      loop = ctx.loops(state)[0] ?? null;
      pv = loop?.pv ?? "omega";
      const theta = vals.theta ?? 0;
      const omega = vals.omega ?? 0;

      ctlMode.textContent = auto ? "AUTO" : "MANUAL";
      ctlMode.setAttribute("class", `box-mode ${auto ? "auto" : "manual"}`);
      ctlTitle.textContent = (state.controller ?? "controller").toUpperCase();
      ctlMV.textContent = auto ? `PV = ${vars[pv]?.label ?? pv}` : "bias + generator";
      vText.textContent = `${fmt(vals.V ?? 0, 3)} ${vars.V?.unit ?? "V"}`;

      // rotor: three spokes and a marker turn with theta (the disc is seen in perspective)
      for (let k = 0; k < 3; k++) {
        const a = theta + (k * TAU) / 3;
        spokes[k].setAttribute("x2", 338 + 18 * Math.sin(a));
        spokes[k].setAttribute("y2", 104 - 50 * Math.cos(a));
      }
      mark.setAttribute("cx", 338 + 15 * Math.sin(theta));
      mark.setAttribute("cy", 104 - 42 * Math.cos(theta));
      disc.setAttribute("stroke", Math.abs(omega) > 1e-6 ? C.omega : "#3e4854");
      iText.textContent = `i = ${fmt(vals.i ?? 0, 3)} A`;
      const tl = vals.TL ?? 0;
      tlArrow.style.display = Math.abs(tl) > 1e-12 ? "" : "none";
      tlArrow.setAttribute("d", tl >= 0 ? "M362 160 A26 14 0 0 1 314 160" : "M314 160 A26 14 0 0 0 362 160");
      tlText.textContent = `${vars.TL?.label ?? "T_L"} = ${fmt(tl, 3)} N·m`;

      grow(omega);
      if (pv === "omega" && auto) grow(handle.value());
      const ga = gAngle(omega);
      const [gx, gy] = polar(G, G.r - 10, ga);
      spdNeedle.setAttribute("x2", gx);
      spdNeedle.setAttribute("y2", gy);
      spdText.textContent = `${fmt(omega, 3)} rad/s`;
      const [dx, dy] = polar(D, D.r - 10, theta);
      angNeedle.setAttribute("x2", dx);
      angNeedle.setAttribute("y2", dy);
      angText.textContent = `${fmt(theta, 3)} rad`;

      // wiring: from the PV indicator down and back to the controller's PV port
      const c = pv === "omega" ? G : D;
      const y0 = c.cy + c.r + 82;
      const [wx, wy] = polar(c, c.r, (-40 * Math.PI) / 180); // beside the caption, not through it
      pvWire.setAttribute("d", `M${wx} ${wy} V${y0} H82 V150`);
      pvWire.setAttribute("stroke", auto ? vars[pv]?.color ?? "#333" : "#9aa5b1");
      pvWire.setAttribute("class", auto ? "pv-wire closed" : "pv-wire open");
      pvCut.style.display = auto ? "none" : "";
      pvCut.setAttribute("transform", `translate(250 ${y0})`);
      loopText.textContent = auto
        ? `Closed loop: ${vars[pv]?.label ?? pv} is wired to the controller`
        : "Open loop: the PV wire is cut";
      loopText.setAttribute("class", `loop-text ${auto ? "closed" : "open"}`);
      spOptions.pv = pv;
      spOptions.unit = vars[pv]?.unit ?? "";
      drawSetpoint(auto);
    },
    destroy() {},
  };
}
