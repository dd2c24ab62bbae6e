// The Simulation tab's controls: Run/Stop, Clear Chart, speed, time-axis range, look-back
// slider, signal generator and export.

import { byName, el, fmt, loopColumns, throttle, variables } from "./util.js";
import { guardErase } from "./confirm.js";
import { timeUnit, timeWord } from "./units.js";

const $ = (id) => document.getElementById(id);
const GEN_FIELDS = ["amplitude", "offset", "period", "duty", "start"];
const T_LIMIT = 1e6; // seconds: a sane time axis (a run of 11 days of simulated time)

export class SimulationTab {
  constructor(app) {
    this.app = app;
    this.running = false;
    this.t = 0;
    this.lookingBack = false;
    $("run-button").addEventListener("click", () => app.send({ type: this.running ? "stop" : "run" }));
    $("clear-button").addEventListener("click", () => app.state?.replay?.read_only ? this.leaveReplay() : guardErase(app, {
      title: "Clear the recorded run?",
      text: `Clear erases the ${fmt(this.t)} ${timeUnit()} recorded so far and restarts at t = 0. Export it first to keep it.`,
      verb: "Clear",
      done: "Cleared: a new record starts at t = 0",
      erase: () => {
        app.send({ type: "clear" });
        app.chart.reset();
        app.animation.resetValues();
        this.setLookback(null);
      },
    }));
    $("speed-select").addEventListener("change", (ev) => app.send({ type: "set_speed", factor: Number(ev.target.value) }));
    $("export-csv").addEventListener("click", () => this.download("csv"));
    $("export-ascii").addEventListener("click", () => this.download("ascii"));
    $("save-run").addEventListener("click", () => this.download("run"));
    $("replay-button").addEventListener("click", () => $("replay-file").click());
    $("student-name").addEventListener("change", (ev) => {
      const name = ev.target.value.trim().replace(/\s+/g, " ").slice(0, 64);
      ev.target.value = name;
      app.send({ type: "set_name", name });
      $("student-hint").hidden = !name;
      app.status.notice(name ? `Your exports now carry the name ${name}` : "Your exports carry no name");
    });
    document.addEventListener("vcl:welcome", (ev) => {
      const lab = ev.detail.lab ?? {};
      const field = $("student-field");
      // The free lab asks here; a lab's start page asks before the lab opens. Not on a
      // follower's page: it is the lecture's, not the student's.
      field.hidden = !lab.free || !!ev.detail.following;
      $("student-name").value = lab.student ?? "";
      $("student-hint").hidden = !lab.student;
    });
    $("replay-file").addEventListener("change", (ev) => {
      const file = ev.target.files?.[0];
      ev.target.value = ""; // the same file may be chosen again
      if (file) this.replay(file);
    });

    $("t-min").addEventListener("change", () => this.editRange("t-min"));
    $("t-max").addEventListener("change", () => this.editRange("t-max"));
    $("follow").addEventListener("change", () => this.editRange("follow"));
    this.requestHistory = throttle((t0, t1) => app.send({ type: "history", t0, t1, max_points: 4000 }), 150);
    $("lookback").addEventListener("input", (ev) => this.setLookback(Number(ev.target.value)));
    this.range = { min: 0, max: 10 }; // the last accepted t min / t max

    $("gen-target").addEventListener("change", () => {
      this.setPending(false);
      this.showSignal(this.state, true);
      this.lockGenerator(this.state);
    });
    // A whole signal at a time: number fields wait for Enter or Apply signal (no intermediate
    // shapes reach the plant); a new kind alone applies at once when nothing else is pending.
    this.pending = false;
    this.startTouched = false;
    for (const f of GEN_FIELDS) {
      const box = $(`gen-${f}`);
      box.addEventListener("input", () => {
        if (f === "start") this.startTouched = true;
        this.setPending(true);
      });
      box.addEventListener("keydown", (ev) => {
        if (ev.key === "Enter") this.sendSignal();
      });
    }
    $("gen-kind").addEventListener("change", () => {
      if (this.pending) this.markGenerator(this.generatorProblems());
      else this.sendSignal();
    });
    $("gen-apply").addEventListener("click", () => this.sendSignal());
    // The chart's readout, cursor, y limits and image downloads.
    const chart = app.chart;
    chart.readout = $("chart-readout");
    chart.onPick = (t) => {
      $("chart-cursor").value = fmt(t, 6);
      this.editCursor();
    };
    chart.onDraw = () => this.showYLimits();
    $("chart-cursor").addEventListener("change", () => this.editCursor());
    $("chart-png").addEventListener("click", () => this.downloadChart("png"));
    $("chart-svg").addEventListener("click", () => this.downloadChart("svg"));
    for (const box of $("y-limits").querySelectorAll("input")) {
      box.addEventListener("change", () => this.editLimits(box.dataset.pane));
    }
    $("y-auto").addEventListener("click", () => {
      for (const box of $("y-limits").querySelectorAll("input")) box.value = "";
      for (const pane of ["pv", "e", "mv", "other"]) this.editLimits(pane);
    });

    $("gen-start-now").addEventListener("click", () => {
      // A signal is a function of absolute time: Start = now begins the shape at this instant.
      $("gen-start").value = String(Number(this.t.toFixed(3)));
      this.startTouched = true;
      this.sendSignal();
    });
  }

