"""A websocket client on a bare socket, for tests that need what a library hides.

The `websockets` client reads in a background thread, so a "client that never reads" built on it
would pile the server's answers up in the test process instead of in the server's queues. This
one reads only when asked: its kernel receive buffer fills, and the server has to cope. Also the
server's process id (from its listening port) and its resident memory, for memory tests.
"""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

__all__ = ["RawSocket", "server_pid", "rss_bytes"]


class RawSocket:
    """A websocket opened by hand: ``send`` masked text frames, ``recv`` when the test wants.

    Parameters
    ----------
    base_url
        ``http://host:port`` of the server.
    origin
        The Origin header (None: none sent).
    headers
        Extra request header lines (``"Name: value"``).
    rcvbuf
        The socket's receive buffer in bytes (small: the server's writes block sooner).
    """

    def __init__(self, base_url: str, origin: str | None = None,
                 headers: list[str] | None = None, rcvbuf: int | None = None,
                 timeout: float = 10.0) -> None:
        u = urlsplit(base_url)
        assert u.hostname is not None and u.port is not None
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        if rcvbuf is not None:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        self.sock.settimeout(timeout)
        self.sock.connect((u.hostname, u.port))
        key = base64.b64encode(os.urandom(16)).decode()
        lines = ["GET /ws HTTP/1.1", f"Host: {u.hostname}:{u.port}", "Upgrade: websocket",
                 "Connection: Upgrade", f"Sec-WebSocket-Key: {key}",
                 "Sec-WebSocket-Version: 13"]
        if origin is not None:
            lines.append(f"Origin: {origin}")
        lines += headers or []
        self.sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        self._buf = b""
        head = self._read_until(b"\r\n\r\n")
        self.status = int(head.split(b" ", 2)[1])
        self.response_head = head.decode("latin-1")

    def _read_until(self, marker: bytes) -> bytes:
        while marker not in self._buf:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError(f"closed by the server before {marker!r}")
            self._buf += chunk
        head, _, self._buf = self._buf.partition(marker)
        return head

    def _read(self, n: int) -> bytes:
        while len(self._buf) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("closed by the server")
            self._buf += chunk
        out, self._buf = self._buf[:n], self._buf[n:]
        return out

    def send(self, payload: str | bytes | dict[str, Any], opcode: int = 1) -> None:
        """One masked frame (text by default), as the protocol requires of a client."""
        if isinstance(payload, dict):
            payload = json.dumps(payload)
        data = payload.encode() if isinstance(payload, str) else payload
        n = len(data)
        head = bytes([0x80 | opcode])
        if n < 126:
            head += bytes([0x80 | n])
        elif n < 1 << 16:
            head += bytes([0x80 | 126]) + struct.pack("!H", n)
        else:
            head += bytes([0x80 | 127]) + struct.pack("!Q", n)
        mask = os.urandom(4)
        key = (mask * (n // 4 + 1))[:n]
        masked = (int.from_bytes(data, "big") ^ int.from_bytes(key, "big")).to_bytes(n, "big")
        self.sock.sendall(head + mask + masked)

    def recv(self) -> tuple[int, bytes]:
        """The next frame: ``(opcode, payload)`` (1 text, 8 close)."""
        b0, b1 = self._read(2)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack("!H", self._read(2))[0]
        elif n == 127:
            n = struct.unpack("!Q", self._read(8))[0]
        return b0 & 0x0F, self._read(n)

    def recv_json(self) -> dict[str, Any]:
        """The next text message as JSON (close frames raise ConnectionError)."""
        while True:
            op, data = self.recv()
            if op == 8:
                code = struct.unpack("!H", data[:2])[0] if len(data) >= 2 else None
                raise ConnectionError(f"closed by the server with code {code}: "
                                      f"{data[2:].decode(errors='replace')}")
            if op == 1:
                return json.loads(data)

    def close(self) -> None:
        self.sock.close()


def server_pid(port: int) -> int:
    """The process listening on 127.0.0.1:``port`` (Linux: /proc/net/tcp, then the fds)."""
    inode = None
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        fields = line.split()
        local, state = fields[1], fields[3]
        if state == "0A" and int(local.split(":")[1], 16) == port:  # 0A: LISTEN
            inode = fields[9]
            break
    if inode is None:
        raise LookupError(f"nothing listens on port {port}")
    target = f"socket:[{inode}]"
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            for fd in (proc / "fd").iterdir():
                if os.readlink(fd) == target:
                    return int(proc.name)
        except OSError:
            continue
    raise LookupError(f"no process of this user holds the socket of port {port}")


def rss_bytes(pid: int) -> int:
    """Resident memory of ``pid`` (VmRSS of /proc/PID/status)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise LookupError(f"no VmRSS for process {pid}")
