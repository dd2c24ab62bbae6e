// The Analysis tab (#analysis-root) and the controller's own analysis (#controller-analysis-root)
// (seed 2.3.4). Listens for the document events "vcl:analysis" (the server's analysis of the
// present configuration: see vcl/analysis/__init__.py) and "vcl:state" (to say that a new
// analysis is on its way after a change). plotly.js is window.Plotly, served by the lab itself.
//
// Every graph has typed axis limits (minimum, maximum) with a reset, and PNG/SVG downloads.

import { el, fmt } from "./util.js";
import { timeUnit } from "./units.js";

const GRAPHS = [
  { id: "step", title: "Unit-step response", axes: [["xaxis", "t"], ["yaxis", "y"]] },
  { id: "pz", title: "Pole-zero map", axes: [["xaxis", "Re"], ["yaxis", "Im"]] },
  { id: "bode", title: "Bode plot", axes: [["xaxis", "ω"], ["yaxis", "magnitude"], ["yaxis2", "phase"]] },
  { id: "nyquist", title: "Nyquist plot", axes: [["xaxis", "Re"], ["yaxis", "Im"]] },
  { id: "nichols", title: "Nichols plot", axes: [["xaxis", "phase"], ["yaxis", "magnitude"]] },
  { id: "rlocus", title: "Root locus", axes: [["xaxis", "Re"], ["yaxis", "Im"]] },
];

// Our own labelled controls replace plotly's mode bar (typed ranges, reset, downloads).
const PLOT_CONFIG = { displayModeBar: false, responsive: true };
const FONT = { family: "system-ui, sans-serif", size: 12 };

/** A graph: its figure, Plotly div and the user's typed axis ranges (kept across updates). */
class Graph {
  constructor(parent, spec, prefix) {
    this.spec = spec;
    this.ranges = {}; // axis key -> [min, max] typed by the user
    this.layout = {};
    this.id = `${prefix}-${spec.id}`;
    const headingId = `${this.id}-title`;
    this.plot = el("div", { class: "analysis-plot", id: `${this.id}-plot` });
    // Every graph repeats the same labels ("Reset axes", "t min"): the group, named by the
    // graph's title, tells a screen-reader user which graph a control belongs to.
    const controls = el("div", { class: "axis-controls", role: "group", "aria-labelledby": headingId });
    this.inputs = {};
    for (const [key, name] of spec.axes) {
      for (const end of ["min", "max"]) {
        const inputId = `${this.id}-${key}-${end}`;
        const input = el("input", { id: inputId, type: "number", step: "any", inputmode: "decimal", size: 7 });
        input.addEventListener("change", () => this.applyTyped(key));
        this.inputs[`${key}-${end}`] = input;
        // label and box stay together when the row wraps
        controls.append(el("span", { class: "axis-pair" },
          el("label", { for: inputId, class: "axis-field" }, `${name} ${end}`), input));
      }
    }
    const reset = el("button", { type: "button", text: "Reset axes", onclick: () => this.reset() });
    const png = el("button", { type: "button", text: "Download PNG", onclick: () => this.download("png") });
    const svg = el("button", { type: "button", text: "Download SVG", onclick: () => this.download("svg") });
    controls.append(reset, png, svg);
    this.figure = el("figure", { class: "analysis-graph", id: this.id, "aria-labelledby": headingId },
      el("figcaption", { id: headingId, class: "graph-title", text: spec.title }), this.plot, controls);
    parent.append(this.figure);
    // A graph drawn while its tab was hidden has zero width: redraw when it gets its size.
    new ResizeObserver(() => {
      if (this.traces && this.plot.offsetWidth > 0) window.Plotly?.Plots.resize(this.plot);
    }).observe(this.plot);
  }

  applyTyped(key) {
    const lo = parseFloat(this.inputs[`${key}-min`].value);
    const hi = parseFloat(this.inputs[`${key}-max`].value);
    if (Number.isFinite(lo) && Number.isFinite(hi) && hi > lo) {
      this.ranges[key] = [lo, hi];
      this.inputs[`${key}-min`].removeAttribute("aria-invalid");
      this.inputs[`${key}-max`].removeAttribute("aria-invalid");
      this.redraw();
    } else if (this.inputs[`${key}-min`].value !== "" && this.inputs[`${key}-max`].value !== "") {
      this.inputs[`${key}-max`].setAttribute("aria-invalid", "true");
    }
  }

  reset() {
    this.ranges = {};
    this.redraw();
  }

  download(format) {
    if (!window.Plotly || !this.plot.data) return;
    window.Plotly.downloadImage(this.plot, { format, filename: `vcl-${this.spec.id}`, width: 900, height: 520 });
  }