  // ---------------------------------------------------------------- time axis
  /** Read t min / t max after an edit of `what`; refuse (and say why) or apply. */
  editRange(what) {
    const status = this.app.status;
    const read = (id) => {
      const box = $(id);
      const label = id === "t-min" ? "t min" : "t max";
      const old = id === "t-min" ? this.range.min : this.range.max;
      // A number box gives "" for text it cannot read ("abc"): keep the old value and say so.
      if (box.value.trim() === "" || !Number.isFinite(Number(box.value))) {
        box.value = fmt(old, 6);
        return { problem: `${label}: not a number; kept ${fmt(old, 6)} ${timeUnit()}` };
      }
      const v = Number(box.value);
      if (Math.abs(v) > T_LIMIT) {
        const kept = Math.sign(v) * T_LIMIT;
        box.value = fmt(Math.max(0, kept), 6);
        return { value: Math.max(0, kept), problem: `${label}: the time axis is limited to 0 … ${fmt(T_LIMIT)} ${timeUnit()}; set to ${fmt(Math.max(0, kept))} ${timeUnit()}` };
      }
      if (v < 0) {
        box.value = "0";
        return { value: 0, problem: `${label}: time starts at 0 s; set to 0` };
      }
      return { value: v };
    };
    const a = read("t-min");
    const b = read("t-max");
    const problem = a.problem ?? b.problem;
    if (a.value === undefined || b.value === undefined) {
      this.markRange(true);
      status.error(problem, "t-range");
      return;
    }
    if (b.value <= a.value) {
      this.markRange(true);
      status.error("t max must be greater than t min", "t-range");
      return;
    }
    this.markRange(false);
    status.clear("t-range");
    this.range = { min: a.value, max: b.value };
    let follow = $("follow").checked;
    if (follow && what !== "follow" && b.value < this.t - Math.max(0.5, 0.02 * (b.value - a.value))) {
      // The range no longer ends at "now": it cannot scroll with the run.
      follow = false;
      $("follow").checked = false;
      if (!problem) status.notice("Follow is off: the time axis stays where you put it (tick Follow to scroll with the run)");
    }
    if (problem) status.error(problem, "t-range-value");
    else status.clear("t-range-value");
    this.showRange(a.value, b.value, follow);
  }

  // ---------------------------------------------------------------- y axes, cursor, images
  /** Read a pane's typed y limits (empty: automatic); refuse and say why, or apply. */
  editLimits(pane) {
    const boxes = [$(`y-${pane}-min`), $(`y-${pane}-max`)];
    const [lo, hi] = boxes.map((b) => (b.value.trim() === "" && !b.validity.badInput ? null : Number(b.value)));
    let problem = null;
    if (boxes.some((b) => b.validity.badInput) || [lo, hi].some((v) => v !== null && !Number.isFinite(v))) {
      problem = "not a finite number (leave it empty for automatic)";
    } else if (lo !== null && hi !== null && !(hi > lo)) problem = "y max must be greater than y min";
    $(`y-${pane}-error`).textContent = problem ?? "";
    for (const b of boxes) {
      if (problem) b.setAttribute("aria-invalid", "true");
      else b.removeAttribute("aria-invalid");
    }
    if (problem) return;
    this.app.chart.setLimits(pane, lo, hi);
  }

