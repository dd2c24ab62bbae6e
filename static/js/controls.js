// The Interaction panel: forms generated from the modules' declarations (label, unit, range,
// kind), so any plant or controller gets its controls without page edits. Every change is sent
// at once; the state message that follows is the truth the controls show.

import { byName, el, fmt, loopColumns, throttle, variables } from "./util.js";
import { guardErase } from "./confirm.js";

const LOG_STEPS = 1000;

function sliderSensible(p) {
  if (p.kind === "bool") return false;
  if (p.log) return p.min > 0 && p.max / p.min <= 1e8;
  return Number.isFinite(p.max - p.min) && p.max - p.min <= 1e3;
}

function toSlider(p, v) {
  if (!p.log) return v;
  return (LOG_STEPS * Math.log(v / p.min)) / Math.log(p.max / p.min);
}

function fromSlider(p, s) {
  if (!p.log) return Number(s);
  const v = p.min * Math.exp((Number(s) / LOG_STEPS) * Math.log(p.max / p.min));
  return Number(v.toPrecision(4));
}

/** Why the text of `input` is not a value for parameter `p` (null when it is a finite number). */
function numberProblem(input, p) {
  const text = input.value;
  const range = `[${fmt(p.min, 6)}, ${fmt(p.max, 6)}]${p.unit ? " " + p.unit : ""}`;
  // A number box reads text it cannot parse, or a number beyond double precision ("1e400"),
  // as "" with validity.badInput set.
  if (input.validity?.badInput) return `not a finite number (out of range ${range})`;
  if (text.trim() === "") return `enter a number in ${range}`;
  const v = Number(text);
  if (Number.isNaN(v)) return `"${text.trim()}" is not a number; enter a value in ${range}`;
  if (!Number.isFinite(v)) return `${text.trim()} is not a finite number (out of range ${range})`;
  return null;
}

/**
 * Human words for what the lab holds (state.locks, `vcl.labs.Rules.describe`): "Manual only",
 * "plant fopdt only", "3 parameters locked". The server refuses exactly these.
 */
export function lockSummary(locks, state = null) {
  if (!locks) return [];
  const words = [];
  if (locks.mode) words.push(`${locks.mode === "auto" ? "Auto" : "Manual"} only`);
  if (locks.plant) words.push(`plant ${locks.plant} only`);
  if (locks.controller) words.push(`controller ${locks.controller} only`);
  if (locks.tracking !== undefined) words.push(`set point tracking ${locks.tracking ? "on" : "off"}`);
  if (locks.pairing) words.push("pairing fixed");
  if (locks.speed !== undefined) words.push(`speed ${locks.speed}× fixed`);
  if (locks.signals?.length) words.push(`${locks.signals.map((t) => t.replace(":", " ")).join(", ")} fixed`);
  for (const target of ["plant", "controller"]) {
    const held = Object.entries(locks.params ?? {}).filter(([k]) => k.startsWith(`${target}.`));
    const names = (rule) => held.filter(([, r]) => rule(r)).map(([k]) => k.slice(target.length + 1));
    const locked = names((r) => r.locked);
    const bounded = names((r) => !r.locked);
    const all = Object.keys(state?.[`${target}_params`] ?? {});
    if (locked.length && locked.length === all.length) words.push(`${target} parameters fixed`);
    else if (locked.length) words.push(`${target} ${locked.join(", ")} fixed`);
    if (bounded.length) words.push(`${target} ${bounded.join(", ")} within narrower ranges`);
  }
  return words;
}

/** Is parameter `p` shown for the current `values` (its shown_when conditions all hold)? */
export function isShown(p, values) {
  const cond = p.shown_when ?? {};
  return Object.entries(cond).every(([name, allowed]) => {
    const v = values?.[name];
    return v === undefined || allowed.some((a) => Math.abs(a - v) < 1e-9);
  });
}

/** The note of a lab's lock on `key` (mode, plant, controller, pairing), or null when free. */
export function lockNote(locks, key) {
  const v = locks?.[key];
  if (!v) return null;
  if (key === "mode") return `Locked in ${v === "auto" ? "Auto" : "Manual"} by the instructor`;
  return typeof v === "string" ? `Locked by the instructor (${v} only)` : "Locked by the instructor";
}

