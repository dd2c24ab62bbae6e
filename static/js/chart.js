// The live chart of the Simulation tab (plotly.js, served locally from /vendor/plotly.min.js).
// Three stacked panes that share the time axis: the process variables with their set points,
// the manipulated variables, and every other signal (states, disturbances); the errors e have
// their own axis on the right of the PV pane. Each variable keeps its declared colour; a loop's
// set point r is its PV colour dashed, e dotted.
//
// A redraw hands plotly only the visible time window, thinned to the plot's pixel width
// (the minimum and maximum of each pixel column, so no peak is lost): its cost depends on the
// window's pixels, not on the 20 000 rows kept. The y-axes fit the visible window unless the
// student typed limits (per pane; empty = automatic).

import { loopColumns, variables } from "./util.js";
import { timeUnit } from "./units.js";

const MAX_ROWS = 20000; // rows kept in the page; older traces come back from the server (history)
const REDRAW_MS = 100;
/** Panes top to bottom; "e" is an axis overlaying the PV pane on the right. */
export const PANES = [
  { key: "pv", axis: "y", title: "PV" },
  { key: "e", axis: "y4", title: "e", overlay: "y" },
  { key: "mv", axis: "y2", title: "MV" },
  { key: "other", axis: "y3", title: "Other" },
];
const AXIS_OF = Object.fromEntries(PANES.map((p) => [p.key, p.axis]));

/** First index i with t[i] >= x (t ascending). */
function lowerBound(t, x) {
  let lo = 0;
  let hi = t.length;
  while (lo < hi) {
    const mid = (lo + hi) >> 1;
    if (t[mid] < x) lo = mid + 1;
    else hi = mid;
  }
  return lo;
}

/**
 * Samples i0 <= i < i1 of (t, y) thinned to `buckets` columns: each keeps its minimum and maximum
 * in time order. One sample either side is added (outside the window) so lines reach the edges;
 * `lo`/`hi` are the extremes inside the window only (null when it has no finite value).
 */
export function thin(t, y, i0, i1, buckets) {
  const x = [];
  const v = [];
  let lo = Infinity;
  let hi = -Infinity;
  const push = (i) => {
    x.push(t[i]);
    v.push(y[i] ?? null);
  };
  if (i0 > 0) push(i0 - 1);
  const n = i1 - i0;
  if (n <= 2 * buckets) {
    for (let i = i0; i < i1; i++) {
      const yi = y[i];
      if (yi !== null && yi !== undefined) {
        if (yi < lo) lo = yi;
        if (yi > hi) hi = yi;
      }
      push(i);
    }
  } else {
    const size = n / buckets;
    for (let b = 0; b < buckets; b++) {
      const a = i0 + Math.floor(b * size);
      const z = Math.min(i1, i0 + Math.floor((b + 1) * size));
      let imin = -1;
      let imax = -1;
      let gap = false;
      for (let i = a; i < z; i++) {
        const yi = y[i];
        if (yi === null || yi === undefined) {
          gap = true;
          continue;
        }
        if (imin < 0 || yi < y[imin]) imin = i;
        if (imax < 0 || yi > y[imax]) imax = i;
      }
      if (imin < 0) {
        x.push(t[a]);
        v.push(null);
        continue;
      }
      if (y[imin] < lo) lo = y[imin];
      if (y[imax] > hi) hi = y[imax];
      if (gap) {
        x.push(t[a]);
        v.push(null);
      }
      if (imin === imax) push(imin);
      else if (imin < imax) { push(imin); push(imax); }
      else { push(imax); push(imin); }
    }
  }
  if (i1 < t.length) push(i1);
  return { x, y: v, lo: lo <= hi ? lo : null, hi: lo <= hi ? hi : null };
}

/**
 * A readable automatic range around [lo, hi]: padded, then widened to a whole number of
 * quarter-decades of its span, so that it changes (and plotly redraws the axis) only when the
 * signal leaves it, not on every frame.
 */