  /** Draw ``traces`` with ``layout``; axis ranges typed by the user win over automatic ones. */
  draw(traces, layout) {
    this.traces = traces;
    this.layout = layout;
    this.redraw();
  }

  redraw() {
    if (!window.Plotly || !this.traces) return;
    const layout = structuredClone(this.layout);
    for (const [key] of this.spec.axes) {
      const ax = (layout[key] = layout[key] ?? {});
      const typed = this.ranges[key];
      if (typed) {
        ax.autorange = false;
        ax.range = ax.type === "log" ? typed.map((v) => Math.log10(Math.max(v, 1e-300))) : typed;
      } else {
        ax.autorange = true;
        delete ax.range;
      }
    }
    window.Plotly.react(this.plot, this.traces, layout, PLOT_CONFIG).then(() => this.showRanges());
  }

  /** Put the ranges in force into the min/max fields, so they can be edited from there. */
  showRanges() {
    const full = this.plot._fullLayout;
    if (!full) return;
    for (const [key] of this.spec.axes) {
      const ax = full[key];
      if (!ax?.range) continue;
      const r = ax.type === "log" ? ax.range.map((v) => 10 ** v) : ax.range;
      for (const [i, end] of [[0, "min"], [1, "max"]]) {
        const input = this.inputs[`${key}-${end}`];
        if (document.activeElement !== input) input.value = String(Number(Number(r[i]).toPrecision(4)));
      }
    }
  }
}

function baseLayout(x, y, extra = {}) {
  return {
    margin: { l: 58, r: 18, t: 10, b: 44 },
    font: FONT,
    showlegend: false,
    height: 280,
    xaxis: { title: { text: x }, zeroline: true },
    yaxis: { title: { text: y }, zeroline: true },
    uirevision: "keep",
    ...extra,
  };
}

const cx = (list) => ({ x: (list ?? []).map((p) => p.re), y: (list ?? []).map((p) => p.im) });

function poleZeroTraces(poles, zeros, color, name = "") {
  const p = cx(poles);
  const z = cx(zeros);
  return [
    { ...p, mode: "markers", type: "scatter", name: `${name}poles`, marker: { symbol: "x-thin", size: 12, line: { width: 2, color } } },
    { ...z, mode: "markers", type: "scatter", name: `${name}zeros`, marker: { symbol: "circle-open", size: 11, line: { width: 2, color } } },
  ];
}

function complexText(p) {
  if (!p.im) return fmt(p.re, 5);
  return `${fmt(p.re, 5)} ${p.im < 0 ? "−" : "+"} ${fmt(Math.abs(p.im), 5)}j`;
}

function coeffText(tf) {
  return `numerator [${tf.num.map((c) => fmt(c, 6)).join(", ")}], denominator [${tf.den.map((c) => fmt(c, 6)).join(", ")}]`;
}

/** The Analysis tab. */
class AnalysisTab {
  constructor(root) {
    this.root = root;
    this.root.replaceChildren();
    this.banner = el("p", { class: "analysis-banner", id: "analysis-banner", "aria-live": "polite", text: "Waiting for the analysis…" });
    this.busy = el("p", { class: "analysis-busy", hidden: true, text: "Updating…" });
    this.error = el("p", { class: "analysis-error", role: "alert", hidden: true });
    this.context = el("ul", { class: "analysis-notes" });
    // MIMO plants: which loop the transfer function and the graphs show.
    this.loopSelect = el("select", { id: "analysis-loop" });
    this.loopSelect.addEventListener("change", () => {
      window.VCL?.send({ type: "analyse", pv: this.loopSelect.value });
    });
    this.loopField = el("p", { class: "analysis-loop", hidden: true },
      el("label", { for: "analysis-loop", text: "Loop shown" }), " ", this.loopSelect);
    this.tf = el("div", { class: "analysis-tf", id: "analysis-tf" });
    this.coeffs = el("p", { class: "coeffs", id: "analysis-coeffs" });
    this.summary = el("ul", { class: "analysis-summary", id: "analysis-summary" });
    this.poleTable = el("table", { class: "pole-table", id: "analysis-poles" });
    const grid = el("div", { class: "analysis-graphs" });
    // Dynamics the controller's gains place (a flocking law's position errors): shown even
    // when the loop itself has no linear model.
    this.designs = el("section", { class: "analysis-designs", id: "analysis-designs", hidden: true, "aria-labelledby": "analysis-designs-title" },
      el("h3", { id: "analysis-designs-title", text: "Dynamics the gains place" }));
    this.designGrid = el("div", { class: "analysis-graphs" });
    this.designText = el("div", { class: "analysis-design-text" });
    this.designs.append(this.designText, this.designGrid);
    this.designGraphs = [];
    this.root.append(
      this.banner, this.busy, this.error, this.loopField, this.context, this.designs,
      el("h3", { text: "Transfer function" }), this.tf, this.coeffs,
      el("h3", { text: "Summary" }), this.summary, this.poleTable,
      el("h3", { text: "Graphs" }), grid,
    );
    this.graphs = Object.fromEntries(GRAPHS.map((g) => [g.id, new Graph(grid, g, "analysis")]));
    this.last = null;
  }

