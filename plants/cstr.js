// CSTR animation: the reactor's level, its contents coloured by the temperature, the coolant
// jacket coloured by the coolant temperature Tc, the feed (F0 + ΔF0) at the top and the outlet
// valve (F) at the bottom, with the readings and, in Auto, the level's set point.
//
// Interface (docs/authoring.md): an ES module whose default export is create(root, ctx);
// update(values, state) gets the latest recorded row {t, c, T, h, Tc, F, dF0, r..., e...}.
const NS = "http://www.w3.org/2000/svg";

function el(name, attrs, parent) {
  const node = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, String(v));
  if (parent) parent.appendChild(node);
  return node;
}

/** Blue (cold) to red (hot) for a fraction in [0, 1]. */
export function heat(f) {
  const x = Math.max(0, Math.min(1, Number.isFinite(f) ? f : 0));
  const r = Math.round(40 + 215 * x);
  const b = Math.round(230 - 200 * x);
  return `rgb(${r}, 70, ${b})`;
}

function frac(v, range) {
  const f = (v - range[0]) / (range[1] - range[0] || 1);
  return Math.max(0, Math.min(1, Number.isFinite(f) ? f : 0));
}

export default function create(root, ctx) {
  const vars = (ctx && ctx.variables) || {};
  const fmt = (x, d = 3) => (Number.isFinite(x) ? x.toFixed(d) : "–");
  const range = (n, f) => (vars[n] || {}).range || f;
  const hRange = [0, 1.0]; // the tank is 1 m tall: the level is drawn from its bottom
  const tRange = range("T", [310, 340]);
  const tcRange = range("Tc", [280, 320]);
  const fRange = range("F", [0.05, 0.15]);
  const svg = el("svg", { viewBox: "0 0 420 300", role: "img",
    "aria-label": "Reactor: level, temperature, coolant jacket, feed and outlet valve" }, null);
  root.appendChild(svg);
  const X = 120, W = 140, TOP = 50, BOT = 250, H = BOT - TOP;
  // Feed pipe and its label.
  el("rect", { x: X + 20, y: 20, width: 14, height: TOP - 20, fill: "#9ab" }, svg);
  const feedText = el("text", { x: X + 40, y: 32, "font-size": 12 }, svg);
  // Coolant jacket, then the vessel inside it.
  const jacket = el("rect", { x: X - 14, y: TOP + 20, width: W + 28, height: H - 10, rx: 10,
    fill: heat(0.5), opacity: 0.55 }, svg);
  el("rect", { x: X, y: TOP, width: W, height: H, fill: "#fff", stroke: "#444" }, svg);
  const liquid = el("rect", { x: X + 1, y: BOT - 1, width: W - 2, height: 0,
    fill: heat(0.5), opacity: 0.85 }, svg);
  const spLine = el("line", { x1: X - 6, x2: X + W + 6, y1: 0, y2: 0, stroke: "#000",
    "stroke-dasharray": "5 3", visibility: "hidden" }, svg);
  const jacketText = el("text", { x: X + W + 20, y: TOP + 40, "font-size": 12 }, svg);
  // Outlet pipe with its valve.
  el("rect", { x: X + W / 2 - 7, y: BOT, width: 14, height: 22, fill: "#9ab" }, svg);
  el("rect", { x: X + W / 2, y: BOT + 22, width: 130, height: 14, fill: "#9ab" }, svg);
  const valve = el("polygon", { points: "0,0 0,0 0,0", fill: (vars.F || {}).color || "#8c564b" },
    svg);
  const vx = X + W / 2 + 60, vy = BOT + 29;
  valve.setAttribute("points", `${vx - 12},${vy - 10} ${vx + 12},${vy + 10} ${vx + 12},${vy - 10}`
    + ` ${vx - 12},${vy + 10}`);
  const valveText = el("text", { x: vx + 30, y: vy + 4, "font-size": 12 }, svg);
  // Readings.
  const readings = el("text", { x: 10, y: TOP + 10, "font-size": 12 }, svg);
  const lines = ["c", "T", "h"].map((n, i) => el("tspan", { x: 10, dy: i ? 18 : 0,
    fill: (vars[n] || {}).color || "#000" }, readings));

  function update(values, state) {
    const v = values || {};
    const st = state || {};
    const fh = frac(v.h, hRange);
    const hpx = (H - 2) * fh;
    liquid.setAttribute("y", String(BOT - 1 - hpx));
    liquid.setAttribute("height", String(hpx));
    liquid.setAttribute("fill", heat(frac(v.T, tRange)));
    liquid.dataset.fraction = String(fh); // the filled share of the tank (read by the tests)
    jacket.setAttribute("fill", heat(frac(v.Tc, tcRange)));
    valve.setAttribute("opacity", String(0.25 + 0.75 * frac(v.F, fRange)));
    const params = st.plant_params || st.parameters || {};
    const f0 = Number(params.F0);
    const feed = (Number.isFinite(f0) ? f0 : 0.1) + (Number.isFinite(v.dF0) ? v.dF0 : 0);
    feedText.textContent = `feed F0 + ΔF0 = ${fmt(feed, 4)} m³/min`;
    jacketText.textContent = `coolant Tc = ${fmt(v.Tc, 1)} K`;
    valveText.textContent = `F = ${fmt(v.F, 4)}`;
    lines[0].textContent = `c = ${fmt(v.c)} kmol/m³`;
    lines[1].textContent = `T = ${fmt(v.T, 1)} K`;
    lines[2].textContent = `h = ${fmt(v.h)} m`;
    const r = Number.isFinite(v.r_h) ? v.r_h : undefined;
    if (st.mode === "auto" && r !== undefined) {
      const y = BOT - 1 - (H - 2) * frac(r, hRange);
      spLine.setAttribute("y1", String(y));
      spLine.setAttribute("y2", String(y));
      spLine.setAttribute("visibility", "visible");
    } else {
      spLine.setAttribute("visibility", "hidden");
    }
  }

  return { update, destroy() { svg.remove(); } };
}
