// Lecture broadcast (issue 10): the instructor's page broadcasts its session; a follower's page
// (/lecture/CODE/) shows it live and read-only until Fork gives it a session of its own.

const $ = (id) => document.getElementById(id);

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

  document.addEventListener("vcl:welcome", (ev) => {
    const msg = ev.detail;
    $("broadcast-panel").hidden = !msg.instructor;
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
    if (msg.on) tellTab();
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