  /** Show the rows of the panes on the chart; the automatic range as each box's placeholder. */
  showYLimits() {
    const chart = this.app.chart;
    for (const row of $("y-limits").querySelectorAll(".y-pane")) {
      const pane = row.dataset.pane;
      row.hidden = !chart.used?.includes(pane);
      const auto = chart.auto[pane];
      if (!auto) continue;
      $(`y-${pane}-min`).placeholder = `auto ${fmt(auto[0])}`;
      $(`y-${pane}-max`).placeholder = `auto ${fmt(auto[1])}`;
    }
  }

  editCursor() {
    const box = $("chart-cursor");
    const text = box.value.trim();
    if (text === "" && !box.validity.badInput) {
      box.removeAttribute("aria-invalid");
      this.app.status.clear("cursor");
      this.app.chart.setCursor(null);
      return;
    }
    const v = Number(text);
    if (!Number.isFinite(v) || v < 0 || box.validity.badInput) {
      box.setAttribute("aria-invalid", "true");
      this.app.status.error("Cursor t: a time in seconds, at least 0 (empty: no cursor)", "cursor");
      return;
    }
    box.removeAttribute("aria-invalid");
    this.app.status.clear("cursor");
    this.app.chart.setCursor(v);
  }

  downloadChart(format) {
    if (!this.app.chart.download(format)) this.app.status.error("The chart is not drawn yet: nothing to download");
  }

  markRange(bad) {
    for (const id of ["t-min", "t-max"]) {
      if (bad) $(id).setAttribute("aria-invalid", "true");
      else $(id).removeAttribute("aria-invalid");
    }
  }

  /** Show t = min … max (or the last `max - min` seconds when following), fetching older rows. */
  showRange(min, max, follow) {
    const chart = this.app.chart;
    const slider = $("lookback");
    chart.setRange({ min, max, follow }, this.state?.record_dt);
    if (follow) {
      this.lookingBack = false;
      slider.value = slider.max;
      $("lookback-value").textContent = "live";
      slider.setAttribute("aria-valuetext", "live");
      chart.clearView();
      return;
    }
    this.lookingBack = true;
    slider.value = String(Math.min(max, this.t));
    $("lookback-value").textContent = `${fmt(min)} – ${fmt(max)} ${timeUnit()}`;
    slider.setAttribute("aria-valuetext", `${fmt(min)} to ${fmt(max)} seconds`);
    // The page keeps the last rows only: older ones come from the server's record.
    if (min < chart.firstT() - 1e-9) this.requestHistory(min, max);
    else chart.clearView();
  }

  download(format) {
    const session = this.app.session();
    if (!session) {
      this.app.status.error("Not connected yet: nothing to export");
      return;
    }
    const a = el("a", { href: `/api/sessions/${encodeURIComponent(session)}/export?format=${format}`, download: "" });
    document.body.append(a);
    a.click();
    a.remove();
  }

  /** Play a run file (or an export) back from its start, after asking when a record would be lost. */
  async replay(file) {
    const session = this.app.session();
    if (!session) {
      this.app.status.error("Not connected yet: nothing to replay into");
      return;
    }
    const text = await file.text();
    await guardErase(this.app, {
      title: "Replay a run file?",
      text: `The replay of ${file.name} starts a new record at its own start, and the ${fmt(this.t)} ${timeUnit()} recorded so far are erased. Export them first to keep them.`,
      verb: "Replay",
      done: `Replaying ${file.name}`,
      erase: async () => {
        const res = await fetch(`/api/sessions/${encodeURIComponent(session)}/replay?name=${encodeURIComponent(file.name)}`,
          { method: "POST", body: text, headers: { "Content-Type": "application/json" } });
        if (!res.ok) {
          const detail = (await res.json().catch(() => ({}))).detail;
          this.app.status.error(`The run file was not replayed: ${detail || `HTTP ${res.status}`}`);
          return;
        }
        this.app.chart.reset();
        this.app.animation.resetValues();
        this.setLookback(null);
      },
    });
  }

  /** A lab's read-only replay: Clear goes back to the lab's start (nothing of the user's is lost). */
  leaveReplay() {
    this.app.send({ type: "clear" });
    this.app.chart.reset();
    this.app.animation.resetValues();
    this.setLookback(null);
  }