function padRange(lo, hi) {
  const pad = hi > lo ? 0.06 * (hi - lo) : Math.max(Math.abs(lo) * 0.05, 0.5);
  const a = lo - pad;
  const b = hi + pad;
  const step = 10 ** Math.floor(Math.log10(b - a)) / 4;
  return [Math.floor(a / step) * step, Math.ceil(b / step) * step];
}

export class Chart {
  constructor(root, readout = null) {
    this.root = root;
    this.readout = readout; // an <output> for the cursor and hover readout
    this.columns = [];
    this.data = {}; // column -> array; also the kept set points of an earlier pairing ("ghosts")
    this.ghosts = {}; // column -> {label, color, unit, pane, dash}
    this.minRows = MAX_ROWS;
    this.maxRows = MAX_ROWS;
    this.view = null; // {columns, data} shown instead of live data while looking back
    this.plant = null;
    this.state = null;
    this.pairingKey = null;
    this.range = { min: 0, max: 10, follow: true };
    this.limits = {}; // pane key -> {min, max} typed by the student (null: automatic)
    this.auto = {}; // pane key -> [lo, hi] in force when automatic (shown as placeholders)
    this.cursor = null; // time of the pinned cursor line, or null
    this.hoverT = null;
    this.hovering = false; // the pointer is on the chart: plotly draws (its hover needs its data)
    this.frame = null; // what plotly drew last (layout, width, traces); see draw()
    this.lines = null; // the line path of each trace plotly drew
    this.dirty = false;
    this.ready = false;
    this.lastT = 0;
    this.revision = 0;
    this.stats = { last: 0, points: 0 }; // the last redraw: ms, points handed to plotly
    this.prediction = null; // a predictive controller's latest prediction (frame.prediction)
    this.predictionShown = true;
    this.onDraw = null; // called after each redraw (the y-limit boxes show the ranges)
    this.timer = setInterval(() => this.dirty && this.draw(), REDRAW_MS);
  }

  /** The plant or pairing changed: the traces and their panes follow. */
  configure(plant, state) {
    const key = JSON.stringify(state?.pairing ?? null);
    if (this.plant?.name === plant?.name && this.pairingKey !== null && key !== this.pairingKey) {
      this.keepOldLoops(plant, JSON.parse(this.pairingKey));
    }
    this.pairingKey = key;
    this.plant = plant;
    this.state = state;
    this.dirty = true;
  }

  /**
   * A single loop's set point and error are always recorded as "r" and "e": after a PV
   * re-pairing, the rows recorded so far keep the old PV's name (r of ω stays "r (ω set point)"),
   * and r/e go on empty for the new PV.
   */
  keepOldLoops(plant, oldPairing) {
    const vars = variables(plant);
    const n = this.data.t?.length ?? 0;
    for (const l of loopColumns(oldPairing)) {
      if (l.r !== "r") continue; // several loops: the columns are named after their PV already
      const pv = vars[l.pv];
      const name = pv?.label ?? l.pv;
      for (const [col, label, dash, pane] of [[l.r, `r (${name} set point)`, "dash", "other"],
        [l.e, `e = r − ${name}`, "dot", "other"]]) {
        const arr = this.data[col];
        if (!arr || !arr.some((v) => v !== null && v !== undefined)) continue;
        let ghost = `${col}@${l.pv}`;
        for (let k = 2; ghost in this.data; k++) ghost = `${col}@${l.pv}#${k}`;
        this.data[ghost] = arr;
        this.data[col] = new Array(n).fill(null);
        this.ghosts[ghost] = { label: `${label}, earlier pairing`, color: pv?.color, unit: pv?.unit, pane, dash };
      }
    }
  }

  reset(columns) {
    this.columns = columns ?? this.columns;
    this.data = Object.fromEntries(this.columns.map((c) => [c, []]));
    this.ghosts = {};
    this.lastT = 0;
    this.dirty = true;
  }

  /** New columns start empty (null) at the present length; columns that went on get nulls. */
  adopt(columns) {
    const n = this.data.t?.length ?? 0;
    for (const c of columns) if (!(c in this.data)) this.data[c] = new Array(n).fill(null);
    this.columns = columns;
  }