  pending() {
    this.busy.hidden = false;
  }

  show(msg) {
    this.busy.hidden = true;
    this.last = msg;
    this.banner.textContent = msg.banner;
    this.banner.dataset.loop = msg.closed ? "closed" : "open";
    this.root.dataset.loop = msg.closed ? "closed" : "open";
    this.renderDesigns(msg.designs ?? []);
    if (msg.error) {
      this.error.hidden = false;
      this.error.textContent = msg.error;
      return;
    }
    this.error.hidden = true;
    const pair = msg.pair;
    const nLoops = msg.pairs?.length ?? 1;
    this.loopField.hidden = nLoops < 2;
    if (nLoops > 1) {
      const label = (name) => this.labels?.[name] ?? name;
      const options = msg.pairs.map(([mv, pv]) => el("option", { value: pv, text: `${label(mv)} → ${label(pv)}` }));
      this.loopSelect.replaceChildren(...options);
      this.loopSelect.value = pair.pv;
    }
    const notes = [
      msg.closed
        ? `From the set point of ${pair.pv_label} to ${pair.pv_label}${nLoops > 1 ? ` (loop ${pair.mv_label} → ${pair.pv_label}; poles and stability are those of all ${nLoops} loops)` : ""}`
        : `From ${pair.mv_label} to ${pair.pv_label}${nLoops > 1 ? ` (poles are those of the whole plant seen from the ${nLoops} pairs)` : ""}`,
      ...(msg.notes ?? []),
    ];
    this.context.replaceChildren(...notes.map((n) => el("li", { text: n })));
    this.tf.innerHTML = msg.tf.mathml; // built by the server from numbers only
    this.coeffs.textContent = coeffText(msg.tf);
    this.summary.replaceChildren(...msg.summary.text.map((t) => el("li", { text: t })));
    this.renderPoleTable(msg.summary.poles);
    this.renderGraphs(msg);
  }

  renderDesigns(designs) {
    this.designs.hidden = designs.length === 0;
    const blocks = designs.map((d, k) => {
      const poles = d.poles.map((p) => `${complexText(p)} (damping ${fmt(p.damping, 3)}, ω_n ${fmt(p.wn)} rad/${timeUnit()})`).join("; ");
      const verdict = d.warning
        ? el("p", { class: "analysis-warning", role: "alert", id: `analysis-design-${k}-verdict`, text: d.warning })
        : el("p", { class: "analysis-design-ok", id: `analysis-design-${k}-verdict`, text: `Stable: 2 % settling time ${fmt(d.settling_time)} ${timeUnit()}, overshoot ${fmt(d.overshoot, 3)} %.` });
      const tf = el("div", { class: "analysis-tf" });
      tf.innerHTML = d.tf.mathml; // built by the server from numbers only
      return el("div", { class: "analysis-design", id: `analysis-design-${k}` },
        el("h4", { text: d.title }), tf,
        el("p", { class: "coeffs", id: `analysis-design-${k}-poles`, text: `Poles: ${poles}.` }), verdict,
        el("p", { class: "coeffs", text: `Its unit-step response (below): ${d.step_of}.` }));
    });
    this.designText.replaceChildren(...blocks);
    designs.forEach((d, k) => {
      if (!this.designGraphs[k]) {
        this.designGraphs[k] = new Graph(this.designGrid, { id: `design-${k}`, title: "", axes: [["xaxis", "t"], ["yaxis", "y"]] }, "analysis");
      }
      const graph = this.designGraphs[k];
      graph.figure.hidden = false;
      graph.figure.querySelector("figcaption").textContent = `Unit-step response, ${d.title}`;
      const traces = [{ x: d.step.t, y: d.step.y, type: "scatter", mode: "lines", name: "response", line: { color: "#1f77b4", width: 2 } }];
      if (d.step.final !== null) {
        traces.push({ x: [d.step.t[0], d.step.t[d.step.t.length - 1]], y: [d.step.final, d.step.final], type: "scatter", mode: "lines", name: "final value", line: { color: "#888", dash: "dot", width: 1 } });
      }
      graph.draw(traces, baseLayout(`t (${timeUnit()})`, "response"));
    });
    this.designGraphs.slice(designs.length).forEach((g) => { g.figure.hidden = true; });
  }

