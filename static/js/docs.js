// The Plant and Controller tabs: the modules' documentation (rendered to HTML with MathML on the
// server) and the current controller's transfer function, updated with every state.

import { byName, el, fmt } from "./util.js";
import { timeUnit } from "./units.js";

const $ = (id) => document.getElementById(id);

export function showDocs(catalog, state, shown) {
  const plant = byName(catalog.plants)[state.plant];
  const ctrl = byName(catalog.controllers)[state.controller];
  // A lab may leave the Plant or Controller tab out of the page: nothing to fill then.
  if (plant && shown.plant !== plant.name && $("plant-doc")) {
    $("plant-doc").innerHTML = plant.doc_html ?? "";
    if (!plant.doc_html) $("plant-doc").append(el("pre", { text: plant.doc ?? "" }));
    $("plant-param-table").replaceChildren(paramTable(plant.parameters ?? []));
    shown.plant = plant.name;
  }
  if (ctrl && shown.controller !== ctrl.name && $("controller-doc")) {
    $("controller-doc").innerHTML = ctrl.doc_html ?? "";
    if (!ctrl.doc_html) $("controller-doc").append(el("pre", { text: ctrl.doc ?? "" }));
    shown.controller = ctrl.name;
  }
  showTransferFunction(state);
  showControllerNotes(state);
}

/** The controller's remarks on its current parameters (state.controller_notes), under them. */
export function showControllerNotes(state) {
  let box = $("controller-notes");
  const params = $("controller-params");
  if (!box && params) {
    // A note, not a control: no label of its own, its text is what screen readers announce.
    box = el("div", { id: "controller-notes", class: "controller-notes action-text", role: "note",
      "aria-live": "polite", hidden: true });
    params.after(box);
  }
  if (!box) return;
  const notes = state.controller_notes ?? [];
  const key = JSON.stringify(notes);
  if (box.dataset.key === key) return; // every state calls this: keep the DOM (and screen readers) calm
  box.dataset.key = key;
  box.replaceChildren(...(notes.length ? [el("ul", {}, ...notes.map((n) => el("li", { text: n })))] : []));
  box.hidden = notes.length === 0;
}

function paramTable(params) {
  const head = el("tr", {}, ...["Parameter", "Unit", "Default", "Range", "Description"].map((h) => el("th", { scope: "col", text: h })));
  return el("table", { class: "params-table" }, el("thead", {}, head), el("tbody", {},
    ...params.map((p) => el("tr", {},
      el("th", { scope: "row", text: p.label }), el("td", { text: p.unit }), el("td", { text: fmt(p.default) }),
      el("td", { text: `${fmt(p.min)} … ${fmt(p.max)}` }),
      el("td", { text: p.description + (p.live ? "" : " (rebuilds)") })))));
}

/** A polynomial in s (or z) as text, highest power first: 0.5 s² + 2 s + 1. */
export function poly(coeffs, v = "s") {
  const n = coeffs.length - 1;
  const sup = (k) => String(k).replace(/\d/g, (d) => "⁰¹²³⁴⁵⁶⁷⁸⁹"[d]);
  const terms = [];
  coeffs.forEach((c, i) => {
    const k = n - i;
    if (c === 0 || c === null) return;
    const mag = Math.abs(c);
    const coef = k > 0 && Math.abs(mag - 1) < 1e-12 ? "" : fmt(mag, 5);
    const pow = k === 0 ? "" : k === 1 ? v : v + sup(k);
    const sign = c < 0 ? "−" : "+";
    terms.push([sign, [coef, pow].filter(Boolean).join(" ")]);
  });
  if (!terms.length) return "0";
  return terms.map(([s, t], i) => (i === 0 ? (s === "−" ? "−" : "") + t : ` ${s} ${t}`)).join("");
}

function showTransferFunction(state) {
  const root = $("controller-tf");
  if (!root) return;
  const tfs = state.transfer_functions;
  if (!tfs?.length) {
    root.replaceChildren(el("p", { text: "This controller has no transfer function (for example a predictive controller)." }));
    return;
  }
  const rows = tfs.map((tf) => {
    const v = tf.dt ? "z" : "s";
    const box = el("div", { class: "tf" },
      el("span", { class: "tf-name", text: `C(${v}) = U(${v})/E(${v})${tfs.length > 1 ? ` for ${tf.mv} ← ${tf.pv}` : ""} =` }),
      el("span", { class: "frac" }, el("span", { class: "num", text: poly(tf.num, v) }), el("span", { class: "den", text: poly(tf.den, v) })));
    const coeffs = el("p", { class: "coeffs" },
      `num = [${tf.num.map((c) => fmt(c, 6)).join(", ")}], den = [${tf.den.map((c) => fmt(c, 6)).join(", ")}]`,
      tf.dt ? `, sample time ${fmt(tf.dt)} ${timeUnit()}` : "");
    return el("div", {}, box, coeffs);
  });
  root.replaceChildren(...rows);
}