  /** Append recorded rows (a "frame" message, or live rows of a "history" reply). */
  append(columns, rows) {
    if (!rows?.length) return;
    const t0 = rows[0][0];
    if (t0 < this.lastT - 1e-9) this.reset(columns); // Clear restarted the run at t = 0
    else if (columns.join() !== this.columns.join()) this.adopt(columns);
    const index = Object.fromEntries(columns.map((c, j) => [c, j]));
    for (const [c, arr] of Object.entries(this.data)) {
      const j = index[c];
      if (j === undefined) for (let k = 0; k < rows.length; k++) arr.push(null);
      else for (const row of rows) arr.push(row[j]);
      if (arr.length > this.maxRows) arr.splice(0, arr.length - this.maxRows);
    }
    this.lastT = rows[rows.length - 1][0];
    this.dirty = true;
  }

  /** First time in the page's buffer (look-back earlier than this asks the server). */
  firstT() {
    return this.data.t?.[0] ?? 0;
  }

  showView(columns, rows) {
    const data = Object.fromEntries(columns.map((c) => [c, []]));
    columns.forEach((c, j) => rows.forEach((row) => data[c].push(row[j])));
    this.view = { columns, data };
    this.dirty = true;
  }

  clearView() {
    this.view = null;
    this.dirty = true;
  }

  /** `recordDt`: seconds between rows, so that a long window (minutes) fits in the buffer. */
  setRange(range, recordDt = null) {
    Object.assign(this.range, range);
    if (recordDt > 0) {
      const width = this.range.max - this.range.min;
      this.maxRows = Math.max(this.minRows, Math.min(200000, Math.ceil((1.2 * width) / recordDt)));
    }
    this.dirty = true;
  }

  /** The prediction to overlay (null: none). */
  setPrediction(p) {
    if (p === this.prediction) return;
    this.prediction = p;
    this.dirty = true;
  }

  setPredictionShown(on) {
    this.predictionShown = !!on;
    this.dirty = true;
  }

  /**
   * The overlay's traces: each predicted variable dashed in its own colour on its pane (a
   * paired CV on the PV pane, an MV on the MV pane), from the sample's time to the horizon.
   */
  predictionTraces(extremes, x1) {
    const p = this.prediction;
    if (!p || !this.predictionShown || this.view || !this.plant) return [];
    const vars = variables(this.plant);
    const pvs = new Set(loopColumns(this.state?.pairing).map((l) => l.pv));
    const mvs = new Set((this.plant.inputs ?? []).map((v) => v.name));
    const out = [];
    for (const [name, s] of Object.entries(p.series ?? {})) {
      const v = vars[name];
      const pane = mvs.has(name) ? "mv" : pvs.has(name) ? "pv" : "other";
      const label = `${v?.label ?? name} predicted`;
      for (let i = 0; i < s.t.length; i++) {
        const y = s.y[i];
        if (s.t[i] > x1 || y === null || !Number.isFinite(y)) continue;
        const e = (extremes[pane] ??= [Infinity, -Infinity]);
        e[0] = Math.min(e[0], y);
        e[1] = Math.max(e[1], y);
      }
      out.push({
        type: "scatter", mode: "lines", x: s.t, y: s.y, name: label, xaxis: "x", yaxis: AXIS_OF[pane],
        line: { color: v?.color ?? "#888", width: 1.8, dash: "longdash" }, opacity: 0.85, meta: `prediction:${name}`,
        hovertemplate: `%{y:.4g} ${v?.unit ?? ""}<extra>${label}</extra>`,
      });
    }
    return out;
  }

  /** Typed y limits of a pane (min or max null: that end is automatic). */
  setLimits(pane, min, max) {
    if (min === null && max === null) delete this.limits[pane];
    else this.limits[pane] = { min, max };
    this.dirty = true;
  }

  setCursor(t) {
    this.cursor = Number.isFinite(t) ? t : null;
    this.showReadout();
    this.dirty = true;
  }

