// The page's entry point: connects to this tab's session and wires the panels together.
// Inbound messages arrive as DOM events "vcl:<type>" (see connection.js); other scripts
// (analysis.js, a plant's animation) listen to the same events and send with window.VCL.send.

import { connect, on } from "./connection.js";
import { Controls } from "./controls.js";
import { Chart } from "./chart.js";
import { Animation } from "./animation.js";
import { SimulationTab } from "./simulation.js";
import { Status } from "./status.js";
import { initTabs } from "./tabs.js";
import { showDocs } from "./docs.js";
import { initDock } from "./dock.js";
import { byName, loopColumns } from "./util.js";
import { applyLab, lockSetpointHandles, showCheckSpecs, showChecks } from "./lab.js";
import { initLecture } from "./lecture.js";
import { initPresentation } from "./present.js";
import { PredictionOverlay } from "./prediction.js";
import { setTimeUnit } from "./units.js";

const status = new Status();
const link = connect({ onStatus: (s) => status.connection(s), onReplaced: showReplaced });

/** Another tab has this session: say so, and offer to take it back on demand. */
function showReplaced(message) {
  const text = message.charAt(0).toUpperCase() + message.slice(1);
  document.getElementById("replaced-text").textContent =
    `${text.replace(/\.?$/, ".")} Nothing was lost: the simulation goes on there.`;
  document.getElementById("replaced-banner").hidden = false;
  document.body.dataset.replaced = "true";
  document.querySelector("main").inert = true; // its controls would act on a session not ours
}

document.getElementById("takeover-button").addEventListener("click", () => {
  document.getElementById("replaced-banner").hidden = true;
  delete document.body.dataset.replaced;
  document.querySelector("main").inert = false;
  link.takeOver();
});

const app = {
  catalog: null,
  state: null,
  epoch: null,
  send: link.send,
  session: link.session,
  status,
  setSetpoint(pv, value) {
    link.send({ type: "set_setpoint", pv, value });
  },
};
window.VCL = Object.assign(window.VCL ?? {}, { send: link.send, app });

app.chart = new Chart(document.getElementById("chart"));
app.animation = new Animation(document.getElementById("animation-root"), (pv, v) => app.setSetpoint(pv, v),
  (target, values) => app.send({ type: "set_params", target, values }));
app.controls = new Controls(app);
app.sim = new SimulationTab(app);
app.prediction = new PredictionOverlay(app);
initLecture(app);
initPresentation(app);
const shownDocs = {};
initDock();
initTabs(document.querySelector('[role="tablist"]'), (id) => {
  if (id === "simulation") app.chart.dirty = true; // plotly cannot size a hidden chart
});

/**
 * The catalog with the present plant and controller as built: their variables, parameters and
 * pairings come from the state (plant_info, controller_info), since they may follow structural
 * parameters (a cascade's number of tanks, an LQR's weight per CV); the catalog keeps what
 * never changes (documentation, animation).
 */
function builtCatalog(catalog, state) {
  const merge = (list, name, info) => list.map((m) => (m.name === name && info ? { ...m, ...info } : m));
  // A controller's time parameters (unit "s": Ti, Td, a sample time) are in the plant's unit
  // of time, which is the engine's (minutes for the CSTR).
  const unit = state.plant_info?.time_unit ?? "s";
  const inTime = (c) => (unit === "s" ? c : { ...c, parameters: (c.parameters ?? []).map((p) => (p.unit === "s" ? { ...p, unit } : p)) });
  return {
    ...catalog,
    plants: merge(catalog.plants, state.plant, state.plant_info),
    controllers: merge(catalog.controllers, state.controller, state.controller_info).map(inTime),
  };
}

