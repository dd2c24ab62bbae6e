// The status line: simulated time, running or stopped, open or closed loop, connection, and the
// last error or notice (role="status" is polite; errors also go to the role="alert" line).

import { timeUnit } from "./units.js";

const $ = (id) => document.getElementById(id);

export class Status {
  constructor() {
    this.lastTimeText = 0;
  }

  /** Time is written at most twice a second so that screen readers are not flooded. */
  time(t) {
    const now = performance.now();
    if (now - this.lastTimeText < 500 && t !== 0) return;
    this.lastTimeText = now;
    $("status-time").textContent = `t = ${Number(t).toFixed(2)} ${timeUnit()}`;
  }

  running(on) {
    const s = $("status-run");
    s.textContent = on ? "Running" : "Stopped";
    s.dataset.running = String(on);
  }

  loop(closed) {
    const text = closed ? "Closed loop" : "Open loop";
    $("status-loop").textContent = text;
    $("loop-badge").textContent = text;
    $("loop-badge").dataset.loop = closed ? "closed" : "open";
    for (const b of document.querySelectorAll(".loop-banner")) {
      b.textContent = closed ? "Closed loop (Auto): the controller acts on the PV" : "Open loop (Manual): the PV is not fed back";
      b.dataset.loop = closed ? "closed" : "open";
    }
  }

  connection(state) {
    const text = { connecting: "Connecting…", connected: "Connected", disconnected: "Disconnected: reconnecting…",
      replaced: "Disconnected: open in another tab" }[state];
    $("status-conn").textContent = text ?? state;
    $("status-conn").dataset.state = state;
  }

  /**
   * Show an error. `source` names the control it concerns ("plant.J", "t-range", "generator"):
   * `clear(source)` removes it once that control's value is accepted again.
   */
  error(text, source = null, persistent = false) {
    const m = $("status-message");
    m.textContent = text;
    m.dataset.kind = "error";
    this.source = source;
    clearTimeout(this.timer);
    // A persistent error (a stopped run) stays until its cause is gone: clear(source).
    if (!persistent) this.timer = setTimeout(() => { if (m.textContent === text) m.textContent = ""; }, 15000);
  }

  /** Remove the status line's error if it came from `source`. */
  clear(source) {
    const m = $("status-message");
    if (source === null || this.source !== source || m.dataset.kind !== "error") return;
    m.textContent = "";
    delete m.dataset.kind;
    this.source = null;
  }

  /**
   * While the server compiles a new structure (state.preparing: "switching to the plant …"),
   * say so until it is done; the run goes on with the old structure meanwhile.
   */
  preparing(what) {
    const m = $("status-message");
    if (what) {
      m.textContent = `Preparing: ${what}; the run goes on meanwhile`;
      m.dataset.kind = "preparing";
      clearTimeout(this.timer);
    } else if (m.dataset.kind === "preparing") {
      m.textContent = "";
      delete m.dataset.kind;
    }
  }

  notice(text) {
    const m = $("status-message");
    m.textContent = text;
    m.dataset.kind = "notice";
    this.source = null;
    clearTimeout(this.timer);
    this.timer = setTimeout(() => { if (m.textContent === text) m.textContent = ""; }, 8000);
  }
}