  /**
   * The time window on screen now. Following the run, it moves on in steps of a fifth of its
   * width (the newest sample stays in its last fifth): between steps the axis stands still, so
   * a redraw only moves the traces, and a student can read a value without it sliding away.
   */
  window() {
    const width = Math.max(1e-6, this.range.max - this.range.min);
    if (!this.range.follow || this.view) return [this.range.min, this.range.max];
    const t = this.lastT + this.ahead(width);
    if (t <= width) return [0, width];
    const step = width / 5;
    const start = Math.ceil((t - width) / step - 1e-9) * step;
    return [start, start + width];
  }

  /** Room the following window keeps ahead of now: a shown prediction's horizon, up to half
   * the window (else "now" sits at 80-100 % of the window and the horizon is cut off). */
  ahead(width) {
    const p = this.prediction;
    if (!p || !this.predictionShown || !this.plant) return 0;
    let end = -Infinity;
    for (const s of Object.values(p.series ?? {})) if (s.t.length) end = Math.max(end, s.t[s.t.length - 1]);
    return Math.min(width / 2, Math.max(0, end - this.lastT));
  }

  /** What to draw: one entry per trace, before the window is cut out. */
  specs() {
    const plant = this.plant;
    if (!plant) return [];
    const src = this.view ?? { data: this.data };
    const vars = variables(plant);
    // What a sampled controller records (an MPC's d̂ and p̂) is charted like the plant's own.
    for (const v of this.state?.controller_info?.recorded ?? []) vars[v.name] ??= v;
    const loops = loopColumns(this.state?.pairing);
    const pvs = new Set(loops.map((l) => l.pv));
    const mvs = new Set((plant.inputs ?? []).map((v) => v.name));
    const out = [];
    // `optional`: drawn only where it was recorded (r and e exist in Auto only)
    const add = (col, pane, label, color, unit, line = {}, optional = true, short = label) => {
      // A lab may hide traces (this.hidden: column names, set by lab.js).
      // The student's "Charted variables" leave some out too (this.uncharted, by charted.js).
      if (col in src.data && !this.hidden?.has(col) && !this.uncharted?.has(col)) out.push({ col, pane, label, short, color: color ?? "#888", unit: unit ?? "", line, optional });
    };
    const addVar = (name, pane) => add(name, pane, labelOf(vars[name], name), vars[name]?.color, vars[name]?.unit,
      { width: 2 }, false, vars[name]?.label ?? name);
    for (const l of loops) {
      const pv = vars[l.pv];
      const name = pv?.label ?? l.pv;
      addVar(l.pv, "pv");
      // r and e are drawn in Manual too: the Auto part of the record keeps them (nulls elsewhere).
      add(l.r, "pv", `r (${name} set point)`, pv?.color, pv?.unit, { width: 1.6, dash: "dash" });
      add(l.e, "e", `e = r − ${name}`, pv?.color, pv?.unit, { width: 1.6, dash: "dot" });
    }
    for (const mv of mvs) addVar(mv, "mv");
    for (const name of Object.keys(vars)) if (!pvs.has(name) && !mvs.has(name)) addVar(name, "other");
    if (!this.view) {
      for (const [col, g] of Object.entries(this.ghosts)) add(col, g.pane, g.label, g.color, g.unit, { width: 1.4, dash: g.dash });
    }
    return out;
  }

  /** Traces of the visible window, thinned to the pixel width; extremes per pane in `this.auto`. */
  traces() {
    const src = this.view ?? { data: this.data };
    const t = src.data.t ?? [];
    const [x0, x1] = this.window();
    const i0 = lowerBound(t, x0 - 1e-9);
    const i1 = lowerBound(t, x1 + 1e-9);
    // A minimum and a maximum per two pixels: about one point per pixel of the plot's width.
    const buckets = Math.max(100, Math.round(((this.root.clientWidth || 800) - 120) / 2));
    const extremes = {};
    const out = [];
    for (const s of this.specs()) {
      const d = thin(t, src.data[s.col], i0, i1, buckets);
      if (d.lo === null && s.optional) continue; // nothing recorded in this window
      if (d.lo !== null) {
        const e = (extremes[s.pane] ??= [Infinity, -Infinity]);
        e[0] = Math.min(e[0], d.lo);
        e[1] = Math.max(e[1], d.hi);
      }
      out.push({
        type: "scatter", mode: "lines", x: d.x, y: d.y, name: s.label, xaxis: "x", yaxis: AXIS_OF[s.pane],
        line: { color: s.color, ...s.line }, meta: s.col,
        hovertemplate: `%{y:.4g} ${s.unit}<extra>${s.label}</extra>`,
      });
    }
    out.push(...this.predictionTraces(extremes, x1));
    this.auto = Object.fromEntries(Object.entries(extremes).map(([k, [lo, hi]]) => [k, padRange(lo, hi)]));
    return out;
  }

