// The overlay of what a predictive controller thinks (an MPC's predicted CVs and MVs over its
// horizon, from its latest sample: frame.prediction) on the live chart, dashed. A switch
// beside Follow turns it on and off; it is there only while the controller predicts
// (controller_info.predicts), and the overlay goes with Manual, Clear and another controller.

import { el } from "./util.js";

export class PredictionOverlay {
  constructor(app) {
    this.app = app;
    this.key = null; // controller and epoch the shown prediction belongs to
    const follow = document.getElementById("follow")?.closest(".field");
    this.input = el("input", {
      type: "checkbox", role: "switch", id: "show-prediction", checked: true,
      "aria-describedby": "show-prediction-note",
      onchange: () => this.app.chart.setPredictionShown(this.input.checked),
    });
    this.note = el("span", { class: "hint", id: "show-prediction-note", text: "dashed, from the latest sample" });
    this.field = el("span", { class: "field inline", hidden: true }, this.input,
      el("label", { for: "show-prediction", text: "Show predictions" }), this.note);
    follow?.after(this.field);
    app.chart.setPredictionShown(true);
  }

  /** Every state: offer the switch when the controller predicts; drop a stale overlay. */
  update(state) {
    const predicts = !!state.controller_info?.predicts;
    this.field.hidden = !predicts;
    const key = JSON.stringify([state.controller, state.epoch, state.mode]);
    if (key !== this.key || !predicts || state.mode !== "auto") {
      this.key = key;
      this.app.chart.setPrediction(null);
    }
  }

  /** A frame: its prediction (when it brings one) replaces the shown one. */
  frame(msg) {
    if (msg.prediction) this.app.chart.setPrediction(msg.prediction);
  }
}