/** The note of the lab's hold on parameter `key` ("plant.K"): locked, or its narrower range. */
export function paramNote(locks, key, unit = "") {
  const rule = locks?.params?.[key];
  if (!rule) return { locked: false, note: null };
  if (rule.locked) return { locked: true, note: "Locked by the instructor" };
  return { locked: false, note: `In this lab: ${fmt(rule.min, 6)} … ${fmt(rule.max, 6)}${unit ? " " + unit : ""}` };
}

export class Controls {
  /** @param {{send: Function, store: object}} app */
  constructor(app) {
    this.app = app;
    this.form = document.getElementById("interaction-form");
    // Enter in a number box commits that value; the form itself never submits (the page's
    // Content-Security-Policy forbids the inline onsubmit this replaces).
    this.form?.addEventListener("submit", (ev) => ev.preventDefault());
    this.built = { plant: null, controller: null, pairingKey: null };
    this.fields = {}; // "plant.J" -> {input, slider, error, param}
    this.lastParam = null;
    this.refused = {}; // action key (plant, controller, parameters, name) -> why it cannot run
    this.actionKey = () => "";
    document.getElementById("mode-manual").addEventListener("click", () => this.setMode("manual"));
    document.getElementById("mode-auto").addEventListener("click", () => this.setMode("auto"));
    document.getElementById("controller-select").addEventListener("change", (ev) => {
      app.send({ type: "set_controller", name: ev.target.value });
    });
    document.getElementById("plant-select").addEventListener("change", async (ev) => {
      const sel = ev.target;
      const name = sel.value;
      const title = sel.selectedOptions[0]?.textContent ?? name;
      const ok = await guardErase(app, {
        title: "Swap the plant?",
        text: `A new plant starts a new record: the run recorded so far (${app.state?.plant_title ?? "this plant"}) is erased. Export it first to keep it.`,
        verb: "Swap",
        done: `The plant is now ${title}: a new record started`,
        erase: () => app.send({ type: "set_plant", name }),
      });
      if (!ok && app.state) sel.value = app.state.plant; // cancelled: the menu shows the plant in force
    });
  }

  setMode(mode) {
    this.app.send({ type: "set_mode", mode });
  }

  // ---------------------------------------------------------------- building
  /** Rebuild what depends on the plant, controller or pairing; then show the state's values. */
  render(catalog, state) {
    const plants = byName(catalog.plants);
    const controllers = byName(catalog.controllers);
    const plant = plants[state.plant];
    const ctrl = controllers[state.controller];
    this.fillSelect("plant-select", plants, state.plant);
    document.getElementById("plant-select-field").hidden = Object.keys(plants).length < 2;
    this.fillSelect("controller-select", controllers, state.controller);
    // A module is rebuilt when its name or its declarations change (a structural parameter
    // may change its variables or parameters), not only when another one is chosen.
    const plantKey = plant && JSON.stringify([state.plant, plant.parameters.map((p) => p.name),
      (plant.inputs ?? []).map((v) => v.name), (plant.outputs ?? []).map((v) => v.name)]);
    // ... and when a unit changes (a time parameter follows the plant's unit of time).
    const ctrlKey = ctrl && JSON.stringify([state.controller, ctrl.parameters.map((p) => [p.name, p.unit])]);
    if ((plant && this.built.plant !== state.plant) || (ctrl && this.built.controller !== state.controller)) {
      this.resetAction(); // a tuning result or failure of another plant or controller is stale
    }
    if (plant && this.built.plantKey !== plantKey) {
      this.buildParams("plant", plant.parameters, document.getElementById("plant-params"));
      this.built.plant = state.plant;
      this.built.plantKey = plantKey;
      this.built.pairingKey = null;
    }
    if (ctrl && this.built.ctrlKey !== ctrlKey) {
      this.buildParams("controller", ctrl.parameters, document.getElementById("controller-params"));
      this.buildActions(ctrl.actions ?? []);
      this.built.controller = state.controller;
      this.built.ctrlKey = ctrlKey;
    }
    const key = JSON.stringify([state.pairing, plantKey]);
    if (plant && this.built.pairingKey !== key) {
      this.buildLoops(plant, state.pairing ?? []);
      this.built.pairingKey = key;
    }
    this.update(state);
  }