  /** The panes with traces, top to bottom (e counts as part of the PV pane). */
  panes(traces) {
    return PANES.filter((p) => traces.some((t) => t.yaxis === p.axis));
  }

  /** The y range of a pane: typed limits win; an open end is automatic. */
  yRange(key) {
    const auto = this.auto[key] ?? [0, 1];
    const typed = this.limits[key] ?? {};
    const lo = typed.min ?? auto[0];
    const hi = typed.max ?? auto[1];
    return hi > lo ? [lo, hi] : typed.min !== undefined && typed.min !== null ? [lo, lo + Math.abs(lo || 1)] : [hi - Math.abs(hi || 1), hi];
  }

  /** Layout with one pane per axis that has traces (PV, MV, other), stacked top to bottom. */
  layout(traces) {
    const used = this.panes(traces);
    this.used = used.map((p) => p.key);
    const stacked = used.filter((p) => !p.overlay);
    if (!stacked.length) stacked.push(PANES[0]);
    // Each pane at least 150 px tall, even on a 720 px projector.
    const height = Math.round(Math.max(Math.min(640, Math.max(320, 0.52 * window.innerHeight)), stacked.length * 175 + 110));
    if (this.root.style.height !== `${height}px`) this.root.style.height = `${height}px`;
    const gap = 0.06;
    const h = (1 - gap * (stacked.length - 1)) / stacked.length;
    const [x0, x1] = this.window();
    const layout = {
      margin: { l: 64, r: used.some((p) => p.overlay) ? 64 : 20, t: 30, b: 44 },
      showlegend: true,
      legend: { orientation: "h", x: 0, y: 1.02, yanchor: "bottom", font: { size: 13 } },
      height,
      paper_bgcolor: "rgba(0,0,0,0)",
      plot_bgcolor: "#fff",
      font: { family: "system-ui, sans-serif", color: "#1d2733", size: 13 },
      // Hover: time and value of every trace at the cursor, with a line across the panes.
      hovermode: "x unified",
      hoversubplots: "axis",
      dragmode: false,
      xaxis: {
        title: { text: `t (${timeUnit()})` }, type: "linear", range: [x0, x1], anchor: stacked[stacked.length - 1].axis, gridcolor: "#e8edf3",
        fixedrange: true, showspikes: true, spikemode: "across", spikesnap: "cursor", spikethickness: 1,
        spikecolor: "#44536a", spikedash: "solid", hoverformat: ".3f",
        unifiedhovertitle: { text: `t = %{x:.3f} ${timeUnit()}` },
      },
      shapes: this.cursor === null ? [] : [{
        type: "line", xref: "x", yref: "paper", x0: this.cursor, x1: this.cursor, y0: 0, y1: 1,
        line: { color: "#111827", width: 1.5, dash: "dashdot" },
      }],
      uirevision: "keep",
      datarevision: ++this.revision,
    };
    const domains = {};
    stacked.forEach((p, k) => {
      const top = 1 - k * (h + gap);
      domains[p.axis] = [Math.max(0, top - h), top];
    });
    for (const p of used.length ? used : [PANES[0]]) {
      const name = p.axis === "y" ? "yaxis" : `yaxis${p.axis.slice(1)}`;
      const ax = {
        title: { text: p.title, font: { size: 13 } }, zeroline: true, zerolinecolor: "#c9d1dc",
        type: "linear", gridcolor: "#e8edf3", automargin: true, fixedrange: true, range: this.yRange(p.key), autorange: false,
      };
      if (p.overlay) Object.assign(ax, { overlaying: p.overlay, side: "right", showgrid: false, zerolinecolor: "#9aa6b2", tickmode: "auto", nticks: 6 });
      else ax.domain = domains[p.axis];
      layout[name] = ax;
    }
    return layout;
  }