  /** The run file being played back (state.replay), beside the run controls. */
  showReplay(state) {
    const box = $("replay-status");
    const r = state.replay;
    box.hidden = !r;
    if (r && r.read_only) {
      // A lab plays a run file back read-only (the server refuses every change): nothing to
      // take over, no export of another's run; Clear goes back to the lab's start.
      box.textContent = `${r.ended ? "Replayed" : "Replaying"} ${r.name} (read-only in this lab): ${r.applied} of ${r.events} changes made; it ends at t = ${fmt(r.t_end)} ${timeUnit()}. Press Clear Chart to go back to your own run.`;
    } else if (r) {
      box.textContent = `Replaying ${r.name}: ${r.applied} of ${r.events} changes made; it ends at t = ${fmt(r.t_end)} ${timeUnit()}. Change anything to take over from here.`;
    }
    // A follower's page shows the lecture: it has no session of its own to replay into.
    $("replay-button").hidden = !!document.body.dataset.following;
    const locked = !!r?.read_only;
    if (locked || this.replayLocked) {
      this.replayLocked = locked;
      if (!document.body.dataset.following) {
        for (const id of ["interaction-panel", "generator", "y-limits"]) {
          const node = $(id);
          if (node) node.inert = locked;
        }
      }
      for (const id of ["export-csv", "export-ascii", "save-run"]) $(id).disabled = locked;
      $("run-button").disabled = locked && !!r.ended;
    }
  }

  /** Look back so that the window ends at `end` (null: back to live). */
  setLookback(end) {
    const width = this.range.max - this.range.min || 10;
    if (end === null || end >= this.t - 1e-9) {
      if (end !== null) $("follow").checked = true;
      this.showRange(this.range.min, this.range.max, $("follow").checked);
      return;
    }
    const t0 = Math.max(0, end - width);
    $("follow").checked = false;
    $("t-min").value = fmt(t0, 6);
    $("t-max").value = fmt(t0 + width, 6);
    this.range = { min: t0, max: t0 + width };
    this.markRange(false);
    this.app.status.clear("t-range");
    this.showRange(t0, t0 + width, false);
  }

  onHistory(msg) {
    // A reply that arrives after the user went back to live is of no use any more.
    if (this.lookingBack && msg.columns && msg.rows) this.app.chart.showView(msg.columns, msg.rows);
  }

  /** A frame or state moved the simulated time or the run state. */
  setRun(running, t) {
    if (typeof running === "boolean" && running !== this.running) {
      this.running = running;
      const b = $("run-button");
      b.textContent = running ? "Stop" : "Run";
      b.dataset.action = running ? "stop" : "run";
      b.classList.toggle("danger", running);
    }
    if (Number.isFinite(t)) {
      this.t = t;
      const slider = $("lookback");
      slider.max = String(t);
      if (!this.lookingBack) slider.value = String(t);
      if ($("follow").checked && document.activeElement !== $("t-min") && document.activeElement !== $("t-max")) {
        const [a, b] = this.app.chart.window();
        $("t-min").value = fmt(a, 6);
        $("t-max").value = fmt(b, 6);
        this.range = { min: a, max: b };
      }
    }
  }

  /** Fill the generator's targets from the plant and mode. */
  render(catalog, state) {
    this.state = state;
    this.showReplay(state);
    const plant = byName(catalog.plants)[state.plant];
    if (!plant) return;
    if (this.plantName !== state.plant) {
      // A new plant: the window shows one of its responses (its declared time scale).
      this.plantName = state.plant;
      const width = plant.time_scale > 0 ? plant.time_scale : this.range.max - this.range.min;
      $("t-min").value = "0";
      $("t-max").value = fmt(width, 6);
      $("follow").checked = true;
      this.range = { min: 0, max: width };
      this.markRange(false);
      this.showRange(0, width, true);
    }
    const vars = variables(plant);
    const auto = state.mode === "auto";
    const opts = [];
    if (auto) {
      for (const l of loopColumns(state.pairing)) opts.push([`setpoint:${l.pv}`, `Set point ${vars[l.pv]?.label ?? l.pv}`]);
    } else {
      for (const mv of plant.inputs ?? []) opts.push([`mv:${mv.name}`, `MV ${mv.label}`]);
    }
    for (const d of plant.disturbances ?? []) opts.push([`disturbance:${d.name}`, `Disturbance ${d.label}`]);
    const sel = $("gen-target");
    const key = opts.map((o) => o[0]).join();
    if (sel.dataset.key !== key) {
      const prev = sel.value;
      sel.replaceChildren(...opts.map(([v, t]) => el("option", { value: v, text: t })));
      sel.value = opts.some((o) => o[0] === prev) ? prev : opts[0]?.[0] ?? "";
      sel.dataset.key = key;
    }
    this.lockGenerator(state);
    this.showSignal(state);
    // A lab may fix the speed (state.locks.speed): the server refuses another.
    $("speed-select").disabled = state.locks?.speed !== undefined;
  }

