// Small DOM and number helpers shared by the page modules.

/** Create an element: el("input", {type: "number", id: "x"}, child, ...). */
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === "class") node.className = v;
    else if (k === "text") node.textContent = v;
    else if (k === "dataset") Object.assign(node.dataset, v);
    else if (k.startsWith("on")) node.addEventListener(k.slice(2), v);
    else node.setAttribute(k, v === true ? "" : String(v));
  }
  for (const c of children) if (c !== null && c !== undefined) node.append(c);
  return node;
}

/** Compact number text: 4 significant digits, no trailing zeros. */
export function fmt(v, digits = 4) {
  if (v === null || v === undefined || !Number.isFinite(v)) return "–";
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a >= 1e5 || a < 1e-3) return v.toExponential(digits - 1).replace(/\.?0+e/, "e");
  return String(Number(v.toPrecision(digits)));
}

/** Catalog entries as a map name -> info, whether the server sent a list or a map. */
export function byName(list) {
  if (!list) return {};
  if (Array.isArray(list)) return Object.fromEntries(list.map((m) => [m.name, m]));
  return list;
}

/** Throttle calls to at most one per `ms`, always delivering the last call. */
export function throttle(fn, ms) {
  let last = 0;
  let timer = null;
  let pending = null;
  return (...args) => {
    pending = args;
    const now = performance.now();
    const wait = last + ms - now;
    if (wait <= 0) {
      last = now;
      fn(...pending);
    } else if (!timer) {
      timer = setTimeout(() => {
        timer = null;
        last = performance.now();
        fn(...pending);
      }, wait);
    }
  };
}

/** The variables of a plant info by name (states, inputs, outputs, disturbances). */
export function variables(plant) {
  const out = {};
  for (const group of ["states", "inputs", "outputs", "derived", "disturbances"]) {
    for (const v of plant?.[group] ?? []) if (!(v.name in out)) out[v.name] = v;
  }
  return out;
}

/** Names of the set point and error columns of each loop, as the engine records them. */
export function loopColumns(pairing) {
  if (!pairing || pairing.length <= 1) return pairing?.length ? [{ mv: pairing[0][0], pv: pairing[0][1], r: "r", e: "e" }] : [];
  return pairing.map(([mv, pv]) => ({ mv, pv, r: `r_${pv}`, e: `e_${pv}` }));
}