  draw() {
    this.dirty = false;
    if (!window.Plotly || !this.root.isConnected) return;
    if (this.root.offsetParent === null) {
      this.dirty = true; // hidden tab: draw when it is shown again
      return;
    }
    const started = performance.now();
    // No mode bar: its icon buttons have no visible labels; the time axis is set with t min/t max.
    const config = { displaylogo: false, responsive: true, displayModeBar: false };
    const traces = this.traces();
    const layout = this.layout(traces);
    const prepared = performance.now();
    // Most redraws only move the lines: the window stands still between its steps and the
    // y ranges are rounded, so the traces, axes, legend and cursor are those plotly drew last.
    // Each Plotly.react costs 7-15 ms whatever changed (it recomputes every default of five
    // axes and seven traces), so such a redraw writes the lines' paths itself from plotly's
    // own axis scales. Anything else (a window step, a new range, trace or size), and every
    // redraw while the pointer is on the chart (plotly's hover reads its own copy of the
    // data), goes through plotly.
    const frame = JSON.stringify([{ ...layout, datarevision: 0 }, this.root.clientWidth,
      traces.map((t) => [t.meta, t.yaxis, t.name])]);
    const same = frame === this.frame && !this.hovering;
    if (same && this.root._transitioning) {
      // plotly's last (zero-length) transition has not ended yet (it ends on an animation
      // frame, late on a busy machine): its paths and scales disagree until then. Wait for it;
      // going through plotly instead would start another transition, and so on.
      this.dirty = true;
      return;
    }
    const fast = same && this.moveLines(traces);
    if (!fast) {
      // With the same traces and axes as the last redraw, a (zero-length) transition makes
      // Plotly.react update the traces and ranges in place instead of redrawing the whole
      // figure (15-25 ms instead of 50-120 ms); a new trace or axis needs the whole redraw.
      const structure = JSON.stringify([traces.map((t) => [t.meta, t.yaxis, t.name]), layout.height, layout.shapes.length]);
      if (structure === this.structure) layout.transition = { duration: 0 };
      this.structure = structure;
      window.Plotly.react(this.root, traces, layout, config);
      this.frame = frame;
      this.lines = this.findLines(traces.length);
    }
    const done = performance.now();
    this.stats = { last: done - started, prepare: prepared - started, plotly: done - prepared,
      fast, points: traces.reduce((n, tr) => n + tr.x.length, 0) };
    if (!this.ready) this.hook();
    this.ready = true;
    this.onDraw?.();
  }

  /** The SVG path of each trace's line as plotly drew it, by trace index (null: not found). */
  findLines(n) {
    const lines = new Array(n).fill(null);
    for (const g of this.root.querySelectorAll(".scatterlayer .trace")) {
      const i = g.__data__?.[0]?.trace?.index;
      if (Number.isInteger(i) && i < n) lines[i] = g.querySelector("path.js-line");
    }
    return lines;
  }

  /**
   * Redraw the lines without plotly: each path's `d` from plotly's scales of its axes
   * (`l2p`, pixels from the plot's corner, as plotly's own paths are), and the traces'
   * arrays in the figure's data (the downloads and the tests read them). False when anything
   * needed is missing; the caller then goes through plotly.
   */
  moveLines(traces) {
    const gd = this.root;
    const full = gd._fullLayout;
    const xa = full?.xaxis;
    if (!xa?.l2p || !this.lines || this.lines.length !== traces.length || gd.data?.length !== traces.length) return false;
    const paths = [];
    for (let i = 0; i < traces.length; i++) {
      const tr = traces[i];
      const ya = full[tr.yaxis === "y" ? "yaxis" : `yaxis${tr.yaxis.slice(1)}`];
      const line = this.lines[i];
      if (!ya?.l2p || !line?.isConnected || gd.data[i].meta !== tr.meta) return false;
      paths.push(linePath(tr.x, tr.y, xa, ya));
    }
    for (let i = 0; i < traces.length; i++) {
      this.lines[i].setAttribute("d", paths[i]);
      gd.data[i].x = traces[i].x;
      gd.data[i].y = traces[i].y;
    }
    return true;
  }