  fillSelect(id, modules, current) {
    const sel = document.getElementById(id);
    const names = Object.keys(modules);
    if (sel.dataset.names !== names.join(",")) {
      sel.replaceChildren(...names.map((n) => el("option", { value: n, text: modules[n].title || n })));
      sel.dataset.names = names.join(",");
    }
    sel.value = current;
  }

  buildParams(target, params, root) {
    for (const k of Object.keys(this.fields)) if (k.startsWith(target + ".")) delete this.fields[k];
    // Parameters declared as cells (`Parameter.cell`: table, row, column) are tables after
    // the fields of their own, in the order their first cell is declared.
    const tables = new Map();
    for (const p of params) {
      if (!p.cell) continue;
      if (!tables.has(p.cell[0])) tables.set(p.cell[0], []);
      tables.get(p.cell[0]).push(p);
    }
    root.replaceChildren(...params.filter((p) => !p.cell).map((p) => this.paramField(target, p)),
      ...[...tables].map(([title, cells], k) => this.paramTable(target, title, cells, k)));
  }

  /**
   * One table of parameters (`Parameter.cell`: table, row, column; the row is a variable, the
   * column a kind of parameter). The shorter of the two runs across, so that the MPC's five
   * kinds per CV on a two-CV reactor are five rows of two boxes, which fit the panel. A cell's
   * number box is named by its kind's header, then its variable's ("Q" "c": the label "Q c",
   * which the contract checker holds the declaration to), so it is named as the table shows
   * it; a variable's unit is shown beside its name, outside the name.
   */
  paramTable(target, title, cells, k) {
    const id = `ptab-${target}-${k}`;
    const vars = [...new Set(cells.map((p) => p.cell[1]))];
    const kinds = [...new Set(cells.map((p) => p.cell[2]))];
    const at = new Map(cells.map((p) => [`${p.cell[1]}\u0000${p.cell[2]}`, p]));
    const unitOf = (v) => cells.find((p) => p.cell[1] === v && p.unit)?.unit ?? "";
    const kindTitle = (c) => cells.find((p) => p.cell[2] === c)?.description ?? "";
    const varId = (i) => `${id}-v${i}`;
    const kindId = (j) => `${id}-k${j}`;
    const varHeader = (v, i, scope) => el("th", { scope },
      el("span", { id: varId(i), text: v }), unitOf(v) ? el("span", { class: "unit", text: ` ${unitOf(v)}` }) : null);
    const kindHeader = (c, j, scope) => el("th", { scope, title: kindTitle(c) },
      el("span", { id: kindId(j), text: c }));
    const box = (i, j) => {
      const p = at.get(`${vars[i]}\u0000${kinds[j]}`);
      return p ? this.paramCell(target, p, `${kindId(j)} ${varId(i)}`) : el("td", {});
    };
    let head;
    let body;
    if (kinds.length > vars.length) { // a row per kind, a column per variable
      head = el("tr", {}, el("td", {}), ...vars.map((v, i) => varHeader(v, i, "col")));
      body = kinds.map((c, j) => el("tr", {}, kindHeader(c, j, "row"), ...vars.map((_, i) => box(i, j))));
    } else { // a row per variable, a column per kind
      head = el("tr", {}, el("td", {}), ...kinds.map((c, j) => kindHeader(c, j, "col")));
      body = vars.map((v, i) => el("tr", {}, varHeader(v, i, "row"), ...kinds.map((_, j) => box(i, j))));
    }
    return el("div", { class: "param-table-wrap", role: "group", "aria-labelledby": `${id}-caption` },
      el("table", { class: "param-grid", id },
        el("caption", { id: `${id}-caption`, text: title }),
        el("thead", {}, head), el("tbody", {}, ...body)));
  }

