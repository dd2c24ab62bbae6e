// Presentation mode (issue 10): one switch makes the page readable on a lecture projector from
// the back of a room: larger type, thicker traces, higher contrast (static/css/vcl.css,
// html[data-present]). The choice is kept in this browser.

import { el } from "./util.js";

const KEY = "vcl.present";

export function initPresentation(app) {
  const bar = document.querySelector(".topbar");
  if (!bar) return;
  const button = el("button", {
    type: "button", id: "present-button", class: "present-button", "aria-pressed": "false",
    text: "Presentation mode",
    onclick: () => set(button.getAttribute("aria-pressed") !== "true"),
  });
  bar.append(button);

  function set(on) {
    button.setAttribute("aria-pressed", String(on));
    // On the root element: the page's sizes are in rem.
    if (on) document.documentElement.dataset.present = "true";
    else delete document.documentElement.dataset.present;
    try {
      localStorage.setItem(KEY, on ? "1" : "0");
    } catch {
      // a browser that keeps nothing: the switch still works for this page
    }
    app.chart.dirty = true;
    window.dispatchEvent(new Event("resize")); // plotly re-measures the larger layout
  }

  let stored = null;
  try {
    stored = localStorage.getItem(KEY);
  } catch {
    stored = null;
  }
  if (stored === "1") set(true);
}