  /** Plotly's hover and click events drive the readout and the pinned cursor. */
  hook() {
    this.root.addEventListener("pointerenter", () => { this.hovering = true; });
    this.root.addEventListener("pointerleave", () => { this.hovering = false; });
    if (!this.root.on) return;
    this.root.on("plotly_hover", (ev) => {
      const x = ev?.points?.[0]?.x;
      this.hoverT = Number.isFinite(x) ? x : null;
      this.showReadout();
    });
    this.root.on("plotly_unhover", () => {
      this.hoverT = null;
      this.showReadout();
    });
    this.root.on("plotly_click", (ev) => {
      const x = ev?.points?.[0]?.x;
      if (Number.isFinite(x)) this.onPick?.(x);
    });
  }

  /** Values of every drawn signal at time `t` (linear between the recorded samples). */
  valuesAt(t) {
    const src = this.view ?? { data: this.data };
    const ts = src.data.t ?? [];
    if (!ts.length || t < ts[0] - 1e-9 || t > ts[ts.length - 1] + 1e-9) return null;
    const i = Math.min(ts.length - 1, Math.max(1, lowerBound(ts, t)));
    const a = i - 1;
    const w = ts[i] > ts[a] ? Math.min(1, Math.max(0, (t - ts[a]) / (ts[i] - ts[a]))) : 1;
    const out = [];
    for (const s of this.specs()) {
      const y = src.data[s.col];
      const ya = y[a];
      const yb = y[i];
      let v = null;
      if (ya !== null && ya !== undefined && yb !== null && yb !== undefined) v = ya + w * (yb - ya);
      else v = (w < 0.5 ? ya : yb) ?? null;
      if (v !== null) out.push({ ...s, value: v });
    }
    return out;
  }

  /** The readout under the chart: the hovered time, else the pinned cursor. */
  showReadout() {
    if (!this.readout) return;
    const t = this.hoverT ?? this.cursor;
    if (t === null) {
      this.readout.textContent = "Point at the chart for the values at a time, or type a cursor time.";
      return;
    }
    const values = this.valuesAt(t);
    const head = `${this.hoverT !== null ? "At" : "Cursor at"} t = ${t.toFixed(3)} ${timeUnit()}`;
    if (!values) {
      this.readout.textContent = `${head}: no recorded values there`;
      return;
    }
    const num = (v) => String(Number(v.toPrecision(4)));
    this.readout.textContent = `${head}: ${values.map((v) => `${v.short} = ${num(v.value)}${v.unit ? " " + v.unit : ""}`).join("; ")}`;
  }

  /** Download the chart as it is on screen ("png" or "svg"). */
  download(format) {
    if (!window.Plotly || !this.root.data) return false;
    const name = `vcl-chart-${this.plant?.name ?? "run"}`;
    window.Plotly.downloadImage(this.root, {
      format, filename: name, width: this.root.clientWidth || 1000, height: this.root.clientHeight || 600,
    });
    return true;
  }
}

/** An SVG path through (x, y) in the pixels of axes `xa`, `ya`; a null y breaks the line. */
export function linePath(x, y, xa, ya) {
  let d = "";
  let pen = false;
  for (let i = 0; i < x.length; i++) {
    const v = y[i];
    if (v === null || v === undefined || !Number.isFinite(v)) {
      pen = false;
      continue;
    }
    d += `${pen ? "L" : "M"}${xa.l2p(x[i]).toFixed(2)},${ya.l2p(v).toFixed(2)}`;
    pen = true;
  }
  return d || "M0,0";
}

function labelOf(v, name) {
  if (!v) return name;
  return v.unit ? `${v.label} (${v.unit})` : v.label;
}
