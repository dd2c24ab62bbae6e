// Saturated MVs (issue 11, "Honest limits"). A plant declares its actuators' limits
// (`limits` of an MV: the DC motor's -24 ... 24 V) and the engine applies no more than that,
// in Manual and Auto. This module watches the recorded rows the page holds and says, on the
// Simulation tab (#saturation-message) and beside the bias (#saturation-note), when an MV sits at
// a limit, and flags a closed loop whose MV swings from one limit to the other, or stays at one
// while the error grows, as "saturated, likely unstable": a linear loop that would diverge
// becomes a bounded oscillation between the limits once the actuator saturates, which the
// divergence check (values beyond 1e9) never sees.

import { fmt } from "./util.js";

/** Seconds of the newest record judged (at most the plant's time scale). */
export const WINDOW = 5;

function atLimit(v, lim) {
  return v !== null && v !== undefined && Math.abs(v - lim) <= 1e-9 * Math.max(1, Math.abs(lim));
}

/**
 * What the newest `WINDOW` seconds say of one MV with limits [lo, hi]: whether it is at a limit
 * now (`now`: "low", "high" or null), how often it went from one limit to the other
 * (`swings`), the share of samples at a limit, and whether |e| grew over a stretch at a limit.
 */
export function judge(t, u, e, lo, hi, window = WINDOW) {
  const n = t.length;
  const out = { now: null, swings: 0, share: 0, growing: false };
  if (!n) return out;
  const last = u[n - 1];
  out.now = atLimit(last, hi) ? "high" : atLimit(last, lo) ? "low" : null;
  const t0 = t[n - 1] - window;
  let i0 = n - 1;
  while (i0 > 0 && t[i0 - 1] >= t0) i0--;
  let side = null;
  let at = 0;
  for (let i = i0; i < n; i++) {
    const s = atLimit(u[i], hi) ? "high" : atLimit(u[i], lo) ? "low" : null;
    if (s) {
      at++;
      if (side && s !== side) out.swings++;
      side = s;
    }
  }
  out.share = at / (n - i0);
  // Stuck at one limit over the whole window while the error grows: the loop runs away.
  if (e && out.share === 1 && t[n - 1] - t[i0] >= 0.5 * window) {
    const a = Math.abs(e[i0] ?? 0);
    const b = Math.abs(e[n - 1] ?? 0);
    out.growing = b > 1.5 * a && b > 1e-9;
  }
  return out;
}

export class Saturation {
  constructor(app, message, note) {
    this.app = app;
    this.message = message; // #saturation-message on the Simulation tab
    this.note = note; // #saturation-note beside the bias
    this.last = "";
    this.timer = setInterval(() => this.update(), 250);
  }

  /** MVs with limits and, for each, the error of its loop (Auto) or null. */
  limited() {
    const state = this.app.state;
    const plant = state?.plant_info ?? this.app.catalog?.plants?.find?.((p) => p.name === state?.plant);
    const loops = state?.pairing ?? [];
    const single = loops.length === 1;
    return (plant?.inputs ?? []).filter((v) => Array.isArray(v.limits)).map((v) => {
      const loop = loops.find(([mv]) => mv === v.name);
      const e = loop ? (single ? "e" : `e_${loop[1]}`) : null;
      return { mv: v, e };
    });
  }

  update() {
    const data = this.app.chart?.view ? null : this.app.chart?.data;
    const auto = this.app.state?.mode === "auto";
    const said = [];
    let unstable = false;
    for (const { mv, e } of data?.t?.length ? this.limited() : []) {
      const u = data[mv.name];
      if (!u) continue;
      const [lo, hi] = mv.limits;
      const j = judge(data.t, u, auto && e ? data[e] : null, lo, hi);
      const unit = mv.unit ? ` ${mv.unit}` : "";
      const span = `${fmt(lo)} … ${fmt(hi)}${unit}`;
      if (auto && (j.swings >= 2 || j.growing)) {
        unstable = true;
        said.push(j.swings >= 2
          ? `${mv.label} saturated, likely unstable: it swings between its limits (${span}), ` +
            `${j.swings} times in the last ${WINDOW} s. The loop would diverge without the ` +
            "limits: lower the gain."
          : `${mv.label} saturated, likely unstable: it stays at ${fmt(j.now === "high" ? hi : lo)}${unit} ` +
            "while the error grows.");
      } else if (j.now) {
        said.push(`${mv.label} saturated at ${fmt(j.now === "high" ? hi : lo)}${unit}, the ` +
          `actuator's ${j.now === "high" ? "upper" : "lower"} limit (${span}).`);
      }
    }
    const text = said.join(" ");
    if (text === this.last) return;
    this.last = text;
    for (const node of [this.message, this.note]) {
      if (!node) continue;
      node.textContent = text;
      node.hidden = !text;
      node.classList.toggle("unstable", unstable);
    }
  }
}

function start() {
  const app = window.VCL?.app;
  if (!app) {
    setTimeout(start, 100);
    return;
  }
  app.saturation = new Saturation(app, document.getElementById("saturation-message"),
    document.getElementById("saturation-note"));
}

start();
