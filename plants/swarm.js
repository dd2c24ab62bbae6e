// Swarm arena (seed chapter 5): every robot with its heading and trail, its r and R zones
// (tinted when another robot is inside), the reference points and the leader's path of the
// flocking controller, obstacles, and live readouts. A robot dragged with the mouse is carried
// where it is dropped (the plant's malfunction "carried to (fx, fy)"); the form above the arena
// does the same from the keyboard, and starts the other malfunctions. "Draw path", then a
// closed stroke on the arena, gives the flocking law a drawn path (its 13 waypoints, also in
// the Controller tab's form). Obstacles are dragged too, or placed from their form; with
// "Drag offsets" pressed a dragged robot's formation offset moves instead. Below it, the distances of robots 1-3's pairs (or 1-5's, or the
// closest pair) over the last 10 s with the flocking law's r and R lines, as the seed's
// Figures 5-6 to 5-8 draw them. Styled inline (no page CSS needed) with
// thick strokes and large text for a projector. Loaded by static/js/animation.js.

const TAU = 2 * Math.PI;
const TRAILS = [["0", "no trails"], ["2", "2 s trails"], ["5", "5 s trails"], ["15", "15 s trails"]];
const DISTANCES = [["3", "pairs of robots 1-3"], ["5", "pairs of robots 1-5"], ["0", "closest pair"], ["-1", "none"]];
const DIST_SECONDS = 10;
const PALETTE = ["#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f", "#ff7f0e", "#1d2633"];