  /** A table cell's number box; its errors and locks behave as a field's. */
  paramCell(target, p, labelledby) {
    const id = `p-${target}-${p.name}`;
    const error = el("p", { class: "field-error", id: id + "-error", "aria-live": "polite" });
    const range = `${fmt(p.min)} … ${fmt(p.max)}${p.unit ? " " + p.unit : ""}`;
    const entry = { param: p, target, error, key: `${target}.${p.name}`, cell: true };
    const input = this.numberInput(target, p, entry, {
      id, title: `${p.description || p.label} (${range})${p.live ? "" : "; rebuilds the module"}`,
      "aria-labelledby": labelledby, "aria-describedby": error.id,
    });
    entry.input = input;
    entry.field = el("td", { class: "cell", dataset: { param: p.name } }, input, error);
    this.fields[entry.key] = entry;
    return entry.field;
  }

  /**
   * The number box of parameter `p` (a field or a table cell): a value outside its range is
   * refused in words, in the entry's own error line and the status; a good one is sent.
   * `attrs`: its id, hover title and accessible naming.
   */
  numberInput(target, p, entry, attrs) {
    return el("input", {
      type: "number", step: p.kind === "int" ? 1 : "any", min: p.min, max: p.max,
      inputmode: "decimal", ...attrs,
      onchange: (ev) => {
        const problem = numberProblem(ev.target, p);
        if (problem) {
          this.showError(entry, `${p.label}: ${problem}`);
          this.app.status.error(`${target}.${p.name}: ${problem}`, `${target}.${p.name}`);
          return;
        }
        this.sendParam(target, p, Number(ev.target.value));
      },
    });
  }

  paramField(target, p) {
    const id = `p-${target}-${p.name}`;
    const label = el("label", { for: id, id: id + "-label", text: p.label });
    const error = el("p", { class: "field-error", id: id + "-error", "aria-live": "polite" });
    const range = `${fmt(p.min)} … ${fmt(p.max)}${p.unit ? " " + p.unit : ""}`;
    const title = `${p.description || p.label} (${range})${p.live ? "" : "; rebuilds the module"}`;
    const entry = { param: p, target, error, key: `${target}.${p.name}` };
    // What the symbol is, in words, beside it (not only in a hover title): "J" + "rotor inertia".
    const desc = p.description && p.kind !== "bool"
      ? el("span", { class: "param-desc", id: id + "-desc", text: p.description }) : null;
    const described = [desc?.id, error.id].filter(Boolean).join(" ");
    let field;
    if (p.kind === "int" && p.choices?.length && p.choices.length === p.max - p.min + 1) {
      // A named choice (PI²'s scheme): option k is the value min + k.
      const input = el("select", {
        id, title, "aria-describedby": described,
        onchange: (ev) => this.sendParam(target, p, Number(ev.target.value)),
      }, ...p.choices.map((name, k) => el("option", { value: String(p.min + k), text: name })));
      entry.input = input;
      entry.choice = true;
      field = el("div", { class: "field param choice", dataset: { param: p.name } }, label, input, desc, error);
    } else if (p.kind === "bool") {
      const input = el("input", {
        type: "checkbox", role: "switch", id, title, "aria-describedby": error.id,
        onchange: (ev) => this.sendParam(target, p, ev.target.checked ? 1 : 0),
      });
      entry.input = input;
      field = el("div", { class: "field param switch", dataset: { param: p.name } },
        input, label, el("span", { class: "desc", text: p.description }), error);
    } else {
      const input = this.numberInput(target, p, entry, { id, title, "aria-describedby": described });
      entry.input = input;
      const unit = el("span", { class: "unit", text: p.unit || "" });
      const parts = [label, input, unit];
      if (sliderSensible(p)) {
        const sendLive = throttle((v) => this.sendParam(target, p, v), 60);
        const slider = el("input", {
          type: "range", id: id + "-slider", "aria-labelledby": label.id,
          min: p.log ? 0 : p.min, max: p.log ? LOG_STEPS : p.max,
          step: p.log ? 1 : p.kind === "int" ? 1 : (p.max - p.min) / 500,
          title, tabindex: 0,
          oninput: (ev) => {
            const v = fromSlider(p, ev.target.value);
            input.value = fmt(v);
            slider.setAttribute("aria-valuetext", `${fmt(v)} ${p.unit}`.trim());
            sendLive(v);
          },
        });
        entry.slider = slider;
        parts.push(slider);
      }
      if (desc) parts.push(desc);
      field = el("div", { class: "field param" + (entry.slider ? " has-slider" : ""),
        dataset: { param: p.name } }, ...parts, error);
    }
    entry.field = field;
    this.fields[`${target}.${p.name}`] = entry;
    return field;
  }

