// Lecture broadcast (issue 10): the instructor's page broadcasts its session; a follower's page
// (/lecture/CODE/) shows it live and read-only until Fork gives it a session of its own.

import { el } from "./util.js";

const $ = (id) => document.getElementById(id);
const OVERVIEW_MS = 3000;

/** The parts of the page a follower cannot use: they would act on the instructor's run. */
const READ_ONLY = ["interaction-panel", "generator", "y-limits"];

function readOnly(on) {
  for (const id of READ_ONLY) {
    const node = $(id);
    if (node) node.inert = on;
  }
  for (const b of document.querySelectorAll(".run-controls button, .run-controls select")) {
    if (!["export-csv", "export-ascii"].includes(b.id)) b.disabled = on;
  }
}

export function initLecture(app) {
  let broadcasting = false;
  $("broadcast-button")?.addEventListener("click", () => app.send({ type: "broadcast", on: !broadcasting }));
  $("fork-button")?.addEventListener("click", () => {
    $("fork-button").disabled = true;
    $("follow-text").textContent = "Forking: making a copy of this instant…";
    app.send({ type: "fork" });
  });
  // The instructor's tab is shown to the followers (after tabs.js has switched it).
  const tablist = document.querySelector('[role="tablist"]');
  const tellTab = () => setTimeout(() => {
    const tab = tablist?.querySelector('[aria-selected="true"]');
    if (broadcasting && tab) app.send({ type: "show_tab", tab: tab.id.replace(/^tab-/, "") });
  }, 0);
  tablist?.addEventListener("click", tellTab);
  tablist?.addEventListener("keyup", tellTab);

  let overviewTimer = null;
  document.addEventListener("vcl:welcome", (ev) => {
    const msg = ev.detail;
    $("broadcast-panel").hidden = !msg.instructor;
    clearInterval(overviewTimer);
    if (msg.instructor) {
      // The class overview, refreshed while the instructor's page is open.
      app.send({ type: "overview" });
      overviewTimer = setInterval(() => !document.hidden && app.send({ type: "overview" }), OVERVIEW_MS);
    }
    const following = !!msg.following;
    $("follow-banner").hidden = !following;
    if (following) document.body.dataset.following = msg.following;
    else delete document.body.dataset.following;
    readOnly(following);
    if (msg.forked) {
      $("fork-button").disabled = false;
      app.status.notice("Forked: this copy of the lecture's run is yours to change");
    }
  });
  document.addEventListener("vcl:state", () => {
    if (document.body.dataset.following) readOnly(true); // the state re-enables controls
  });
  document.addEventListener("vcl:broadcast", (ev) => {
    const msg = ev.detail;
    broadcasting = msg.on;
    const button = $("broadcast-button");
    button.setAttribute("aria-pressed", String(msg.on));
    button.textContent = msg.on ? "Stop broadcasting" : "Broadcast to the class";
    $("broadcast-status").textContent = msg.on
      ? `Broadcasting · join code ${msg.code} · ${msg.followers} following · ${location.origin}${msg.url}`
      : "Not broadcasting.";
    $("broadcast-status").dataset.code = msg.code ?? "";
    // The address as a QR code for phones in the room (made by the server, offline).
    const qr = $("broadcast-qr");
    if (qr) {
      qr.hidden = !msg.on;
      if (msg.on && qr.dataset.code !== msg.code) {
        qr.src = `/lecture/${encodeURIComponent(msg.code)}/qr.svg`;
        qr.alt = `QR code of the lecture's address, ${location.origin}${msg.url}`;
        qr.dataset.code = msg.code;
      }
    }
    if (msg.on) tellTab();
  });
  document.addEventListener("vcl:overview", (ev) => showOverview(app, ev.detail, broadcasting));
  document.addEventListener("vcl:watching", (ev) => {
    // A student's session, read-only, in a tab of its own.
    window.open(ev.detail.url, `vcl-watch-${ev.detail.ref}`);
  });
  document.addEventListener("vcl:view", (ev) => {
    if (!document.body.dataset.following) return;
    const tab = $(`tab-${ev.detail.tab}`);
    if (tab && tab.getAttribute("aria-selected") !== "true") tab.click();
  });
  document.addEventListener("vcl:notice", (ev) => {
    if (ev.detail.reason === "lecture_ended") {
      $("follow-text").textContent = "The lecture has ended: what you see stays.";
      $("fork-button").disabled = true;
    }
  });
}

/**
 * The class overview (an "overview" message): each session, with Watch and Show to the class.
 * Rows are updated in place (keyed by the session's number), so a refresh every 3 s never takes
 * the keyboard focus away from a button.
 */
function showOverview(app, msg, broadcasting) {
  const list = $("class-list");
  if (!list) return;
  const rows = msg.sessions ?? [];
  $("class-empty").hidden = rows.length > 0;
  const existing = Object.fromEntries([...list.children].map((li) => [li.dataset.ref, li]));
  const keep = new Set();
  rows.forEach((r, i) => {
    keep.add(r.ref);
    let li = existing[r.ref];
    if (!li) {
      li = el("li", { class: "class-row", dataset: { ref: r.ref } },
        el("span", { class: "class-text" }),
        el("button", { type: "button", class: "watch", onclick: () => app.send({ type: "watch", ref: r.ref }) }),
        el("button", { type: "button", class: "present", onclick: () => app.send({ type: "present", ref: li.dataset.presented === "true" ? null : r.ref }) }));
    }
    const who = r.student || `Anonymous #${r.ref}`;
    const checks = r.checks_total ? ` · ${r.checks_met ?? 0}/${r.checks_total} checks met${r.replaying ? " by the replayed run" : ""}` : "";
    const replaying = r.replaying ? " · replaying a run file" : "";
    li.querySelector(".class-text").textContent = `${who}${replaying} · ${r.mode === "auto" ? "Auto" : "Manual"} · t = ${r.t.toFixed(1)} ${r.time_unit ?? "s"}${r.running ? "" : " (stopped)"}${checks}${r.connected ? "" : " · tab closed"}`;
    li.querySelector(".watch").textContent = `Watch ${who}`;
    const present = li.querySelector(".present");
    present.textContent = r.presented ? "Show my own run" : `Show ${who} to the class`;
    present.setAttribute("aria-pressed", String(!!r.presented));
    present.disabled = !broadcasting && !r.presented;
    li.dataset.presented = String(!!r.presented);
    if (list.children[i] !== li) list.insertBefore(li, list.children[i] ?? null);
  });
  for (const [ref, li] of Object.entries(existing)) if (!keep.has(ref)) li.remove();
}