  /** A signal the lab fixes (state.locks.signals) cannot be edited; the others stay free. */
  lockGenerator(state) {
    const locked = !!state?.locks?.signals?.includes($("gen-target").value);
    for (const n of $("generator").querySelectorAll("input,select,button")) {
      if (n.id !== "gen-target") n.disabled = locked;
    }
    $("generator").dataset.locked = String(locked);
  }

  /** Edits not applied yet: say so beside Apply signal (and keep them through state messages). */
  setPending(on) {
    this.pending = on;
    $("gen-pending").textContent = on ? "not applied yet: press Enter or Apply signal" : "";
  }

  showSignal(state, retarget = false) {
    const sig = state?.signals?.[$("gen-target").value];
    if (!sig) return;
    if (this.pending && !retarget) return; // the student's unapplied edits stay
    const active = document.activeElement;
    // A field the user left invalid keeps their text (and its message) until they fix it.
    if ($("gen-kind") !== active) $("gen-kind").value = sig.kind;
    for (const f of GEN_FIELDS) {
      const box = $(`gen-${f}`);
      if (box === active || !(f in sig)) continue;
      if (retarget || box.getAttribute("aria-invalid") !== "true") box.value = fmt(sig[f], 6);
    }
    if (retarget) this.markGenerator({});
  }

  /** What is wrong with the generator's fields: {field: message}. */
  generatorProblems() {
    const out = {};
    for (const f of GEN_FIELDS) {
      const text = $(`gen-${f}`).value.trim();
      const v = Number(text);
      if (text === "" || !Number.isFinite(v)) out[f] = `${f}: must be a finite number`;
      else if (f === "period" && !(v > 0)) out[f] = `period: must be positive (${timeWord()})`;
      else if (f === "duty" && (v < 0 || v > 1)) out[f] = "duty: must lie in [0, 1]";
      else if (f === "start" && Math.abs(v) > T_LIMIT) out[f] = `start: at most ${fmt(T_LIMIT)} ${timeUnit()}`;
    }
    return out;
  }

  /** Mark the fields named in `problems` (aria-invalid and a message next to each); clear the rest. */
  markGenerator(problems) {
    for (const f of GEN_FIELDS) {
      const box = $(`gen-${f}`);
      const msg = problems[f];
      $(`gen-${f}-error`).textContent = msg ?? "";
      box.closest(".field").classList.toggle("invalid", !!msg);
      if (msg) box.setAttribute("aria-invalid", "true");
      else box.removeAttribute("aria-invalid");
    }
  }

  /** Send the whole generator once every field is valid; until then say which are not. */
  sendSignal() {
    const problems = this.generatorProblems();
    this.markGenerator(problems);
    const list = Object.values(problems);
    if (list.length) {
      this.app.status.error(`Signal generator: ${list.join("; ")}`, "generator");
      return;
    }
    this.app.status.clear("generator");
    const signal = { kind: $("gen-kind").value };
    for (const f of GEN_FIELDS) signal[f] = Number($(`gen-${f}`).value);
    const old = this.state?.signals?.[$("gen-target").value];
    const reshaped = !old || ["kind", "amplitude", "period", "duty"].some((k) => old[k] !== signal[k]);
    if (signal.kind !== "constant" && reshaped && !this.startTouched) {
      // A shape typed at t = 90 s starts at 90 s, not at 0 s (a ramp would jump to 90 × slope).
      signal.start = Number(this.t.toFixed(3));
      $("gen-start").value = String(signal.start);
    }
    this.startTouched = false;
    this.setPending(false);
    this.app.send({ type: "set_signal", target: $("gen-target").value, signal });
  }

  /** A refused set_signal: mark its field; returns the status line's source or null. */
  showServerError(msg) {
    if (msg.request !== "set_signal") return null;
    const text = `${msg.field ?? ""} ${msg.message ?? ""}`;
    const f = GEN_FIELDS.find((name) => new RegExp(`\\b${name}\\b`).test(text));
    if (f) this.markGenerator({ ...this.generatorProblems(), [f]: msg.message });
    return "generator";
  }
}
