// The page's lab (the welcome's `lab`, `vcl.labs.Lab.summary`): what it leaves out of the page.
// Hidden tabs are already absent from the page the server rendered; panels, chart traces and
// analysis graphs are hidden here. What the lab locks comes with every state (state.locks) and
// is shown by controls.js and simulation.js.

import { el } from "./util.js";

/** The element(s) of each panel a lab may hide (vcl/labs/model.py PANELS). */
const PANELS = {
  animation: ["animation-panel"],
  plant_params: ["plant-params"],
  controller_params: ["controller-params", "controller-actions"],
  generator: ["generator"],
  export: ["export-csv", "export-ascii"],
};

export function applyLab(app, lab) {
  app.lab = lab;
  const hide = lab?.hide ?? {};
  for (const id of ["info", "plant", "controller", "analysis"]) {
    if (!(hide.tabs ?? []).includes(id)) continue;
    document.getElementById(`tab-${id}`)?.remove(); // in case the page came from an older lab
    document.getElementById(`panel-${id}`)?.remove();
  }
  for (const [name, ids] of Object.entries(PANELS)) {
    for (const id of ids) {
      const node = document.getElementById(id);
      if (node) node.hidden = (hide.panels ?? []).includes(name);
    }
  }
  app.chart.hidden = new Set(hide.plots ?? []);
  app.chart.dirty = true;
  let style = document.getElementById("lab-style");
  if (!style) {
    style = el("style", { id: "lab-style" });
    document.head.append(style);
  }
  // The Analysis tab's graphs are made when its first result arrives: hidden by a rule.
  style.textContent = (hide.analysis ?? []).map((g) => `#analysis-${g} { display: none; }`).join("\n");
}

/** A set-point handle of the animation is off when the lab fixes that set point. */
export function lockSetpointHandles(state) {
  const first = state.pairing?.[0]?.[1];
  for (const handle of document.querySelectorAll(".setpoint-handle")) {
    const pv = handle.dataset.pv || first;
    const locked = !!state.locks?.signals?.includes(`setpoint:${pv}`);
    if (locked) handle.setAttribute("aria-disabled", "true");
    else handle.removeAttribute("aria-disabled");
  }
}

const MARK = { met: "✓", "not met": "✗", pending: "…" };

function number(v, unit) {
  if (v === null || v === undefined) return "";
  return `${Number(v.toPrecision(3))}${unit && unit !== "%" ? " " + unit : unit}`;
}

/** The lab's checks before the first verdict arrives: every one pending. */
export function showCheckSpecs(lab) {
  const specs = lab?.checks ?? [];
  document.getElementById("lab-checks").hidden = !specs.length;
  if (!specs.length) return;
  showChecks({ results: specs.map((s) => ({ label: s.label || s.metric.replace("_", " "), status: "pending", text: "waits for the run", margin: null, unit: "" })) });
}

/** A "checks" message: each check with its verdict and by how much (docs/protocol.md). */
export function showChecks(msg) {
  const list = document.getElementById("check-list");
  const results = msg.results ?? [];
  list.replaceChildren(...results.map((r) => {
    const by = r.margin === null || r.margin === undefined || r.metric === "mv_limit" ? ""
      : r.margin >= 0 ? ` (${number(r.margin, r.unit)} to spare)` : ` (off by ${number(-r.margin, r.unit)})`;
    return el("li", { class: "check", dataset: { status: r.status, metric: r.metric ?? "" } },
      el("span", { class: "check-mark", "aria-hidden": "true", text: MARK[r.status] ?? "" }),
      el("span", { class: "check-label", text: `${r.label}: ` }),
      el("span", { class: "check-status", text: r.status }),
      el("span", { class: "check-text", text: ` · ${r.text}${r.status === "pending" ? "" : by}` }));
  }));
  const met = results.filter((r) => r.status === "met").length;
  const summary = `${met} of ${results.length} checks met`;
  const out = document.getElementById("checks-summary");
  if (out.textContent !== summary) out.textContent = summary; // announced only when it changes
}