function applyState(state) {
  const prev = app.state;
  app.state = state;
  if (!app.catalog) return;
  const catalog = builtCatalog(app.catalog, state);
  const plant = byName(catalog.plants)[state.plant];
  if (setTimeUnit(state.plant_info?.time_unit ?? plant?.time_unit)) {
    app.chart.dirty = true;
    status.time(state.t ?? 0);
  }
  if (app.epoch !== null && state.epoch !== undefined && state.epoch !== app.epoch) {
    app.chart.reset();
    app.animation.resetValues();
  }
  if (state.epoch !== undefined) app.epoch = state.epoch;
  document.getElementById("plant-title").textContent =
    `${state.plant_title ?? plant?.title ?? state.plant} · ${state.controller_title ?? state.controller}`;
  app.controls.render(catalog, state);
  app.sim.render(catalog, state);
  app.sim.setRun(state.running, state.t);
  if (plant) {
    app.animation.setPlant(plant);
    app.chart.configure(plant, state);
  }
  app.animation.setState(state);
  app.prediction.update(state);
  lockSetpointHandles(state);
  const closed = state.mode === "auto";
  status.loop(closed);
  status.running(!!state.running);
  status.time(state.t ?? 0);
  document.body.dataset.mode = state.mode;
  document.body.dataset.running = String(!!state.running);
  showDocs(catalog, state, shownDocs);
  status.preparing(state.preparing);
  const speed = document.getElementById("speed-select");
  if (state.speed !== undefined && document.activeElement !== speed) {
    const v = String(state.speed);
    if ([...speed.options].some((o) => o.value === v)) speed.value = v;
  }
  if (prev && prev.action && !state.action) document.getElementById("action-progress").value = 1;
  // A stopped run's message stays beside Run and the parameters until Run or Clear (or a new
  // plant) removes its cause: the state says so with stopped_reason.
  if (!state.stopped_reason || (prev && prev.epoch !== state.epoch)) showStopped(null);
  else if (document.getElementById("run-message").hidden) showStopped(`the run was stopped (${state.stopped_reason})`);
}

/** Show (text) or remove (null) why the run stopped, next to Run/Stop and the parameters. */
function showStopped(text) {
  for (const id of ["run-message", "interaction-message"]) {
    const p = document.getElementById(id);
    p.textContent = text ? `Stopped: ${text}` : "";
    p.hidden = !text;
  }
  if (text) status.error(`Stopped: ${text}`, "stopped", true);
  else status.clear("stopped");
}

on("welcome", (msg) => {
  applyLab(app, msg.lab);
  showCheckSpecs(msg.lab);
  app.catalog = msg.catalog;
  app.epoch = null;
  app.chart.reset([]);
  for (const p of msg.catalog?.problems ?? []) console.warn("module skipped:", p.origin, p.message);
  applyState(msg.state);
  if (msg.resumed) status.notice("Resumed your session with its history");
});

on("state", (msg) => applyState(msg));

on("frame", (msg) => {
  if (msg.epoch !== undefined && app.epoch !== null && msg.epoch !== app.epoch) return; // before Clear
  app.chart.append(msg.columns, msg.rows);
  app.prediction.frame(msg);
  const last = msg.rows[msg.rows.length - 1];
  if (last) {
    const values = Object.fromEntries(msg.columns.map((c, j) => [c, last[j]]));
    app.animation.setValues(values);
    for (const l of loopColumns(app.state?.pairing)) app.controls.showSetpoint(l.pv, values[l.r]);
  }
  app.sim.setRun(msg.running, msg.t);
  status.running(!!msg.running);
  document.body.dataset.running = String(!!msg.running);
  status.time(msg.t);
});

on("history", (msg) => {
  if (msg.reason === "request") app.sim.onHistory(msg);
  else {
    // resume: the whole recorded run comes back into the live chart
    app.chart.reset(msg.columns);
    app.chart.append(msg.columns, msg.rows);
    const last = msg.rows?.[msg.rows.length - 1];
    if (last) app.animation.setValues(Object.fromEntries(msg.columns.map((c, j) => [c, last[j]])));
  }
});

on("error", (msg) => {
  const where = msg.field ? `${msg.field}: ` : "";
  // The control the error concerns (if any) clears the status line once its value is accepted.
  const source = app.controls.showServerError(msg) ?? app.sim.showServerError(msg);
  status.error(`${where}${msg.message}`, source);
});

on("notice", (msg) => status.notice(msg.message));

on("checks", (msg) => {
  if (msg.epoch === app.epoch || app.epoch === null) showChecks(msg);
});

on("stopped", (msg) => {
  app.sim.setRun(false, msg.t);
  status.running(false);
  showStopped(msg.message || `the run was stopped (${msg.reason})`);
});

on("action_progress", (msg) => {
  document.getElementById("action-status").hidden = false;
  document.getElementById("action-progress").value = Math.max(0, Math.min(1, msg.fraction ?? 0));
  document.getElementById("action-text").textContent = `${msg.name}: ${msg.text || Math.round(100 * (msg.fraction ?? 0)) + " %"}`;
});

on("action_result", (msg) => {
  document.getElementById("action-status").hidden = false;
  document.getElementById("action-progress").value = 1;
  const parts = [msg.message || `${msg.name} finished`];
  if (msg.note) parts.push(msg.note);
  else if (msg.applied) parts.push("Applied to the running controller");
  // The module's message is a sentence of its own (its case kept: θ is not Θ): one full stop
  // between the parts, not ".;".
  document.getElementById("action-text").textContent =
    parts.map((p) => p.trim().replace(/[.;]+$/, "")).join(". ") + ".";
});
