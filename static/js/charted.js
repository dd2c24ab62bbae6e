// The Simulation tab's "Charted variables": which of a plant's numbered variables the live chart
// draws (a swarm's x1_12, v2_12: robot 12). Every variable stays recorded and exported; only the
// chart is thinned. A 100-robot swarm charted all 500 of its numbered traces, and the chart's
// redraws, not the arena, held the page below 20 frames a second (vcl/bench_swarm.py).
//
// Listens for "vcl:state" (after main.js has configured the chart) and sets the chart's
// `uncharted` set of column names.

import { el, variables } from "./util.js";

const NUMBERED = /^(.+)_(\d+)$/;
/** With more numbers than this, a plant starts with the first `FIRST` charted. */
const MANY = 10;
const FIRST = 3;

/**
 * The numbers of ``text`` ("1-3, 7"), each in 1..max; null for all (empty text). Throws an
 * Error whose message says what is wrong, in plain words.
 */
export function parseNumbers(text, max) {
  const s = text.trim();
  if (s === "") return null;
  const out = new Set();
  for (const part of s.split(/[,\s]+/).filter(Boolean)) {
    const m = /^(\d+)(?:\s*[-–]\s*(\d+))?$/.exec(part);
    if (!m) throw new Error(`"${part}" is not a number or a range like 2-5`);
    const a = Number(m[1]);
    const b = m[2] === undefined ? a : Number(m[2]);
    if (a < 1 || b > max || a > b) throw new Error(`${part}: the numbers run from 1 to ${max}`);
    for (let k = a; k <= b; k++) out.add(k);
  }
  return out;
}

/** The families of numbered variables (prefix -> {label, numbers}) and the largest number. */
export function families(plant) {
  const fam = new Map();
  let max = 0;
  for (const v of Object.values(variables(plant))) {
    const m = NUMBERED.exec(v.name);
    if (!m) continue;
    const k = Number(m[2]);
    max = Math.max(max, k);
    if (!fam.has(m[1])) fam.set(m[1], { label: `${m[1]}_i`, columns: [] });
    fam.get(m[1]).columns.push([v.name, k]);
  }
  return { fam, max };
}

class ChartedVariables {
  constructor(anchor) {
    this.key = null;
    this.numbers = null; // Set of numbers charted, null: all
    this.off = new Set(); // families not charted
    this.box = el("input", { id: "charted-numbers", type: "text", inputmode: "numeric", autocomplete: "off", size: 12,
      "aria-describedby": "charted-hint charted-error" });
    this.box.addEventListener("change", () => this.edit());
    this.error = el("span", { id: "charted-error", class: "field-error", role: "alert" });
    this.hint = el("span", { id: "charted-hint", class: "hint inline-hint" });
    this.familyRow = el("span", { class: "charted-families", role: "group", "aria-label": "Families charted" });
    this.root = el("fieldset", { class: "charted", id: "charted", hidden: true },
      el("legend", { text: "Charted variables (every one stays recorded)" }),
      el("span", { class: "field inline" }, el("label", { for: "charted-numbers", text: "Numbers charted" }), this.box),
      this.hint, this.error, this.familyRow);
    anchor.after(this.root);
  }

  /** A new plant or size: the families, and the default choice when it is new. */
  configure(chart) {
    const plant = chart.plant;
    const { fam, max } = families(plant);
    const key = JSON.stringify([plant?.name, max, [...fam.keys()]]);
    if (key === this.key) return;
    this.key = key;
    this.fam = fam;
    this.max = max;
    this.root.hidden = fam.size === 0;
    this.off = new Set();
    this.numbers = max > MANY ? parseNumbers(`1-${FIRST}`, max) : null;
    this.box.value = this.numbers ? `1-${FIRST}` : "";
    this.box.removeAttribute("aria-invalid");
    this.error.textContent = "";
    this.hint.textContent = `of 1 to ${max}, e.g. 1-3, 7; empty: all`;
    this.familyRow.replaceChildren(...[...fam.entries()].map(([prefix, f]) => {
      const id = `charted-family-${prefix}`;
      const box = el("input", { id, type: "checkbox", checked: true });
      box.addEventListener("change", () => {
        if (box.checked) this.off.delete(prefix);
        else this.off.add(prefix);
        this.apply(chart);
      });
      return el("span", { class: "field inline" }, box, el("label", { for: id, text: f.label }));
    }));
    this.chart = chart;
    this.apply(chart);
  }

  edit() {
    try {
      this.numbers = parseNumbers(this.box.value, this.max);
    } catch (err) {
      this.box.setAttribute("aria-invalid", "true");
      this.error.textContent = `Numbers charted: ${err.message}`;
      return;
    }
    this.box.removeAttribute("aria-invalid");
    this.error.textContent = "";
    this.apply(this.chart);
  }

  apply(chart) {
    const out = new Set();
    for (const [prefix, f] of this.fam ?? []) {
      for (const [col, k] of f.columns) {
        if (this.off.has(prefix) || (this.numbers && !this.numbers.has(k))) out.add(col);
      }
    }
    chart.uncharted = out;
    chart.dirty = true;
  }
}

// Styles of this module's own elements (the page's stylesheet knows nothing of them).
const CSS = `
.charted { display: flex; flex-wrap: wrap; gap: 4px 12px; align-items: center; }
.charted .field-error { color: var(--danger, #a00); flex-basis: 100%; }
.charted .field-error:empty { display: none; }
.charted-families { display: inline-flex; flex-wrap: wrap; gap: 4px 10px; }
`;

function start() {
  const anchor = document.getElementById("y-limits");
  if (!anchor) return;
  document.head.append(el("style", { text: CSS }));
  const control = new ChartedVariables(anchor);
  document.addEventListener("vcl:state", () => {
    // main.js configures the chart for this state in its own listener: read it afterwards.
    setTimeout(() => {
      const chart = window.VCL?.app?.chart;
      if (chart?.plant) control.configure(chart);
    }, 0);
  });
}

if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", start);
else start();