  renderPoleTable(rows) {
    const head = el("tr", {}, ...["Pole", "Damping ratio", `Natural frequency (rad/${timeUnit()})`, `Time constant (${timeUnit()})`].map((h) => el("th", { scope: "col", text: h })));
    const body = rows.map((p) => el("tr", {},
      el("td", { text: complexText(p) + (p.approximate ? " (Padé)" : "") }), el("td", { text: fmt(p.damping, 3) }),
      el("td", { text: fmt(p.wn) }), el("td", { text: fmt(p.tau) })));
    this.poleTable.replaceChildren(el("caption", { text: "Poles" }), el("thead", {}, head), el("tbody", {}, ...body));
  }

  renderGraphs(msg) {
    const c = msg.colors?.pv ?? "#1f77b4";
    const cm = msg.colors?.mv ?? "#d62728";
    const pvUnit = msg.units?.pv ? ` (${msg.units.pv})` : "";
    const g = this.graphs;
    const step = [{ x: msg.step.t, y: msg.step.y, type: "scatter", mode: "lines", name: msg.pair.pv_label, line: { color: c, width: 2 } }];
    if (msg.step.final !== null && msg.summary.stable) {
      step.push({ x: [msg.step.t[0], msg.step.t[msg.step.t.length - 1]], y: [msg.step.final, msg.step.final], type: "scatter", mode: "lines", name: "final value", line: { color: "#888", dash: "dot", width: 1 } });
    }
    g.step.draw(step, baseLayout(`t (${timeUnit()})`, `${msg.pair.pv_label}${msg.closed ? "" : pvUnit}`));

    g.pz.draw(poleZeroTraces(msg.poles, msg.zeros, c), baseLayout("Re", "Im"));

    const w = msg.bode.omega;
    g.bode.draw([
      { x: w, y: msg.bode.mag_db, type: "scatter", mode: "lines", name: "magnitude", line: { color: c, width: 2 } },
      { x: w, y: msg.bode.phase_deg, type: "scatter", mode: "lines", name: "phase", xaxis: "x", yaxis: "y2", line: { color: cm, width: 2 } },
    ], baseLayout(`ω (rad/${timeUnit()})`, "magnitude (dB)", {
      height: 380,
      xaxis: { title: { text: `ω (rad/${timeUnit()})` }, type: "log", anchor: "y2" },
      yaxis: { title: { text: "magnitude (dB)" }, domain: [0.55, 1] },
      yaxis2: { title: { text: "phase (°)" }, domain: [0, 0.45] },
      grid: { rows: 2, columns: 1 },
    }));

    const ny = msg.nyquist;
    const mirror = (a) => a.slice().reverse();
    g.nyquist.draw([
      { x: ny.re, y: ny.im, type: "scatter", mode: "lines", name: "ω > 0", line: { color: c, width: 2 } },
      { x: mirror(ny.re), y: mirror(ny.im).map((v) => (v === null ? null : -v)), type: "scatter", mode: "lines", name: "ω < 0", line: { color: c, width: 1, dash: "dash" } },
      { x: [-1], y: [0], type: "scatter", mode: "markers", name: "−1", marker: { symbol: "cross", size: 10, color: "#c00" } },
    ], baseLayout(`Re (${ny.of})`, "Im"));

    g.nichols.draw([
      { x: msg.nichols.phase_deg, y: msg.nichols.mag_db, type: "scatter", mode: "lines", name: msg.nichols.of, line: { color: c, width: 2 } },
      { x: [-180], y: [0], type: "scatter", mode: "markers", name: "critical point", marker: { symbol: "cross", size: 10, color: "#c00" } },
    ], baseLayout(`phase of the ${msg.nichols.of} (°)`, "magnitude (dB)"));

    const rl = msg.root_locus;
    if (rl) {
      const traces = rl.branches.map((b, k) => ({ x: b.re, y: b.im, type: "scatter", mode: "lines", name: `branch ${k + 1}`, line: { color: c, width: 1.5 }, opacity: 0.7 }));
      traces.push(...poleZeroTraces(rl.open_poles, rl.open_zeros, "#555", "open-loop "));
      const m = cx(rl.marked);
      traces.push({ ...m, type: "scatter", mode: "markers", name: rl.caption, marker: { symbol: "square", size: 9, color: cm } });
      g.rlocus.draw(traces, baseLayout("Re", "Im", {
        annotations: [{ text: `■ ${rl.caption} (${rl.gain_name} = ${fmt(rl.present_gain)})`, xref: "paper", yref: "paper", x: 0, y: 1.02, showarrow: false, xanchor: "left", yanchor: "bottom", font: { size: 11, color: cm } }],
        margin: { l: 58, r: 18, t: 26, b: 44 },
      }));
    }
  }
}

