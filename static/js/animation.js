// The Animation panel: loads the plant's own animation module, or the generic bar gauges.
//
// Contract of a plant animation (docs/authoring.md): an ES module whose default export is
//   create(root, ctx) -> { update(values, state), destroy?() }
// root is an empty <div>; values maps every recorded column (t, states, MVs, PVs, disturbances,
// r, e) to its latest number; state is the session state (mode, pairing, parameters).
// ctx gives the plant's declaration and helpers, so the module needs no imports of its own:
//   ctx.plant, ctx.variables (name -> declaration), ctx.svg(tag, attrs), ctx.fmt(number),
//   ctx.loops(state) -> [{mv, pv, r, e}], ctx.bindSetpoint(element, options) (see below),
//   ctx.setParams(target, values): change parameters of the "plant" or the "controller" as the
//   forms do (a swarm's dragged robot or a malfunction started from the arena),
//   ctx.gauges(root): the generic bar gauges, for a module that draws only some models (the
//   linear plant draws its CSTR preset as the reactor, every other model as gauges).
// A module is created again when the plant's variables change (a structural parameter: the
// linear plant's preset, a cascade's number of tanks), with a ctx of the new declaration.

import { fmt, loopColumns, throttle, variables } from "./util.js";
import { createGauges } from "./gauges.js";

const SVG_NS = "http://www.w3.org/2000/svg";

function svg(tag, attrs = {}) {
  const node = document.createElementNS(SVG_NS, tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "text") node.textContent = v;
    else if (v !== undefined && v !== null) node.setAttribute(k, String(v));
  }
  return node;
}

/**
 * Make `element` a set-point handle: dragged with the mouse (or touch), moved with the arrow
 * keys, announced as a slider whose accessible name is the visible label `labelId`.
 *
 * options: {pv, labelId, min(), max(), step(), fromPointer(clientX, clientY) -> value,
 *           current() -> value the handle shows when idle (the recorded r)}
 * Returns {value()}: the value to draw now (the user's while they move it, else current()).
 */
function makeBinder(onSetpoint) {
  return function bindSetpoint(element, o) {
    let local = null;
    let until = 0;
    const send = throttle((v) => onSetpoint(o.pv, v), 50);
    const set = (v) => {
      // A set point the lab fixes (main.js marks its handle): the server would refuse it.
      if (!Number.isFinite(v) || element.getAttribute("aria-disabled") === "true") return;
      local = Number(v.toPrecision(6));
      until = performance.now() + 800; // hold the user's value until frames catch up
      send(local);
      aria();
    };
    const value = () => (local !== null && performance.now() < until ? local : o.current());
    const aria = () => {
      const v = value();
      element.setAttribute("aria-valuenow", Number.isFinite(v) ? String(v) : "0");
      element.setAttribute("aria-valuetext", `${fmt(v)} ${o.unit ?? ""}`.trim());
      element.setAttribute("aria-valuemin", String(o.min()));
      element.setAttribute("aria-valuemax", String(o.max()));
    };
    element.setAttribute("role", "slider");
    element.setAttribute("tabindex", "0");
    element.dataset.pv = o.pv ?? "";
    element.setAttribute("aria-labelledby", o.labelId);
    element.setAttribute("aria-orientation", o.orientation ?? "horizontal");
    element.classList.add("setpoint-handle");
    element.addEventListener("pointerdown", (ev) => {
      ev.preventDefault();
      element.setPointerCapture?.(ev.pointerId);
      element.focus({ preventScroll: true });
      element.dataset.dragging = "true";
      set(o.fromPointer(ev.clientX, ev.clientY));
    });
    element.addEventListener("pointermove", (ev) => {
      if (element.dataset.dragging === "true") set(o.fromPointer(ev.clientX, ev.clientY));
    });
    const end = () => delete element.dataset.dragging;
    element.addEventListener("pointerup", end);
    element.addEventListener("pointercancel", end);
    element.addEventListener("keydown", (ev) => {
      const step = o.step();
      const moves = {
        ArrowUp: step, ArrowRight: step, ArrowDown: -step, ArrowLeft: -step,
        PageUp: 10 * step, PageDown: -10 * step,
      };
      if (ev.key in moves) set(value() + moves[ev.key]);
      else if (ev.key === "Home") set(o.min());
      else if (ev.key === "End") set(o.max());
      else return;
      ev.preventDefault();
    });
    aria();
    return { value, refresh: aria };
  };
}

async function loadModule(url) {
  // A plain import: the server sends animations as text/javascript, and the page's
  // Content-Security-Policy runs scripts from the server's own URLs only (no blob: URLs).
  return await import(url);
}

export class Animation {
  constructor(root, onSetpoint, onParams = () => {}) {
    this.root = root;
    this.onSetpoint = onSetpoint;
    this.onParams = onParams;
    this.plantName = null;
    this.instance = null;
    this.values = {};
    this.state = null;
    this.loading = null;
  }

  context(plant) {
    return {
      plant,
      variables: variables(plant),
      svg,
      fmt,
      loops: (state) => loopColumns(state?.pairing),
      bindSetpoint: makeBinder(this.onSetpoint),
      setParams: (target, values) => this.onParams(target, values),
      gauges: (root) => createGauges(root, this.context(plant)),
    };
  }

  /** Show `plant` (loading its animation once per plant). */
  async setPlant(plant) {
    const key = JSON.stringify([plant.name, ...["states", "inputs", "outputs", "disturbances"]
      .map((g) => (plant[g] ?? []).map((v) => v.name)), plant.absolute ?? null]);
    if (this.plantKey === key) return this.loading;
    this.plantKey = key;
    this.plantName = plant.name;
    this.instance?.destroy?.();
    this.instance = null;
    this.root.replaceChildren();
    this.root.dataset.plant = plant.name;
    this.loading = (async () => {
      let create = createGauges;
      if (plant.has_animation) {
        try {
          const mod = await loadModule(`/modules/plant/${encodeURIComponent(plant.name)}/animation.js`);
          create = mod.default ?? mod.create;
        } catch (err) {
          console.warn("animation of", plant.name, "failed to load; using bar gauges", err);
        }
      }
      if (this.plantKey !== key) return;
      try {
        this.instance = create(this.root, this.context(plant));
      } catch (err) {
        console.warn("animation of", plant.name, "failed; using bar gauges", err);
        this.root.replaceChildren();
        this.instance = createGauges(this.root, this.context(plant));
      }
      this.root.dataset.ready = "true";
      this.draw();
    })();
    return this.loading;
  }

  setState(state) {
    this.state = state;
    this.draw();
  }

  /** Latest recorded row as {column: value}. */
  setValues(values) {
    Object.assign(this.values, values);
    this.draw();
  }

  resetValues() {
    this.values = {};
    this.draw();
  }

  draw() {
    if (!this.instance || !this.state) return;
    try {
      this.instance.update(this.values, this.state);
    } catch (err) {
      console.warn("animation update failed", err);
    }
  }
}