  buildActions(actions) {
    const root = document.getElementById("controller-actions");
    this.actionLabels = Object.fromEntries(actions.map((a) => [a.name, a.label]));
    root.replaceChildren(...actions.map((a) => el("span", { class: "action-item" },
      el("button", {
        type: "button", class: "action", title: a.description || a.label, dataset: { action: a.name },
        text: a.label, "aria-describedby": `action-reason-${a.name}`,
        onclick: () => {
          document.getElementById("action-status").hidden = false;
          document.getElementById("action-progress").hidden = false;
          document.getElementById("action-progress").value = 0;
          const text = document.getElementById("action-text");
          delete text.dataset.kind;
          text.textContent = `${a.label}: started…`;
          this.pendingAction = a.name;
          this.app.send({ type: "action", name: a.name });
        },
      }),
      el("p", { class: "action-reason", id: `action-reason-${a.name}`, hidden: true }))));
  }

  /** Forget the last action's result (a new plant or controller). */
  resetAction() {
    document.getElementById("action-status").hidden = true;
    document.getElementById("action-text").textContent = "";
    delete document.getElementById("action-text").dataset.kind;
  }

  /** An action was refused or failed: say why in its own panel; it stays off while that holds. */
  showActionError(msg) {
    const text = String(msg.message ?? "");
    const name = Object.keys(this.actionLabels ?? {}).find((n) => text.startsWith(`${n}:`)) ?? this.pendingAction;
    const label = this.actionLabels?.[name] ?? name ?? "Action";
    const why = text.startsWith(`${name}:`) ? text.slice(name.length + 1).trim() : text;
    document.getElementById("action-status").hidden = false;
    document.getElementById("action-progress").hidden = true; // not a full bar: nothing was done
    const out = document.getElementById("action-text");
    out.dataset.kind = "error";
    out.textContent = `${label} could not run: ${why}`;
    // A failure of the action itself (not "still running" or a lock) holds for these settings.
    if (msg.field === "action" && name) this.refused[this.actionKey(name)] = why;
    if (this.state) this.update(this.state);
  }

  buildLoops(plant, pairing) {
    const root = document.getElementById("loops");
    const vars = variables(plant);
    const multi = (plant.inputs ?? []).length > 1;
    const loops = loopColumns(pairing);
    const rows = [];
    for (const mv of plant.inputs ?? []) {
      const loop = loops.find((l) => l.mv === mv.name);
      const allowed = plant.pairings?.[mv.name] ?? [];
      const pvId = `pv-${mv.name}`;
      const biasId = `bias-${mv.name}`;
      const pvLabel = multi ? `PV for ${mv.label}` : "PV";
      const biasLabel = multi ? `Bias ${mv.label}` : "Bias";
      const pvSelect = el("select", {
        id: pvId, dataset: { mv: mv.name },
        onchange: () => this.sendPairing(plant),
      }, ...allowed.map((pv) => {
        // "ω (omega)" says which variable; "y (y)" says nothing twice.
        const label = vars[pv]?.label ?? pv;
        return el("option", { value: pv, text: label === pv ? label : `${label} (${pv})` });
      }));
      const biasHint = el("span", { class: "hint bias-hint", id: `${biasId}-hint`, dataset: { mv: mv.name } });
      const bias = this.numberBox(biasId, biasLabel,
        { dataset: { mv: mv.name }, "aria-describedby": biasHint.id },
        (v) => this.app.send({ type: "set_bias", mv: mv.name, value: v }));
      const children = [
        el("div", { class: "field" },
          el("label", { for: pvId, text: pvLabel }), pvSelect,
          el("span", { class: "unit", text: "" })),
        el("div", { class: "field" },
          el("label", { for: biasId, text: biasLabel, class: "bias-label", style: `--mv-colour:${mv.color}` }), bias,
          el("span", { class: "unit", text: mv.unit }), biasHint),
      ];
      if (loop) {
        const pv = vars[loop.pv];
        const spId = `sp-${loop.pv}`;
        const spLabel = multi ? `Set point ${pv?.label ?? loop.pv}` : "Set point";
        children.push(el("div", { class: "field setpoint-field" },
          el("label", { for: spId, text: spLabel }),
          this.numberBox(spId, spLabel, { dataset: { pv: loop.pv }, "aria-describedby": `${spId}-note` },
            (v) => this.app.setSetpoint(loop.pv, v)),
          el("span", { class: "unit", text: pv?.unit ?? "" }),
          el("span", { class: "hint setpoint-note", id: `${spId}-note` })));
      }
      rows.push(el("fieldset", { class: "loop", style: `--mv:${mv.color}` },
        el("legend", { text: multi ? `Loop ${mv.label}` : "MV to PV pairing" }), ...children));
    }
    root.replaceChildren(...rows);
  }

