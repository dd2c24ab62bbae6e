// The websocket link to this tab's session (docs/protocol.md).
// Every inbound message is re-dispatched as a DOM event "vcl:<type>" so that any script
// (the analysis tab, a plant's animation) can listen without knowing about the socket.

// The page's lab (templates/index.html, body data-lab) and the name typed on the start page
// (?student=...): both go with the hello. One session per lab and tab.
const LAB = document.body?.dataset.lab || "free";
const STUDENT = new URLSearchParams(location.search).get("student")?.trim().slice(0, 64) || null;
const SESSION_KEY = LAB === "free" ? "vcl.session" : `vcl.session.${LAB}`;
// The instructor's link (/?instructor=TOKEN) and a lecture's follower page (body data-follow).
const INSTRUCTOR = new URLSearchParams(location.search).get("instructor") || null;
let FOLLOW = document.body?.dataset.follow || null;

// Close code of a connection whose session was opened in another tab (docs/protocol.md).
export const REPLACED_CODE = 4000;

/**
 * Open the socket, say hello (resuming this tab's session), and reconnect when it drops.
 *
 * When the session is taken by another tab (a notice with reason "replaced", or close code
 * 4000) the link stays closed, or the two tabs would take the session from each other forever:
 * ``onReplaced(message)`` is called and ``takeOver()`` reconnects on the user's demand.
 */
export function connect({ onStatus, onReplaced } = {}) {
  let ws = null;
  let queue = [];
  let retry = 0;
  let replaced = false;
  let timer = null;

  function stopForGood(message) {
    if (replaced) return;
    replaced = true;
    clearTimeout(timer);
    onStatus?.("replaced");
    onReplaced?.(message || "This session was opened in another tab or window.");
  }

  function url() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    return `${proto}//${location.host}/ws`;
  }

  function open() {
    ws = new WebSocket(url());
    onStatus?.("connecting");
    ws.addEventListener("open", () => {
      retry = 0;
      const hello = { type: "hello", session: FOLLOW ? null : sessionStorage.getItem(SESSION_KEY) };
      if (FOLLOW) hello.follow = FOLLOW; // read-only until Fork
      if (LAB !== "free") hello.lab = LAB;
      if (STUDENT) hello.name = STUDENT;
      if (INSTRUCTOR) hello.instructor = INSTRUCTOR;
      ws.send(JSON.stringify(hello));
      for (const m of queue) ws.send(m);
      queue = [];
      onStatus?.("connected");
    });
    ws.addEventListener("message", (ev) => {
      let msg;
      try {
        msg = JSON.parse(ev.data);
      } catch {
        return;
      }
      // A follower's welcome carries the lecture's code, not a session of its own; after Fork
      // the page has one, and a reconnection resumes it.
      if (msg.type === "welcome" && msg.session && !msg.following) {
        sessionStorage.setItem(SESSION_KEY, msg.session);
        FOLLOW = null;
      }
      if (msg.type === "notice" && msg.reason === "replaced") stopForGood(msg.message);
      document.dispatchEvent(new CustomEvent("vcl:" + msg.type, { detail: msg }));
    });
    ws.addEventListener("close", (ev) => {
      if (ev.code === REPLACED_CODE) stopForGood(ev.reason);
      if (replaced) return;
      onStatus?.("disconnected");
      // Back off, but come back quickly: a reload within the grace period resumes the session.
      const delay = Math.min(5000, 300 * 2 ** retry++);
      timer = setTimeout(open, delay);
    });
  }

  /** Send one message; queued while the socket is (re)connecting, dropped while replaced. */
  function send(obj) {
    if (replaced) return; // another tab has the session: nothing is sent until "Take over here"
    const text = JSON.stringify(obj);
    if (ws && ws.readyState === WebSocket.OPEN) ws.send(text);
    else queue.push(text);
  }

  /** Reconnect after a replacement: this tab takes the session back (the other one is told). */
  function takeOver() {
    if (!replaced) return;
    replaced = false;
    retry = 0;
    queue = [];
    open();
  }

  open();
  return { send, takeOver, session: () => sessionStorage.getItem(SESSION_KEY) };
}

/** Listen to one inbound message type. */
export function on(type, handler) {
  document.addEventListener("vcl:" + type, (ev) => handler(ev.detail));
}
