"""The websocket at /ws: one connection, one session (docs/protocol.md).

The connection reads messages, checks the size and rate limits, validates each with
`vcl.protocol.parse_inbound` and hands it to its `Session`; every failure becomes an "error"
message naming the field, and the session goes on. Outbound messages go through one queue and
one writer task, so the pacing task never waits on a slow client.

The queue is bounded in bytes (``settings.send_queue_bytes``): past the limit frames are dropped
(the samples stay in the session's history) and the connection stops reading requests until the
client has taken what is queued, so a client that asks and never reads holds at most the limit
plus one answer, however long it goes on.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging

import orjson
from fastapi import APIRouter, WebSocket
from starlette.websockets import WebSocketState

from .. import messages as msgs
from ..labs import FREE, Lab
from ..protocol import Hello, ProtocolError, parse_inbound
from ..sessions import HANDLED_ERRORS, Session, SessionLimit, SessionManager, describe_error, dumps
from ..settings import Settings
from .deps import CatalogDep, ManagerDep, SettingsDep
from .lecture import follow
from .limits import TokenBucket
from .security import origin_allowed

__all__ = ["router", "Connection"]

log = logging.getLogger("vcl.web")
router = APIRouter()

#: Close code for a connection replaced by the same session in another tab.
REPLACED = 4000
#: Close code for a connection that did not say hello within ``settings.hello_timeout``.
HELLO_TIMEOUT = 4408
#: Close code of a full server (RFC 6455's "try again later").
TRY_AGAIN_LATER = 1013


def _request_type(raw: str | bytes) -> str | None:
    """The ``type`` of a message that failed, when it can be read (for the error's "request")."""
    try:
        obj = orjson.loads(raw)  # depth-limited (1024): a deep message is an error, not a crash
    except (ValueError, TypeError, RecursionError):
        return None
    t = obj.get("type") if isinstance(obj, dict) else None
    return t if isinstance(t, str) and len(t) <= 64 else None


def _size(text: str) -> int:
    # orjson's JSON is ASCII unless a string holds other characters; isascii() costs nothing.
    return len(text) if text.isascii() else len(text.encode("utf-8"))


#: What `Connection.queued_frames` reports while the queue is over its byte limit: more than any
#: frame count the session accepts, so it does not even build the frame.
FULL = 1 << 30


class Connection:
    """One websocket: limits, the outbound queue and its writer."""

    def __init__(self, ws: WebSocket, settings: Settings) -> None:
        self.ws = ws
        self.settings = settings
        self.bucket = TokenBucket(settings.rate, settings.burst)
        self.queue: asyncio.Queue[tuple[str, bool, int]] = asyncio.Queue()
        self.frames = 0
        self.queued_bytes = 0
        self.dropped_frames = 0
        self._room = asyncio.Event()
        self._room.set()
        self.refused = 0
        self._last_refusal = -1e9
        self.closing = False
        self.close_code = 1000  # what the connection is closed with when the handler ends

    # -- outbound ------------------------------------------------------------------------------
    def put(self, text: str, is_frame: bool = False) -> None:
        """Queue ``text``; a frame is dropped when the queue holds its byte limit already."""
        if self.closing:
            return
        size = _size(text)
        limit = self.settings.send_queue_bytes
        if is_frame:
            if self.queued_bytes + size > limit:
                self.dropped_frames += 1
                return
            self.frames += 1
        self.queued_bytes += size
        if self.queued_bytes > limit:
            self._room.clear()
        self.queue.put_nowait((text, is_frame, size))

    def queued_frames(self) -> int:
        if self.queued_bytes > self.settings.send_queue_bytes:
            return FULL
        return self.frames

    async def room(self) -> None:
        """Wait until the queue is under its byte limit (or the writer has stopped)."""
        await self._room.wait()

    def send(self, msg: msgs.BaseModel) -> None:
        """Queue an outbound message (a `vcl.messages` model)."""
        self.put(dumps(msg))

    def error(self, field: str, message: str, request: str | None) -> None:
        self.send(msgs.Error(field=field, message=message, request=request))

    async def writer(self) -> None:
        try:
            while True:
                text, is_frame, size = await self.queue.get()
                try:
                    if text == "":
                        with contextlib.suppress(Exception):
                            await self.ws.close(code=REPLACED, reason="session opened elsewhere")
                        return
                    try:
                        await self.ws.send_text(text)
                    except Exception:
                        return  # the client went away; the reader sees the disconnect
                finally:
                    self.queue.task_done()
                    if is_frame:
                        self.frames -= 1
                    self.queued_bytes -= size
                    if self.queued_bytes <= self.settings.send_queue_bytes:
                        self._room.set()
        finally:
            # Nothing more will be sent: the reader must not wait for room that never comes.
            self.closing = True
            self._room.set()

    async def flush(self, timeout: float = 1.0) -> None:
        """Wait until the writer has sent what is queued (bounded: the client may be gone)."""
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self.queue.join(), timeout)

    def kick(self) -> None:
        """Close after what is queued (the session moved to another tab)."""
        self.put("")
        self.closing = True

    # -- inbound ---------------------------------------------------------------------------
    async def receive(self) -> str | bytes | None:
        """The next message's text, or None when the client has gone."""
        msg = await self.ws.receive()
        if msg["type"] == "websocket.disconnect":
            return None
        return msg.get("text") if msg.get("text") is not None else msg.get("bytes", b"")

    def admit(self, raw: str | bytes) -> bool:
        """Size and rate limits; a refused message gets an error (at most two a second)."""
        size = len(raw) if isinstance(raw, bytes) else len(raw.encode("utf-8"))
        if size > self.settings.max_message_bytes:
            self.error("message", f"message too long: {size} bytes (the limit is "
                       f"{self.settings.max_message_bytes}); it was refused", None)
            return False
        if not self.bucket.take():
            self.refused += 1
            now = asyncio.get_running_loop().time()
            if now - self._last_refusal > 0.5:
                self._last_refusal = now
                self.error("message", f"too many messages: the limit is {self.settings.rate:g} "
                           f"a second (bursts of {self.settings.burst}); {self.refused} "
                           "refused so far", None)
            return False
        return True

    def parse(self, raw: str | bytes) -> object | None:
        try:
            return parse_inbound(raw)
        except ProtocolError as exc:
            self.error(exc.field, exc.message, _request_type(raw))
            return None

    async def next_message(self) -> object | None:
        """The next valid inbound message; None when the client has gone or the connection
        closes. A message over the limits or malformed is answered with an error and skipped;
        a client that does not read its answers is not read either (`room`)."""
        while not self.closing:
            await self.room()
            if self.closing:
                break
            raw = await self.receive()
            if raw is None:
                break
            if self.admit(raw):
                msg = self.parse(raw)
                if msg is not None:
                    return msg
        return None


