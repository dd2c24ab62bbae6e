// Lab and instructions together: an experiment of the Information tab can be kept beside the lab
// (a docked column, or a panel under the animation on a narrow screen) while the student works
// in the other tabs.

import { el } from "./util.js";

const $ = (id) => document.getElementById(id);

/** Give every experiment a "Keep beside the lab" button; the dock shows a copy of one. */
export function initDock() {
  const dock = $("experiment-dock");
  const body = $("dock-body");
  $("dock-close").addEventListener("click", () => {
    const id = dock.dataset.experiment;
    dock.hidden = true;
    delete document.body.dataset.docked;
    delete dock.dataset.experiment;
    body.replaceChildren();
    for (const b of document.querySelectorAll(".keep-button")) b.setAttribute("aria-pressed", "false");
    document.querySelector(`#${CSS.escape(id ?? "")} .keep-button`)?.focus();
  });
  for (const article of document.querySelectorAll("article.experiment")) {
    const heading = article.querySelector("h1, h2, h3, h4");
    const keep = el("button", {
      type: "button", class: "keep-button", "aria-pressed": "false", text: "Keep beside the lab",
      onclick: () => show(article, keep),
    });
    if (heading) heading.after(keep);
    else article.prepend(keep);
  }

  function show(article, keep) {
    const copy = article.cloneNode(true);
    // The copy must not repeat the ids (headings, math) or the button of the original.
    for (const n of [copy, ...copy.querySelectorAll("[id]")]) n.removeAttribute("id");
    copy.querySelector(".keep-button")?.remove();
    const heading = copy.querySelector("h1, h2, h3, h4");
    $("dock-title").textContent = heading?.textContent ?? "Experiment";
    heading?.remove();
    body.replaceChildren(...copy.childNodes);
    dock.dataset.experiment = article.id;
    dock.hidden = false;
    document.body.dataset.docked = "true";
    for (const b of document.querySelectorAll(".keep-button")) b.setAttribute("aria-pressed", String(b === keep));
    window.dispatchEvent(new Event("resize")); // the chart takes its new width
  }
}