  // ---------------------------------------------------------------- sending
  /** A number box that sends only finite numbers, and says why when it does not. */
  numberBox(id, label, attrs, send) {
    return el("input", {
      type: "number", id, step: "any", inputmode: "decimal", ...attrs,
      onchange: (ev) => {
        const text = ev.target.value.trim();
        const v = Number(text);
        if (text === "" || !Number.isFinite(v)) {
          this.app.status.error(`${label}: "${text}" is not a finite number`, id);
          return;
        }
        this.app.status.clear(id);
        send(v);
      },
    });
  }

  sendParam(target, p, value) {
    this.lastParam = `${target}.${p.name}`;
    this.clearError(this.fields[this.lastParam]);
    this.app.send({ type: "set_params", target, values: { [p.name]: value } });
  }

  sendPairing(plant) {
    const pairing = (plant.inputs ?? []).map((mv) => [mv.name, document.getElementById(`pv-${mv.name}`).value]);
    this.app.send({ type: "set_pairing", pairing });
  }

  // ---------------------------------------------------------------- showing the state
  update(state) {
    this.state = state;
    this.actionKey = (name) => JSON.stringify([state.plant, state.plant_params, state.controller, state.controller_params, name]);
    const locks = state.locks;
    const active = document.activeElement;
    for (const [key, entry] of Object.entries(this.fields)) {
      const [target, name] = key.split(".");
      const values = target === "plant" ? state.plant_params : state.controller_params;
      const v = values?.[name];
      if (v === undefined) continue;
      if (entry.param.kind === "bool") entry.input.checked = v >= 0.5;
      else if (entry.choice) entry.input.value = String(v);
      else if (entry.input !== active) entry.input.value = fmt(v, 6);
      // The control shows the value in force again (the refused one is gone): so goes its error.
      if (entry.input !== active && entry.field.classList.contains("invalid")) this.clearError(entry);
      // A table keeps its shape: an unused cell is emptied, not taken out.
      if (entry.cell) entry.input.hidden = !isShown(entry.param, values);
      else entry.field.hidden = !isShown(entry.param, values);
      if (entry.slider && entry.slider !== active) {
        entry.slider.value = toSlider(entry.param, v);
        entry.slider.setAttribute("aria-valuetext", `${fmt(v)} ${entry.param.unit}`.trim());
      }
      const hold = paramNote(locks, key, entry.param.unit);
      this.setLocked(entry, hold.locked ? hold.note : null, hold.note);
    }
    const auto = state.mode === "auto";
    const manualBtn = document.getElementById("mode-manual");
    const autoBtn = document.getElementById("mode-auto");
    manualBtn.setAttribute("aria-pressed", String(!auto));
    autoBtn.setAttribute("aria-pressed", String(auto));
    const words = lockSummary(locks, state);
    const lockNotice = document.getElementById("lock-notice");
    lockNotice.hidden = !words.length;
    lockNotice.textContent = words.length ? `Instructor locks: ${words.join(", ")}` : "";
    const modeNote = lockNote(locks, "mode");
    manualBtn.disabled = autoBtn.disabled = !!modeNote;
    const modeLock = document.getElementById("mode-lock");
    modeLock.hidden = !modeNote;
    modeLock.textContent = modeNote ?? "";
    const ctrlNote = lockNote(locks, "controller");
    document.getElementById("controller-select").disabled = !!ctrlNote;
    document.getElementById("plant-select").disabled = !!lockNote(locks, "plant");
    for (const [mv, pv] of state.pairing ?? []) {
      const sel = document.getElementById(`pv-${mv}`);
      if (sel) {
        sel.value = pv;
        sel.disabled = !!lockNote(locks, "pairing");
      }
    }
    for (const hint of document.querySelectorAll(".bias-hint")) {
      // In Manual the bias is the MV; in Auto only the controller's output at zero error.
      hint.textContent = auto ? "in Auto: the controller's output offset (its output at zero error)"
        : "in Manual: the MV itself (plus the generator when it targets the MV)";
    }
    for (const [mv, b] of Object.entries(state.bias ?? {})) {
      const input = document.getElementById(`bias-${mv}`);
      if (input && input !== active) input.value = fmt(b, 6);
    }
    for (const note of document.querySelectorAll(".setpoint-note")) {
      // The set point acts only in Auto: in Manual the loop is open and it waits.
      note.textContent = auto ? "" : "inactive in Manual (open loop): it takes effect in Auto";
      note.closest(".field").classList.toggle("inactive", !auto);
    }
    for (const loop of loopColumns(state.pairing)) {
      const input = document.getElementById(`sp-${loop.pv}`);
      const sig = state.signals?.[`setpoint:${loop.pv}`];
      if (input && input !== active && sig) input.value = fmt(sig.kind === "constant" ? sig.offset : sig.offset, 6);
      if (input) input.disabled = !!locks?.signals?.includes(`setpoint:${loop.pv}`);
    }
    for (const btn of document.querySelectorAll("#controller-actions button")) {
      // One action at a time: the server refuses a second while the first runs. An action that
      // failed for these plant and controller settings stays off, with the reason, until they change.
      // One that cannot apply to this plant (Action.needs) is off from the start, re-asked on
      // every state (a new plant or parameter).
      const declared = (state.controller_info?.actions ?? []).find((a) => a.name === btn.dataset.action);
      const why = declared?.unavailable ?? this.refused[this.actionKey(btn.dataset.action)];
      btn.disabled = !!locks?.actions || !!state.action || !!why;
      const reason = document.getElementById(`action-reason-${btn.dataset.action}`);
      if (reason) {
        reason.hidden = !why;
        reason.textContent = why ? `Not available with these settings: ${why}` : "";
      }
    }
  }

