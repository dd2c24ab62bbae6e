// Nothing lost without warning: Clear and a plant swap erase the recorded run, so with history
// recorded the page asks first (a modal <dialog>: Escape cancels) and offers to export the run.

import { el } from "./util.js";

const $ = (id) => document.getElementById(id);

/** Download the session's record as CSV now; resolves once the file is in the browser's hands. */
export async function exportRun(session) {
  const res = await fetch(`/api/sessions/${encodeURIComponent(session)}/export?format=csv`);
  if (!res.ok) throw new Error(`the export failed (HTTP ${res.status})`);
  const name = /filename="?([^";]+)"?/.exec(res.headers.get("content-disposition") ?? "")?.[1] ?? "vcl-run.csv";
  const href = URL.createObjectURL(await res.blob());
  const a = el("a", { href, download: name });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(href), 10000);
  return name;
}

/**
 * Ask before `what` erases the record. Resolves to "export" (export first, then go on), "go" or
 * "cancel". `verb` names the action on the button ("Clear", "Swap").
 */
export function confirmLoss({ title, text, verb }) {
  const dialog = $("confirm-dialog");
  $("confirm-title").textContent = title;
  $("confirm-text").textContent = text;
  $("confirm-go").textContent = `${verb} without export`;
  return new Promise((resolve) => {
    const done = (answer) => {
      dialog.removeEventListener("close", onClose);
      for (const [id, f] of handlers) $(id).removeEventListener("click", f);
      if (dialog.open) dialog.close();
      resolve(answer);
    };
    const onClose = () => done("cancel");
    const handlers = [["confirm-export", () => done("export")], ["confirm-go", () => done("go")],
      ["confirm-cancel", () => done("cancel")]];
    for (const [id, f] of handlers) $(id).addEventListener("click", f);
    dialog.addEventListener("close", onClose);
    dialog.showModal();
    $("confirm-export").focus();
  });
}

/** Has this session recorded anything that an erase would lose (a run beyond t = 0)? */
export function hasRecord(app) {
  return (app.state?.t ?? 0) > 0 || app.chart.lastT > 0 || (app.sim?.t ?? 0) > 0;
}

/**
 * Run `erase` (which sends the message) after asking when there is a record; returns false when
 * the student cancelled. The notice says what happened to the old run.
 */
export async function guardErase(app, { title, text, verb, erase, done }) {
  if (!hasRecord(app)) {
    erase();
    return true;
  }
  const answer = await confirmLoss({ title, text, verb });
  if (answer === "cancel") return false;
  let exported = null;
  if (answer === "export") {
    try {
      exported = await exportRun(app.session());
    } catch (err) {
      app.status.error(`Nothing was erased: ${err.message}`);
      return false;
    }
  }
  erase();
  app.status.notice(`${done}; ${exported ? `the previous run was exported as ${exported}` : "the previous run was not exported"}`);
  return true;
}
