"""Sockets and slots under abuse (issue 13): a silent socket is closed, a request head is
bounded, and a full server lends the slots of closed tabs to new students."""

from __future__ import annotations

import socket
import time
from urllib.parse import urlsplit

import pytest
from conftest import LabClient, start_server, strict_loads
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from tests._raw_ws import RawSocket


@pytest.fixture(scope="module")
def quick_server():
    with start_server(env={"VCL_HELLO_TIMEOUT": "1"}) as url:
        yield url


def _tcp(url: str) -> socket.socket:
    u = urlsplit(url)
    return socket.create_connection((u.hostname, u.port), timeout=10)


def _closed_within(sock: socket.socket, seconds: float) -> float:
    """Seconds until the server closes ``sock`` (reading and discarding what it sends)."""
    start = time.monotonic()
    sock.settimeout(seconds)
    while sock.recv(65536):
        pass
    return time.monotonic() - start


def test_a_websocket_without_hello_is_closed(quick_server: str) -> None:
    ws = RawSocket(quick_server)
    assert ws.status == 101
    start = time.monotonic()
    ws.send({"type": "ping"})  # not hello: an error, and the deadline does not move
    first = ws.recv_json()
    assert first["type"] == "error" and first["field"] == "type"
    second = ws.recv_json()
    assert second["type"] == "error" and "no hello within 1 s" in second["message"]
    with pytest.raises(ConnectionError, match="code 4408"):
        ws.recv_json()
    assert time.monotonic() - start < 3
    ws.close()


def test_a_hello_in_time_is_not_cut_off(quick_server: str) -> None:
    client = LabClient(quick_server)
    try:
        time.sleep(1.5)  # past the hello timeout: a session that said hello lives on
        assert client.request({"type": "ping"}, kind="pong")["type"] == "pong"
    finally:
        client.close()


@pytest.mark.parametrize("sent", [b"", b"GET / HTTP/1.1\r\nHost: x\r\n"],
                         ids=["nothing", "half a request"])
def test_a_socket_that_sends_no_request_is_closed(quick_server: str, sent: bytes) -> None:
    sock = _tcp(quick_server)
    sock.sendall(sent)
    assert _closed_within(sock, 5) < 3
    sock.close()


@pytest.mark.parametrize("head", [
    [f"X-Big: {'a' * (1 << 20)}"],
    [f"X-H{i}: v" for i in range(10_000)],
    [f"X-H{i}: {'v' * 100}" for i in range(120)],  # 13 KB: under the bytes, over the count
], ids=["1 MB header", "10,000 headers", "120 headers"])
def test_request_heads_are_bounded(quick_server: str, head: list[str]) -> None:
    sock = _tcp(quick_server)
    u = urlsplit(quick_server)
    request = "\r\n".join(["GET /api/catalog HTTP/1.1", f"Host: {u.netloc}", *head]) + "\r\n\r\n"
    with pytest.raises(OSError):  # the server may close before it has read everything
        sock.sendall(request.encode())
        raise OSError("sent whole")
    sock.settimeout(5)
    reply = b""
    try:
        while chunk := sock.recv(65536):
            reply += chunk
    except OSError:
        pass
    status = reply.split(b" ", 2)[1] if reply else b"(closed)"
    assert status in (b"400", b"431", b"(closed)"), reply[:200]
    sock.close()


def test_request_heads_are_bounded_on_the_websocket_too(quick_server: str) -> None:
    ws = RawSocket(quick_server, headers=[f"X-H{i}: {'v' * 100}" for i in range(120)])
    assert ws.status == 403
    ws.close()


def test_an_ordinary_request_passes(quick_server: str) -> None:
    sock = _tcp(quick_server)
    u = urlsplit(quick_server)
    sock.sendall(f"GET /api/catalog HTTP/1.1\r\nHost: {u.netloc}\r\n\r\n".encode())
    assert sock.recv(12) == b"HTTP/1.1 200"
    sock.close()


def _hello(url: str, session: str | None = None) -> tuple[list[dict], int | None]:
    """Messages until the welcome or the close, and the close code (None: still open)."""
    out: list[dict] = []
    with connect(url.replace("http", "ws", 1) + "/ws", open_timeout=10) as ws:
        ws.send(f'{{"type": "hello", "session": {"null" if session is None else repr(session)}}}'
                .replace("'", '"'))
        try:
            while True:
                out.append(strict_loads(ws.recv(timeout=10)))
                if out[-1]["type"] == "welcome":
                    return out, None
        except ConnectionClosed as exc:
            return out, exc.rcvd.code if exc.rcvd else None


def test_a_full_server_lends_the_slots_of_closed_tabs() -> None:
    env = {"VCL_MAX_SESSIONS": "2", "VCL_EVICT_AFTER": "2"}
    with start_server(env=env) as url:
        a, b = LabClient(url), LabClient(url)
        # Both tabs open: refused, with when to retry, and the close code for "try again later".
        msgs, code = _hello(url)
        assert code == 1013 and msgs[-1]["field"] == "session"
        assert msgs[-1]["retry_after"] == pytest.approx(2, abs=0.5)
        assert "try again in 2 s" in msgs[-1]["message"]
        a.close()
        closed_at = time.monotonic()
        time.sleep(0.3)
        msgs, code = _hello(url)  # a's tab closed only just now: its reload may come
        assert code == 1013
        assert 0.5 < msgs[-1]["retry_after"] <= 2
        time.sleep(max(0.0, 2.3 - (time.monotonic() - closed_at)))
        msgs, code = _hello(url)  # now a's slot goes to the newcomer
        assert code is None and msgs[-1]["type"] == "welcome"
        time.sleep(2.3)  # the newcomer's tab closed too; its slot frees for a's reload
        msgs, _ = _hello(url, a.session)
        assert msgs[-1]["type"] == "welcome" and not msgs[-1]["resumed"]  # a gave its slot up
        assert any("expired" in m.get("message", "") for m in msgs if m["type"] == "notice")
        b.close()


def test_a_closed_tab_keeps_its_session_while_the_server_has_room() -> None:
    with start_server(env={"VCL_MAX_SESSIONS": "3", "VCL_EVICT_AFTER": "0.5"}) as url:
        a = LabClient(url)
        sid = a.session
        a.close()
        time.sleep(1.5)  # past evict_after, well within the 60 s grace period
        again = LabClient(url, sid)
        assert again.welcome["resumed"] and again.session == sid
        again.close()
