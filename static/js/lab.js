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