/** The controller's transfer function and pole-zero map, beside its documentation. */
class ControllerPanel {
  constructor(root) {
    this.root = root;
    root.replaceChildren();
    this.tf = el("div", { class: "analysis-tf", id: "controller-analysis-tf" });
    this.coeffs = el("p", { class: "coeffs", id: "controller-analysis-coeffs" });
    this.pz = el("p", { class: "coeffs", id: "controller-analysis-pz" });
    root.append(el("h3", { text: "Controller poles and zeros" }), this.tf, this.coeffs, this.pz);
    this.graph = new Graph(root, { id: "pz", title: "Controller pole-zero map", axes: [["xaxis", "Re"], ["yaxis", "Im"]] }, "controller");
  }

  show(info, color) {
    if (!info) return;
    if (!info.available) {
      this.tf.textContent = info.message;
      this.coeffs.textContent = "";
      this.pz.textContent = "";
      this.graph.figure.hidden = true;
      return;
    }
    this.graph.figure.hidden = false;
    this.tf.innerHTML = info.tf.mathml;
    this.coeffs.textContent = coeffText(info.tf) + (info.sample_time ? `, sample time ${fmt(info.sample_time)} ${timeUnit()}` : "");
    const list = (a) => (a.length ? a.map(complexText).join(", ") : "none");
    this.pz.textContent = `Poles: ${list(info.tf.poles)}. Zeros: ${list(info.tf.zeros)}.`;
    this.graph.draw(poleZeroTraces(info.tf.poles, info.tf.zeros, color), baseLayout("Re", "Im"));
  }
}

// Styles of this module's own elements (the page's stylesheet knows nothing of them).
const CSS = `
.analysis-banner { font-weight: 600; padding: 6px 10px; border-radius: 6px; background: #eef3f8; }
.analysis-banner[data-loop="closed"] { background: #e4f4e8; }
.analysis-busy { color: #666; font-style: italic; }
.analysis-error { color: #a00; }
.analysis-tf { overflow-x: auto; font-size: 1.1em; }
.analysis-graphs { display: grid; grid-template-columns: repeat(auto-fill, minmax(340px, 1fr)); gap: 12px; }
.analysis-graph { margin: 0; border: 1px solid #d6dde5; border-radius: 8px; padding: 6px; }
.analysis-graph .graph-title { font-weight: 600; }
.axis-controls { display: flex; flex-wrap: wrap; gap: 4px 8px; align-items: center; font-size: 0.85em; }
.axis-controls input { width: 6.5em; }
.axis-pair { display: inline-flex; gap: 4px; align-items: center; white-space: nowrap; }
.analysis-warning { color: #8a1c00; background: #fdecea; border-left: 4px solid #c0392b; padding: 4px 8px; font-weight: 600; }
.analysis-design-ok { color: #1e5e2e; }
.analysis-design h4 { margin: 8px 0 2px; }
.pole-table { border-collapse: collapse; margin: 6px 0; }
.pole-table th, .pole-table td { border: 1px solid #d6dde5; padding: 2px 8px; text-align: right; }
`;

function start() {
  document.head.append(el("style", { text: CSS }));
  const root = document.getElementById("analysis-root");
  const croot = document.getElementById("controller-analysis-root");
  const tab = root ? new AnalysisTab(root) : null;
  const ctrl = croot ? new ControllerPanel(croot) : null;
  let lastKey = null;
  document.addEventListener("vcl:analysis", (ev) => {
    const msg = ev.detail;
    tab?.show(msg);
    ctrl?.show(msg.controller, msg.colors?.mv ?? "#d62728");
  });
  document.addEventListener("vcl:state", (ev) => {
    // A change the analysis depends on: a new one is coming; say so until it arrives.
    const s = ev.detail;
    // The variables' labels (q₁, h₂) for the "Loop shown" menu.
    if (tab && Array.isArray(s.columns)) tab.labels = Object.fromEntries(s.columns.map((c) => [c.name, c.label]));
    const key = JSON.stringify([s.plant, s.controller, s.plant_params, s.controller_params, s.mode, s.pairing]);
    if (lastKey !== null && key !== lastKey) tab?.pending();
    lastKey = key;
  });
}

if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", start);
else start();
