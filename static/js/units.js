// The unit of simulated time of the present plant (`Plant.time_unit`, plant info "time_unit"):
// "s", or "min" for a plant whose equations are per minute (the CSTR). The engine's time and
// every time parameter are in it, and so are the page's axes, readings and messages; at speed
// 1 the page runs one unit of it per second, which is real time only for "s".

const WORDS = { s: "seconds", min: "minutes" };
let unit = "s";

/** The present unit of time: "s" or "min". */
export function timeUnit() {
  return unit;
}

/** Its name in words ("seconds", "minutes"). */
export function timeWord() {
  return WORDS[unit] ?? unit;
}

/** The text of a speed factor in the speed menu: 1× is real time only for a plant in s. */
export function speedText(factor) {
  if (factor === 0) return "As fast as possible";
  if (factor === 1) return unit === "s" ? "1× (real time)" : `1× (1 ${unit} per second)`;
  return `${factor}×`;
}

/**
 * Adopt the plant's unit (a new plant, or a preset that changes it) and rewrite the page's
 * fixed texts that name it: the speed menu's options and the elements marked data-time-word.
 * True when the unit changed.
 */
export function setTimeUnit(u) {
  const next = u || "s";
  const changed = next !== unit;
  unit = next;
  for (const o of document.querySelectorAll("#speed-select option")) {
    o.textContent = speedText(Number(o.value));
  }
  for (const e of document.querySelectorAll("[data-time-word]")) e.textContent = timeWord();
  return changed;
}
