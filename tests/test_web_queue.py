"""The outbound queue is bounded in bytes: a client that asks and never reads cannot grow the
server (issue 13: +48 MB a second before), and frames are what it loses, never an answer."""

from __future__ import annotations

import time
from urllib.parse import urlsplit

from conftest import LabClient, start_server

from tests._raw_ws import RawSocket, rss_bytes, server_pid

HISTORY = {"type": "history", "t0": 0.0, "t1": 1e6, "max_points": 20000}


def test_a_client_that_never_reads_does_not_grow_the_server() -> None:
    with start_server() as url:
        pid = server_pid(urlsplit(url).port or 0)
        hog = RawSocket(url, rcvbuf=4096)
        assert hog.status == 101
        for msg in ({"type": "hello"}, {"type": "set_speed", "factor": 0}, {"type": "run"}):
            hog.send(msg)
        time.sleep(4)  # as fast as possible: tens of thousands of rows, answers of megabytes
        before = rss_bytes(pid)
        hog.sock.settimeout(0.5)
        sent, peak, blocked = 0, before, False
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            if not blocked:
                try:
                    hog.send(HISTORY)
                    sent += 1
                except TimeoutError:
                    blocked = True  # the server stopped reading; the kernel buffers are full
            peak = max(peak, rss_bytes(pid))
            time.sleep(0.02)
        growth = peak - before
        print(f"history requests sent {sent}, server RSS {before / 2**20:.0f} MB -> peak "
              f"{peak / 2**20:.0f} MB (+{growth / 2**20:.1f} MB in 10 s), blocked={blocked}")
        assert growth < 80 * 2**20, f"the server grew by {growth / 2**20:.0f} MB"
        # Meanwhile the server still serves an ordinary student.
        with_client = LabClient(url)
        try:
            with_client.request({"type": "run"})
            frame = with_client.wait("frame", timeout=5)
            assert frame["rows"]
        finally:
            with_client.close()
        hog.close()


def test_answers_are_not_dropped_when_frames_are() -> None:
    """A reader that falls behind, then reads: every answer arrives, only frames were lost."""
    with start_server(env={"VCL_SEND_QUEUE_BYTES": str(16 * 1024)}) as url:
        slow = RawSocket(url, rcvbuf=4096)
        slow.send({"type": "hello"})
        slow.send({"type": "set_speed", "factor": 0})
        slow.send({"type": "run"})
        time.sleep(2)
        for _ in range(5):
            slow.send(HISTORY)
        slow.send({"type": "ping"})
        time.sleep(2)  # not reading: frames pile up against the 16 KiB limit and are dropped
        kinds: list[str] = []
        slow.sock.settimeout(20)
        while "pong" not in kinds:
            kinds.append(slow.recv_json()["type"])
        assert kinds.count("history") == 5, kinds
        assert kinds.count("welcome") == 1
        slow.close()