async def _hello(conn: Connection) -> Hello | None:
    """The client's hello; None when it left first. Anything else gets an error."""
    while (msg := await conn.next_message()) is not None:
        if isinstance(msg, Hello):
            return msg
        conn.error("type", "the first message must be hello", getattr(msg, "type", None))
    return None


async def _lab_of(conn: Connection, manager: SessionManager, hello: Hello) -> Lab | None:
    """The lab a hello asks for (its file's present version); None after an error reply."""
    if manager.labs is None:
        if hello.lab in (None, FREE):
            return manager.default_lab
        problem = f"this server serves no lab {hello.lab!r}: its lab is at /"
    elif hello.lab is None:
        problem = "this server serves several labs: open one from its start page"
    else:
        # A lookup may read and check a changed file: in a worker, not on the loop.
        lab = await asyncio.get_running_loop().run_in_executor(
            manager.workers.threads, manager.labs.get, hello.lab)
        if lab is not None:
            return lab
        problem = f"there is no lab {hello.lab!r} (or its file has a problem: see the start page)"
    conn.send(msgs.Error(field="lab", message=problem, request="hello"))
    return None


async def _handshake(conn: Connection, manager: SessionManager, catalog: dict) -> Session | None:
    """Wait for hello; create or resume the session and send the welcome."""
    timeout = conn.settings.hello_timeout
    try:
        # One deadline for the whole handshake: messages that are not hello do not extend it.
        async with asyncio.timeout(timeout):
            msg = await _hello(conn)
    except TimeoutError:
        conn.error("type", f"no hello within {timeout:g} s; the connection is closed", None)
        conn.close_code = HELLO_TIMEOUT
        return None
    if msg is None:
        return None
    if msg.follow is not None:  # a lecture's follower: read-only until it forks
        return await follow(conn, manager, catalog, msg.follow)
    lab = await _lab_of(conn, manager, msg)
    if lab is None:
        return None
    # A session of another lab (the same tab opened another lab's address) is not resumed here.
    earlier = manager.get(msg.session) if msg.session else None
    same_lab = earlier is not None and earlier.lab.name == lab.name
    session = manager.resume(msg.session) if same_lab else None
    if session is None and earlier is None and msg.session:
        session = await manager.bring_back(msg.session, lab)  # saved by another worker
    resumed = session is not None
    if session is None:
        try:
            session = manager.create(lab, msg.name)
        except SessionLimit as exc:
            conn.send(msgs.Error(field="session", message=str(exc), request="hello",
                                 retry_after=round(manager.retry_after(), 1)))
            conn.close_code = TRY_AGAIN_LATER
            return None
        if msg.session:
            conn.send(msgs.Notice(message="the previous session has expired; a new one was "
                                  "started"))
    if manager.is_instructor(msg.instructor):
        session.instructor = True
    elif msg.instructor is not None:
        conn.send(msgs.Error(field="instructor", message="this is not the instructor link of "
                             "this server (vcl serve prints it): the page opens as a student's",
                             request="hello"))
    session.attach(conn.put, conn.queued_frames, conn.kick)
    conn.send(msgs.Welcome(session=session.id, resumed=resumed, catalog=catalog,
                           state=session.state(), lab=session.lab.summary(session.student),
                           instructor=session.instructor))
    broadcast = manager.broadcast_of(session)
    if broadcast is not None:  # the instructor's page came back: its broadcast goes on
        broadcast.tell_owner()
    if resumed:
        session.send(session.history_message("resume"))
        if session.restored_notice is not None:  # how much of the run its old worker lost
            session.send(session.restored_notice)
            session.restored_notice = None
    session.request_analysis(delay=0.0)
    return session