  /** Disable a locked parameter's controls; `title` says why, or gives a bounded one's range. */
  setLocked(entry, note, title = note) {
    entry.input.disabled = !!note;
    if (entry.slider) entry.slider.disabled = !!note;
    entry.field.classList.toggle("locked", !!note);
    entry.field.title = title ?? "";
  }

  /** Show an error from the server next to the control it concerns; true when one was found. */
  showServerError(msg) {
    if (msg.request === "action" || msg.field === "action") {
      this.showActionError(msg);
      return "action";
    }
    const entry = msg.request === "set_params" ? this.fieldOf(msg.field) : null;
    if (!entry) return null;
    this.showError(entry, msg.message);
    return entry.key;
  }

  /**
   * The parameter control an error's field names. The server names a parameter by target and
   * name ("plant.J", "controller.Kc": a plant and a controller may share a name); a message
   * refused before its target was read ("values", "values.J") concerns the parameter last sent.
   */
  fieldOf(field) {
    const f = String(field ?? "");
    if (this.fields[f]) return this.fields[f];
    const last = this.fields[this.lastParam];
    if (!last || !(f === "values" || f.startsWith("values."))) return null;
    return f === "values" || f === `values.${last.param.name}` ? last : null;
  }

  showError(entry, text) {
    if (!entry) return;
    entry.error.textContent = text;
    entry.field.classList.add("invalid");
    entry.input.setAttribute("aria-invalid", "true");
  }

  clearError(entry) {
    if (!entry) return;
    this.app.status.clear(entry.key);
    entry.error.textContent = "";
    entry.field.classList.remove("invalid");
    entry.input.removeAttribute("aria-invalid");
  }

  /** Called on every frame: the set-point box follows the needle unless it has the focus. */
  showSetpoint(pv, value) {
    const input = document.getElementById(`sp-${pv}`);
    if (input && input !== document.activeElement && Number.isFinite(value)) input.value = fmt(value, 6);
  }
}
