// "Set point tracks PV in Manual" (issue 11): on by default, as in industrial controllers, so that
// closing the loop starts at e = 0. When it is off and closing the loop made the bias absorb the
// error (a controller without integral action moves its bias so that its output does not jump:
// u = bias + Kc e), the note beside the checkbox says so: a P-only loop would otherwise sit
// still with a silent offset in its bias.

import { fmt } from "./util.js";

function start() {
  const box = document.getElementById("sp-track");
  const note = document.getElementById("sp-track-note");
  if (!box || !window.VCL?.send) {
    setTimeout(start, 100);
    return;
  }
  let prev = null;
  box.addEventListener("change", () => window.VCL.send({ type: "set_tracking", on: box.checked }));
  document.addEventListener("vcl:state", (ev) => {
    const state = ev.detail;
    box.checked = state.setpoint_tracking !== false;
    // A lab may fix it (state.locks.tracking, `Rules.check_tracking`): the server refuses a switch.
    box.disabled = state.locks?.tracking !== undefined;
    if (prev && prev.mode === "manual" && state.mode === "auto" && !box.checked) {
      const moved = Object.keys(state.bias ?? {}).filter((mv) => {
        const a = prev.bias?.[mv];
        const b = state.bias[mv];
        return Number.isFinite(a) && Number.isFinite(b) && Math.abs(b - a) > 1e-9 * Math.max(1, Math.abs(a));
      });
      if (moved.length) {
        note.textContent = moved.map((mv) => `Closing the loop away from the set point moved the bias of ${mv} ` +
          `from ${fmt(prev.bias[mv])} to ${fmt(state.bias[mv])}: without integral action the bias absorbs ` +
          "the error, so the output starts where it was and stays there until the error changes.").join(" ") +
          " Turn on “Set point tracks PV in Manual” to close the loop at e = 0.";
        note.hidden = false;
      }
    } else if (state.mode === "manual" || box.checked) {
      note.hidden = true;
    }
    prev = state;
  });
}

start();