@router.websocket("/ws")
async def websocket(
    ws: WebSocket, manager: ManagerDep, settings: SettingsDep, catalog: CatalogDep
) -> None:
    origin = ws.headers.get("origin")
    if not origin_allowed(origin, ws.headers.get("host"), settings.allowed_origins):
        # Another site's page: refused before the handshake completes (the browser sees 403).
        log.warning("websocket from origin %r refused (not this server's page; allowed_origins "
                    "lists others)", origin[:200] if origin else origin)
        await ws.close(code=1008)
        return
    await ws.accept()
    conn = Connection(ws, settings)
    writer = asyncio.create_task(conn.writer())
    session: Session | None = None
    try:
        session = await _handshake(conn, manager, catalog)
        while session is not None and (msg := await conn.next_message()) is not None:
            try:
                await session.handle(msg)
            except HANDLED_ERRORS as exc:
                field, message = describe_error(exc)
                session.error(field, message, msg.type)
            except Exception as exc:  # a bug in a module: report it, keep the session
                log.exception("session %s: %s failed", session.tag, msg.type)
                session.error("message", f"{msg.type} failed: {exc}", msg.type)
    except Exception:
        log.exception("websocket failed")
    finally:
        if session is not None and session.detach(conn.put):
            manager.release(session)
        if not conn.closing and not writer.done():
            await conn.flush()  # e.g. the error that explains why the session was refused
        conn.closing = True
        writer.cancel()
        with contextlib.suppress(Exception):
            if ws.client_state == WebSocketState.CONNECTED:
                await ws.close(code=conn.close_code)