export default function create(root, ctx) {
  const { svg, fmt, variables: vars } = ctx;
  const wrap = document.createElement("div");
  wrap.className = "swarm-arena";
  wrap.style.cssText = "display:flex;flex-direction:column;gap:6px;";
  root.append(wrap);

  // -- options: what to draw (each a labelled control, usable from the keyboard) ------------
  const bar = document.createElement("div");
  bar.style.cssText = "display:flex;flex-wrap:wrap;gap:12px;align-items:center;font-size:15px;";
  wrap.append(bar);
  const check = (label, on) => {
    const l = document.createElement("label");
    const box = document.createElement("input");
    box.type = "checkbox";
    box.checked = on;
    l.append(box, ` ${label}`);
    bar.append(l);
    box.addEventListener("change", () => redraw());
    return box;
  };
  const showZones = check("r and R zones", true);
  const showRefs = check("references and path", true);
  const showLabels = check("robot numbers", true);
  // A toggle button: pressed or not (aria-pressed), its text its accessible name.
  const toggle = (text, title, onChange) => {
    const b = document.createElement("button");
    b.type = "button";
    b.textContent = text;
    b.title = title;
    b.setAttribute("aria-pressed", "false");
    bar.append(b);
    b.addEventListener("click", () => {
      const on = b.getAttribute("aria-pressed") !== "true";
      b.setAttribute("aria-pressed", String(on));
      if (onChange) onChange(on);
    });
    return b;
  };
  const drawBtn = toggle("Draw path",
    "Then draw a closed path on the arena with the mouse: the leader follows it",
    (on) => { el.style.cursor = on ? "crosshair" : ""; });
  // With it pressed, dragging a robot (or its reference mark) moves its place in the
  // formation instead of carrying it: its offset (the Controller tab's δ fields by keyboard).
  const offsetBtn = toggle("Drag offsets",
    "Then drag a robot to where its reference should be: its formation offset follows");
  const trailLabel = document.createElement("label");
  const trailSel = document.createElement("select");
  for (const [v, text] of TRAILS) trailSel.append(new Option(text, v, v === "5", v === "5"));
  trailLabel.append("Trails ", trailSel);
  bar.append(trailLabel);
  trailSel.addEventListener("change", () => { trails.clear(); redraw(); });

  // -- malfunction and carrying, from a form (the keyboard equivalent of dragging a robot) --
  const faultBar = document.createElement("div");
  faultBar.style.cssText = "display:flex;flex-wrap:wrap;gap:8px 12px;align-items:center;font-size:15px;";
  wrap.append(faultBar);
  const field = (label, el) => {
    const l = document.createElement("label");
    l.append(`${label} `, el);
    faultBar.append(l);
    return el;
  };
  const num = (value, min, step) => {
    const i = document.createElement("input");
    i.type = "number";
    i.value = String(value);
    i.min = String(min);
    i.step = String(step);
    i.style.width = "5em";
    return i;
  };
  const faultRobot = field("Robot", num(2, 1, 1));
  const faultKind = field("does", document.createElement("select"));
  ["stops", "spins", "drives straight", "is carried to"].forEach((t, k) => faultKind.append(new Option(t, String(k))));
  const carryX = field("x", num(1, -100, 0.1));
  const carryY = field("y", num(1, -100, 0.1));
  const faultFor = field("for (s)", num(3, 0, 0.5));
  const faultGo = document.createElement("button");
  faultGo.type = "button";
  faultGo.textContent = "Start now";
  faultBar.append(faultGo);
  const showCarry = () => {
    const carry = faultKind.value === "3";
    carryX.parentElement.style.display = carryY.parentElement.style.display = carry ? "" : "none";
  };
  faultKind.addEventListener("change", showCarry);
  showCarry();
  function malfunction(robot, kind, seconds, x, y) {
    const t = last.values.t ?? last.state?.t ?? 0;
    const values = { fault_robot: robot, fault_kind: kind, fault_start: Number(t.toFixed(3)), fault_for: seconds };
    if (kind === 3) Object.assign(values, { fx: x, fy: y });
    ctx.setParams?.("plant", values);
  }
  faultGo.addEventListener("click", () => {
    const robot = Math.round(Number(faultRobot.value));
    if (!(robot >= 1 && robot <= n)) { faultRobot.setCustomValidity(`a robot from 1 to ${n}`); faultRobot.reportValidity(); return; }
    faultRobot.setCustomValidity("");
    malfunction(robot, Number(faultKind.value), Math.max(0, Number(faultFor.value) || 0),
      Number(carryX.value), Number(carryY.value));
  });

  // -- obstacles, placed from a form (the keyboard equivalent of dragging one) -------------
  const obstBar = document.createElement("div");
  obstBar.style.cssText = faultBar.style.cssText;
  wrap.append(obstBar);
  const obstField = (label, node) => {
    const l = document.createElement("label");
    l.append(`${label} `, node);
    obstBar.append(l);
    return node;
  };
  const obstSel = obstField("Obstacle", document.createElement("select"));
  [1, 2, 3].forEach((k) => obstSel.append(new Option(String(k), String(k))));
  const obstX = obstField("obstacle x", num(3, -100, 0.1));
  const obstY = obstField("obstacle y", num(2, -100, 0.1));
  const obstR = obstField("obstacle radius", num(0.3, 0, 0.05));
  const obstGo = document.createElement("button");
  obstGo.type = "button";
  obstGo.textContent = "Place obstacle";
  obstBar.append(obstGo);
  /** Obstacle k's centre (and radius) become constant signals: where it was dropped. */
  function placeObstacle(k, x, y, rad) {
    const send = (c, v) => window.VCL?.send({ type: "set_signal", target: `disturbance:o${k}_${c}`,
      signal: { kind: "constant", offset: Number(v.toFixed(3)) } });
    send("x", x);
    send("y", y);
    if (rad !== undefined) send("r", rad);
  }
  obstGo.addEventListener("click", () => {
    const rad = Number(obstR.value);
    if (!(rad >= 0)) { obstR.setCustomValidity("a radius of 0 or more (0: no obstacle)"); obstR.reportValidity(); return; }
    obstR.setCustomValidity("");
    placeObstacle(Number(obstSel.value), Number(obstX.value), Number(obstY.value), rad);
  });
  obstSel.addEventListener("change", () => {
    const k = obstSel.value;
    for (const [box, c] of [[obstX, "x"], [obstY, "y"], [obstR, "r"]]) {
      const v = last.values[`o${k}_${c}`];
      if (Number.isFinite(v)) box.value = String(Number(v.toFixed(3)));
    }
  });

  // -- the arena ---------------------------------------------------------------------------
  const PX = 640; // drawing width in user units; the SVG scales to its box
  const el = svg("svg", {
    class: "swarm", role: "img", "aria-label": "Swarm arena", preserveAspectRatio: "xMidYMid meet",
    // Its own layer: a readout or the distance plot changing beside it does not repaint it.
    style: "width:100%;height:auto;display:block;max-height:62vh;background:#fbfcfe;border:1px solid #c9d2de;border-radius:6px;contain:layout paint;will-change:transform;",
  });
  wrap.append(el);
  const layer = (name) => { const g = svg("g", { class: name }); el.append(g); return g; };
  const gGrid = layer("grid");
  const gObst = layer("obstacles");
  const gPath = layer("path");
  const gTrails = layer("trails");
  const gZones = layer("zones");
  const gRefs = layer("refs");
  const gRobots = layer("robots");
  const gText = layer("labels");
  const readout = document.createElement("div");
  readout.className = "swarm-readout";
  readout.setAttribute("role", "status");
  readout.style.cssText = "display:flex;flex-wrap:wrap;gap:6px 18px;font-size:17px;font-variant-numeric:tabular-nums;";
  // The arena and its readouts come first, the forms after them: on a phone the forms above
  // pushed the arena some 600 px down (and the keyboard reaches the forms in the same order).
  wrap.prepend(el, readout);
  const fields = {};
  for (const [key, label] of [["t", "t"], ["dmin", "closest"], ["ncol", "collisions"],
    ["ferr", "formation error"], ["v1", "peak v1"], ["v2", "peak v2"], ["sat", "clipped"],
    ["fault", "malfunction"]]) {
    const span = document.createElement("span");
    const b = document.createElement("b");
    b.textContent = `${label}: `;
    const v = document.createElement("span");
    v.dataset.field = key;
    span.append(b, v);
    readout.append(span);
    fields[key] = v;
  }

  // -- pair distances over the last seconds, with the r and R lines (Figures 5-6 to 5-8) -----
  const distBar = document.createElement("div");
  distBar.style.cssText = "display:flex;flex-wrap:wrap;gap:8px 12px;align-items:center;font-size:15px;";
  wrap.append(distBar);
  const distLabel = document.createElement("label");
  const distSel = document.createElement("select");
  for (const [v, text] of DISTANCES) distSel.append(new Option(text, v, v === "3", v === "3"));
  distLabel.append("Distances ", distSel);
  distBar.append(distLabel);
  const DW = 640, DH = 170, dl = 46, dr = 58, dt = 10, db = 26; // plot box and its margins
  const dist = svg("svg", {
    class: "swarm-distances", role: "img", "aria-label": "Pair distances", viewBox: `0 0 ${DW} ${DH}`,
    preserveAspectRatio: "xMidYMid meet",
    style: "width:100%;height:auto;display:block;max-height:24vh;background:#fff;border:1px solid #c9d2de;border-radius:6px;contain:layout paint;will-change:transform;",
  });
  wrap.append(dist);
  const gDist = svg("g", {});
  dist.append(gDist);
  const distRows = []; // [t, d per pair...], a row every 50 ms of simulated time
  let distKey = "";
  distSel.addEventListener("change", () => { distRows.length = 0; redraw(); });

  /** The pairs charted: among robots 1..m, or the closest pair ("0"). */
  function distPairs() {
    const m = Math.min(Number(distSel.value), n);
    if (m < 0) return null;
    if (m < 2) return [["closest", "d_min", null]];
    const out = [];
    for (let a = 1; a <= m; a++) for (let b = a + 1; b <= m; b++) out.push([`d${a}${b > 9 || a > 9 ? "-" : ""}${b}`, a, b]);
    return out;
  }

  /** `lines`: [name, distance] drawn across the plot (the flocking law's r and R). */
  function drawDistances(values, t, lines) {
    const pairs = distPairs();
    dist.style.display = pairs ? "block" : "none";
    if (!pairs) return;
    const key = JSON.stringify([n, distSel.value]);
    if (key !== distKey || (distRows.length && t < distRows[distRows.length - 1][0])) { distRows.length = 0; distKey = key; }
    const d = pairs.map(([, a, b]) => (b === null ? values.d_min
      : Math.hypot(values[`x1_${a}`] - values[`x1_${b}`], values[`x2_${a}`] - values[`x2_${b}`])));
    if (!distRows.length || t - distRows[distRows.length - 1][0] >= 0.05) distRows.push([t, ...d]);
    while (distRows.length && distRows[0][0] < t - DIST_SECONDS) distRows.shift();
    const t0 = Math.max(0, t - DIST_SECONDS), t1 = Math.max(t0 + DIST_SECONDS, t);
    let top = 1.25 * Math.max(...lines.map(([, v]) => v || 0), 1e-3);
    for (const row of distRows) for (let k = 1; k < row.length; k++) if (Number.isFinite(row[k])) top = Math.max(top, 1.05 * row[k]);
    const px = (tt) => dl + ((tt - t0) / (t1 - t0)) * (DW - dl - dr);
    const py = (v) => dt + (1 - v / top) * (DH - dt - db);
    const kids = [svg("rect", { x: dl, y: dt, width: DW - dl - dr, height: DH - dt - db, fill: "none", stroke: "#8795a8" }),
      svg("text", { x: dl - 6, y: py(0) + 5, "text-anchor": "end", "font-size": 13, fill: "#5b6778", text: "0" }),
      svg("text", { x: dl - 6, y: py(top) + 12, "text-anchor": "end", "font-size": 13, fill: "#5b6778", text: fmt(top) }),
      svg("text", { x: DW - dr, y: DH - 6, "text-anchor": "end", "font-size": 13, fill: "#5b6778", text: `t = ${fmt(t)} s` }),
      svg("text", { x: dl, y: DH - 6, "font-size": 13, fill: "#5b6778", text: `${fmt(t0)} s · distance (m)` })];
    for (const [[name, v], k] of lines.map((l, k) => [l, k])) {
      const [color, dash] = k ? ["#e08a00", "7 5"] : ["#d62728", "none"];
      if (!(v > 0) || v > top) continue;
      kids.push(svg("line", { class: `line-${name}`, "data-value": v, x1: dl, x2: DW - dr, y1: py(v), y2: py(v), stroke: color, "stroke-width": 2, "stroke-dasharray": dash }));
      kids.push(svg("text", { x: DW - dr + 4, y: py(v) + 5, "font-size": 14, "font-weight": 700, fill: color, text: `${name} ${fmt(v)}` }));
    }
    pairs.forEach(([name], k) => {
      const color = PALETTE[k % PALETTE.length];
      const pts = distRows.filter((row) => Number.isFinite(row[k + 1])).map((row) => `${px(row[0]).toFixed(1)},${py(row[k + 1]).toFixed(1)}`);
      kids.push(svg("polyline", { class: "pair-distance", "data-pair": name, "data-d": d[k], points: pts.join(" "), fill: "none", stroke: color, "stroke-width": 2.5 }));
      kids.push(svg("text", { x: dl + 6 + 56 * k, y: dt + 16, "font-size": 14, "font-weight": 700, fill: color, text: name }));
    });
    gDist.replaceChildren(...kids);
    const now = pairs.map(([name], k) => `${name} ${Number.isFinite(d[k]) ? fmt(d[k]) + " m" : "–"}`).join(", ");
    const marks = lines.map(([name, v]) => `${name} = ${fmt(v)} m`).join(", ");
    dist.setAttribute("aria-label", `Pair distances over the last ${DIST_SECONDS} s: ${now}; ${marks}`);
  }

  // setAttribute only when a value changes: a frame of 100 robots then touches what moved.
  const setA = (node, name, value) => {
    const key = `_a_${name}`;
    if (node[key] === value) return;
    node[key] = value;
    node.setAttribute(name, value);
  };
  let n = 0;
  let W = 6;
  let H = 4;
  let s = PX / W; // px per metre
  const pad = 14;
  const X = (x) => pad + x * s;
  const Y = (y) => pad + (H - y) * s;
  const robots = [];
  const trails = new Map(); // robot -> [[t, x, y], ...]
  let last = { values: {}, state: null };
  let lastRef = null; // the formation's frame where the references were last drawn (a drag's)

  function layout(state) {
    const p = state.plant_params ?? {};
    const w = p.width ?? 6;
    const h = p.height ?? 4;
    const count = Math.round(p.N ?? 0);
    if (w === W && h === H && count === n && robots.length) return;
    W = w; H = h; n = count;
    s = PX / W;
    el.setAttribute("viewBox", `0 0 ${PX + 2 * pad} ${H * s + 2 * pad}`);
    gGrid.replaceChildren();
    gGrid.append(svg("rect", { x: X(0), y: Y(H), width: W * s, height: H * s, fill: "none", stroke: "#8795a8", "stroke-width": 2 }));
    const step = W > 20 ? 5 : 1;
    for (let gx = step; gx < W; gx += step) gGrid.append(svg("line", { x1: X(gx), y1: Y(0), x2: X(gx), y2: Y(H), stroke: "#e3e8ef", "stroke-width": 1 }));
    for (let gy = step; gy < H; gy += step) gGrid.append(svg("line", { x1: X(0), y1: Y(gy), x2: X(W), y2: Y(gy), stroke: "#e3e8ef", "stroke-width": 1 }));
    gGrid.append(svg("text", { x: X(W) - 4, y: Y(0) - 6, "text-anchor": "end", "font-size": 14, fill: "#5b6778", text: `${fmt(W)} × ${fmt(H)} m` }));
    for (const g of [gRobots, gZones, gRefs, gTrails, gText]) g.replaceChildren();
    robots.length = 0;
    trails.clear();
    for (let i = 1; i <= n; i++) {
      const color = vars[`x1_${i}`]?.color ?? "#1f77b4";
      const zoneR = svg("circle", { class: "zone-R", fill: "none", stroke: "#9aa6b6", "stroke-width": 1.2, "stroke-dasharray": "5 4" });
      const zoner = svg("circle", { class: "zone-r", fill: "none", stroke: "#9aa6b6", "stroke-width": 1.2 });
      gZones.append(zoneR, zoner);
      const trail = svg("polyline", { fill: "none", stroke: color, "stroke-width": 2, "stroke-opacity": 0.45 });
      gTrails.append(trail);
      const ref = svg("path", { class: "reference", "data-robot": i, stroke: color, "stroke-width": 2.5, fill: "none", style: "cursor:move;pointer-events:stroke" });
      ref.addEventListener("pointerdown", (ev) => startDrag(ev, { offset: i }));
      gRefs.append(ref);
      const body = svg("g", { class: "robot", "data-robot": i, style: "cursor:grab" });
      body.addEventListener("pointerdown", (ev) => startDrag(ev, i));
      const disc = svg("circle", { r: 8, fill: color, stroke: "#1d2633", "stroke-width": 2 });
      const nose = svg("line", { x1: 0, y1: 0, x2: 16, y2: 0, stroke: "#1d2633", "stroke-width": 3.5, "stroke-linecap": "round" });
      body.append(disc, nose);
      gRobots.append(body);
      const label = svg("text", { "font-size": 15, "font-weight": 700, fill: "#1d2633", text: String(i) });
      gText.append(label);
      robots.push({ i, body, disc, nose, zoneR, zoner, trail, ref, label, color });
    }
    el.dataset.robots = String(n);
  }

  // -- dragging a robot: it is carried (a malfunction of kind 3) to where it is dropped ------
  const ghost = svg("circle", { r: 10, fill: "none", stroke: "#111", "stroke-width": 2.5, "stroke-dasharray": "4 3", style: "display:none;pointer-events:none" });
  el.append(ghost);
  let dragging = null;
  function toArena(clientX, clientY) {
    const m = el.getScreenCTM();
    if (!m) return null;
    const pt = new DOMPoint(clientX, clientY).matrixTransform(m.inverse());
    return [(pt.x - pad) / s, H - (pt.y - pad) / s];
  }
  /** `what`: a robot's number (it is carried), {obstacle: k} or {offset: i} (robot i's
   * formation offset, from its reference mark). */
  function startDrag(ev, what) {
    if (drawBtn.getAttribute("aria-pressed") === "true") return; // drawing a path over it
    ev.preventDefault();
    ev.stopPropagation();
    el.setPointerCapture?.(ev.pointerId);
    if (typeof what === "number" && offsetBtn.getAttribute("aria-pressed") === "true") what = { offset: what };
    dragging = { i: what, at: toArena(ev.clientX, ev.clientY) };
    ghost.style.display = "";
    moveGhost();
  }
  function moveGhost() {
    if (!dragging?.at) return;
    ghost.setAttribute("cx", X(dragging.at[0]));
    ghost.setAttribute("cy", Y(dragging.at[1]));
  }
  // -- drawing the leader's path: a closed stroke, resampled to the 13 waypoints ------------
  const stroke = svg("polyline", { fill: "none", stroke: "#111", "stroke-width": 3, style: "display:none;pointer-events:none" });
  el.append(stroke);
  let drawing = null;
  el.addEventListener("pointerdown", (ev) => {
    if (drawBtn.getAttribute("aria-pressed") !== "true" || dragging) return;
    const at = toArena(ev.clientX, ev.clientY);
    if (!at) return;
    ev.preventDefault();
    el.setPointerCapture?.(ev.pointerId);
    drawing = [at];
    stroke.style.display = "";
  });
  function waypoints(pts, K = 13) {
    const ring = [...pts, pts[0]];
    const len = [0];
    for (let k = 1; k < ring.length; k++) len.push(len[k - 1] + Math.hypot(ring[k][0] - ring[k - 1][0], ring[k][1] - ring[k - 1][1]));
    const total = len[len.length - 1];
    const out = [];
    for (let j = 0, k = 1; j < K; j++) {
      const want = (total * j) / K;
      while (k < len.length - 1 && len[k] < want) k++;
      const f = len[k] > len[k - 1] ? (want - len[k - 1]) / (len[k] - len[k - 1]) : 0;
      out.push([ring[k - 1][0] + f * (ring[k][0] - ring[k - 1][0]), ring[k - 1][1] + f * (ring[k][1] - ring[k - 1][1])]);
    }
    return out;
  }
  const endStroke = (ev) => {
    if (!drawing) return;
    const pts = drawing;
    drawing = null;
    stroke.style.display = "none";
    drawBtn.setAttribute("aria-pressed", "false");
    el.style.cursor = "";
    if (ev.type !== "pointerup" || pts.length < 3) return;
    const values = { path: 3 };
    waypoints(pts).forEach(([x, y], j) => {
      values[`wx_${j + 1}`] = Number(x.toFixed(3));
      values[`wy_${j + 1}`] = Number(y.toFixed(3));
    });
    ctx.setParams?.("controller", values);
  };
  el.addEventListener("pointerup", endStroke);
  el.addEventListener("pointercancel", endStroke);
  el.addEventListener("pointermove", (ev) => {
    if (drawing) {
      const at = toArena(ev.clientX, ev.clientY);
      if (at) drawing.push(at);
      stroke.setAttribute("points", drawing.map(([x, y]) => `${X(x).toFixed(1)},${Y(y).toFixed(1)}`).join(" "));
      return;
    }
    if (!dragging) return;
    dragging.at = toArena(ev.clientX, ev.clientY);
    moveGhost();
  });
  const drop = (ev) => {
    if (!dragging) return;
    const { i, at } = dragging;
    dragging = null;
    ghost.style.display = "none";
    if (ev.type === "pointerup" && at && typeof i === "object") {
      if (i.obstacle) {
        placeObstacle(i.obstacle, at[0], at[1]);
        obstSel.value = String(i.obstacle);
        obstX.value = at[0].toFixed(2);
        obstY.value = at[1].toFixed(2);
      } else if (i.offset && lastRef) {
        // The offset whose reference lands at the drop: D = at - P, turned back by the frame.
        const { P, theta, rotating } = lastRef;
        const D = [at[0] - P[0], at[1] - P[1]];
        const ct = rotating ? Math.cos(theta) : 1, st = rotating ? Math.sin(theta) : 0;
        const d1 = D[0] * ct + D[1] * st, d2 = -D[0] * st + D[1] * ct;
        ctx.setParams?.("controller", { [`d1_${i.offset}`]: Number(d1.toFixed(3)), [`d2_${i.offset}`]: Number(d2.toFixed(3)) });
      }
      return;
    }
    if (ev.type === "pointerup" && at) {
      // Carried for a second at 5 1/s (the plant's default carry rate): within 1 % of the drop.
      malfunction(i, 3, 1.0, Number(at[0].toFixed(3)), Number(at[1].toFixed(3)));
      faultRobot.value = String(i);
      faultKind.value = "3";
      carryX.value = at[0].toFixed(2);
      carryY.value = at[1].toFixed(2);
      showCarry();
    }
  };
  el.addEventListener("pointerup", drop);
  el.addEventListener("pointercancel", drop);

  // -- the flocking controller's reference, recomputed for the drawing ---------------------
  function leader(c, t) {
    const A = c.A, w = c.omega, ph = w * t + c.phase;
    if (c.path === 3) { // the trigonometric interpolation through the waypoints (flocking.py)
      const K = 13, P = [0, 0], V = [0, 0];
      ["x", "y"].forEach((axis, m) => {
        const pts = Array.from({ length: K }, (_, j) => c[`w${axis}_${j + 1}`] ?? 0);
        P[m] = pts.reduce((u, v) => u + v, 0) / K;
        for (let k = 1; k <= (K - 1) / 2; k++) {
          let a = 0, b = 0;
          pts.forEach((v, j) => { a += (2 / K) * v * Math.cos((k * TAU * j) / K); b += (2 / K) * v * Math.sin((k * TAU * j) / K); });
          P[m] += a * Math.cos(k * ph) + b * Math.sin(k * ph);
          V[m] += w * k * (b * Math.cos(k * ph) - a * Math.sin(k * ph));
        }
      });
      return { P, V };
    }
    if (c.path === 1) {
      return { P: [c.c1 + A * Math.sin(ph), c.c2 + A * Math.sin(ph) * Math.cos(ph)],
        V: [A * w * Math.cos(ph), A * w * Math.cos(2 * ph)] };
    }
    if (c.path === 2) {
      const ux = Math.cos(c.psi), uy = Math.sin(c.psi);
      return { P: [c.c1 + c.v_line * t * ux, c.c2 + c.v_line * t * uy], V: [c.v_line * ux, c.v_line * uy] };
    }
    return { P: [c.c1 + A * Math.cos(ph), c.c2 + A * Math.sin(ph)], V: [-A * w * Math.sin(ph), A * w * Math.cos(ph)] };
  }

  function references(values, state) {
    if (state.controller !== "flocking" || state.mode !== "auto") return null;
    const c = state.controller_params;
    const t = values.t ?? state.t;
    const L = leader(c, t);
    const shift = [values.r_cx ?? 0, values.r_cy ?? 0];
    const P = [L.P[0] + shift[0], L.P[1] + shift[1]];
    const theta = c.frame === 1 ? (values.x3_1 ?? 0) : Math.atan2(L.V[1], L.V[0]);
    const ct = Math.cos(theta), st = Math.sin(theta);
    const refs = [];
    for (let i = 1; i <= n; i++) {
      let d1 = c[`d1_${i}`] ?? 0, d2 = c[`d2_${i}`] ?? 0;
      if (i === 1 && c.leader === 1) { d1 = 0; d2 = 0; }
      const D = c.formation === 1 ? [d1 * ct - d2 * st, d2 * ct + d1 * st] : [d1, d2];
      refs.push([P[0] + D[0], P[1] + D[1]]);
    }
    const path = [];
    if (c.path === 2) {
      for (const k of [-1, 1]) path.push(leader(c, t + k * (W + H) / Math.max(Math.abs(c.v_line), 1e-3)).P);
    } else {
      const period = TAU / Math.max(Math.abs(c.omega), 1e-3);
      for (let k = 0; k <= 96; k++) path.push(leader(c, t + (period * k) / 96).P);
    }
    lastRef = { P, theta, rotating: c.formation === 1 };
    return { refs, P, path: path.map(([x, y]) => [x + shift[0], y + shift[1]]), c };
  }

  function drawObstacles(values, key) {
    gObst._key = key;
    gObst.replaceChildren();
    for (let k = 1; k <= 3; k++) {
      const rad = values[`o${k}_r`];
      if (!(rad > 0)) continue;
      const disc = svg("circle", { class: "obstacle", "data-obstacle": k, cx: X(values[`o${k}_x`]), cy: Y(values[`o${k}_y`]), r: rad * s, fill: "#7f8a99", "fill-opacity": 0.55, stroke: "#3f4957", "stroke-width": 2, style: "cursor:grab" });
      disc.addEventListener("pointerdown", (ev) => startDrag(ev, { obstacle: k }));
      gObst.append(disc);
    }
  }

  function redraw() { if (last.state) draw(last.values, last.state); }

  function draw(values, state) {
    layout(state);
    const p = state.plant_params ?? {};
    const c = state.controller === "flocking" ? state.controller_params : null;
    const t = values.t ?? state.t ?? 0;
    const r = c ? c.r : p.d_col;
    const R = c ? c.R : p.d_col;
    const bodyR = Math.max(4, ((p.d_col ?? 0.3) / 2) * s); // bodies touch at the collision distance
    const pos = robots.map(({ i }) => [values[`x1_${i}`], values[`x2_${i}`], values[`x3_${i}`]]);
    const keep = Number(trailSel.value);
    // inside[i]: 2 when another robot is within r, 1 within R
    const inside = new Array(n).fill(0);
    {
      for (let a = 0; a < n; a++) {
        const [xa, ya] = pos[a];
        if (!Number.isFinite(xa)) continue;
        for (let b = a + 1; b < n; b++) {
          const dx = xa - pos[b][0], dy = ya - pos[b][1];
          const d = Math.hypot(dx, dy);
          const lvl = d < r ? 2 : d < R ? 1 : 0;
          if (lvl > inside[a]) inside[a] = lvl;
          if (lvl > inside[b]) inside[b] = lvl;
        }
      }
    }
    const fault = Math.round(p.fault_robot ?? 0);
    const faultOn = fault > 0 && t >= p.fault_start && t < p.fault_start + p.fault_for;
    const zones = showZones.checked;
    const labels = showLabels.checked && n <= 30;
    const rR = Math.max(0, R * s).toFixed(1), rr = Math.max(0, r * s).toFixed(1);
    for (let k = 0; k < robots.length; k++) {
      const rb = robots[k];
      const [x, y, th] = pos[k];
      const shown = Number.isFinite(x) && Number.isFinite(y);
      setA(rb.body, "display", shown ? "inline" : "none");
      setA(rb.label, "display", shown && labels ? "inline" : "none");
      if (!shown) { setA(rb.zoneR, "display", "none"); setA(rb.zoner, "display", "none"); continue; }
      const px = X(x), py = Y(y);
      const a = Number.isFinite(th) ? th : 0;
      setA(rb.body, "transform", `translate(${px.toFixed(1)} ${py.toFixed(1)}) rotate(${(-a * 180 / Math.PI).toFixed(1)})`);
      setA(rb.disc, "r", bodyR.toFixed(1));
      setA(rb.nose, "x2", (bodyR + Math.max(8, bodyR)).toFixed(1));
      const bad = faultOn && rb.i === fault;
      setA(rb.disc, "stroke", bad ? "#d62728" : "#1d2633");
      setA(rb.disc, "stroke-width", bad ? 5 : 2);
      setA(rb.body, "data-fault", bad ? "true" : "false");
      const leads = c && c.leader === 1 && rb.i === 1;
      setA(rb.disc, "stroke-dasharray", leads ? "4 2" : "none");
      if (labels) {
        setA(rb.label, "x", (px + bodyR + 3).toFixed(1));
        setA(rb.label, "y", (py - bodyR - 2).toFixed(1));
      }
      setA(rb.zoneR, "display", zones ? "inline" : "none");
      setA(rb.zoner, "display", zones ? "inline" : "none");
      if (zones) {
        const cx = px.toFixed(1), cy = py.toFixed(1);
        for (const [node, rad, lvl] of [[rb.zoneR, rR, 1], [rb.zoner, rr, 2]]) {
          setA(node, "cx", cx);
          setA(node, "cy", cy);
          setA(node, "r", rad);
          const hit = inside[k] >= lvl;
          setA(node, "fill", hit ? (lvl === 2 ? "rgba(214,39,40,0.28)" : "rgba(255,160,0,0.18)") : "none");
          setA(node, "stroke", hit ? (lvl === 2 ? "#d62728" : "#e08a00") : "#9aa6b6");
          setA(node, "data-occupied", String(hit));
        }
      }
      // Trails of `keep` seconds of simulated time, a point every 50 ms: the string is rebuilt
      // only when a point is added.
      let tr = trails.get(rb.i);
      if (!tr) { tr = []; trails.set(rb.i, tr); }
      if (tr.length && t < tr[tr.length - 1][0]) tr.length = 0; // the run was cleared
      if (keep > 0) {
        if (!tr.length || t - tr[tr.length - 1][0] >= 0.05) {
          tr.push([t, X(x).toFixed(1) + "," + Y(y).toFixed(1)]);
          while (tr.length && tr[0][0] < t - keep) tr.shift();
          setA(rb.trail, "points", tr.map((q) => q[1]).join(" "));
        }
      } else if (tr.length) {
        tr.length = 0;
        setA(rb.trail, "points", "");
      }
    }
    // obstacles, rebuilt only when one moves or changes size
    const obstKey = [1, 2, 3].map((k) => [values[`o${k}_x`], values[`o${k}_y`], values[`o${k}_r`]].join()).join(";") + s;
    if (obstKey !== gObst._key) drawObstacles(values, obstKey);
    // references and the leader's path
    const ref = references(values, state);
    gPath.replaceChildren();
    let ferr = null;
    if (ref && showRefs.checked) {
      gPath.append(svg("polyline", { points: ref.path.map(([x, y]) => `${X(x).toFixed(1)},${Y(y).toFixed(1)}`).join(" "), fill: "none", stroke: "#444", "stroke-width": 2, "stroke-dasharray": "8 6" }));
      gPath.append(svg("circle", { class: "virtual-leader", cx: X(ref.P[0]), cy: Y(ref.P[1]), r: 7, fill: "#fff", stroke: "#111", "stroke-width": 3 }));
    }
    if (ref) {
      let sum = 0, m = 0;
      robots.forEach((rb, k) => {
        const [x, y] = pos[k];
        const [qx, qy] = ref.refs[k];
        const e = 9;
        const ax = X(qx), ay = Y(qy);
        setA(rb.ref, "d", showRefs.checked ? `M${(ax - e).toFixed(1)} ${(ay - e).toFixed(1)} L${(ax + e).toFixed(1)} ${(ay + e).toFixed(1)} M${(ax - e).toFixed(1)} ${(ay + e).toFixed(1)} L${(ax + e).toFixed(1)} ${(ay - e).toFixed(1)}` : "");
        if (Number.isFinite(x)) { sum += (x - qx) ** 2 + (y - qy) ** 2; m += 1; }
      });
      ferr = m ? Math.sqrt(sum / m) : null;
    } else {
      robots.forEach((rb) => setA(rb.ref, "d", ""));
    }
    // readouts
    fields.t.textContent = `${fmt(t)} s`;
    fields.dmin.textContent = Number.isFinite(values.d_min)
      ? `${fmt(values.d_min)} m (robots ${values.i_min} and ${values.j_min})` : "–";
    fields.ncol.textContent = Number.isFinite(values.n_col) ? String(values.n_col) : "–";
    fields.ncol.style.color = values.n_col > 0 ? "#c01d1e" : "";
    fields.ferr.textContent = ferr === null ? "–" : `${fmt(ferr)} m RMS`;
    fields.v1.textContent = Number.isFinite(values.v1_peak) ? `${fmt(values.v1_peak)} m/s` : "–";
    fields.v2.textContent = Number.isFinite(values.v2_peak) ? `${fmt(values.v2_peak)} rad/s` : "–";
    fields.sat.textContent = p.limits ? `${values.n_sat ?? 0} robot(s) at a limit` : "limits off";
    fields.sat.style.color = p.limits && values.n_sat > 0 ? "#c01d1e" : "";
    fields.fault.textContent = faultOn ? `robot ${fault} (until ${fmt(p.fault_start + p.fault_for)} s)` : "none";
    el.setAttribute("aria-label", `Swarm arena: ${n} robots; closest pair ${fields.dmin.textContent}; ${fields.ncol.textContent} collisions`);
    drawDistances(values, t, c ? [["r", c.r], ["R", c.R]] : [["d_col", p.d_col]]);
  }

  return {
    update(values, state) {
      last = { values, state };
      draw(values, state);
    },
    destroy() { wrap.remove(); },
  };
}
