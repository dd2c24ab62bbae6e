"""Sessions that survive their worker (issue 13), with the real redis-server and two real
servers: a reload reaches its session on another server, with its configuration, its state
and its history up to the last checkpoint, and a server that lost a session lets it go."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests._services import redis_server
from tests.conftest import LabClient
from vcl.launch import launch


@pytest.fixture(scope="module")
def redis_url():
    with redis_server() as url:
        yield url


def _rows(messages: list[dict]) -> tuple[list[str], np.ndarray]:
    frames = [m for m in messages if m["type"] == "frame"]
    cols = frames[-1]["columns"]
    return cols, np.array([r for f in frames for r in f["rows"]], dtype=float)


def test_a_session_resumes_on_another_server_after_its_own_is_killed(redis_url):
    args = ["--redis", redis_url]
    with launch(args=args) as a, launch(args=args) as b:
        c = LabClient(a.url)
        sid = c.session
        c.request({"type": "set_params", "target": "controller", "values": {"Kc": 7.5}})
        c.request({"type": "set_setpoint", "value": 3.0})
        c.request({"type": "set_mode", "mode": "auto"})
        c.request({"type": "run"})
        c.collect(2.5)
        st = c.request({"type": "stop"})
        time.sleep(1.6)  # one checkpoint after the stop
        cols, before = _rows(c.messages)
        c.close()
        a.proc.kill()  # the worker dies: no goodbye, no last checkpoint
        a.proc.wait(10)

        r = LabClient(b.url, session=sid)
        assert r.welcome["resumed"] and r.session == sid
        state = r.welcome["state"]
        assert state["mode"] == "auto" and state["controller_params"]["Kc"] == 7.5
        assert state["t"] == pytest.approx(st["t"], abs=1e-9)
        hist = r.wait("history")
        got = np.array(hist["rows"], dtype=float)
        assert hist["columns"] == cols
        n = len(before)
        assert len(got) == n
        np.testing.assert_array_equal(np.isnan(got), np.isnan(before))
        np.testing.assert_allclose(np.nan_to_num(got), np.nan_to_num(before), atol=1e-12)
        notice = r.wait("notice")
        assert "restored by another server" in notice["message"]
        # And it runs on from where it was, with its configuration.
        r.request({"type": "run"})
        r.wait("frame", where=lambda f: f["rows"] and f["rows"][-1][0] > st["t"] + 0.2)
        r.close()


def test_the_server_that_lost_a_session_to_another_lets_its_copy_go(redis_url):
    args = ["--redis", redis_url]
    with launch(args=args) as a, launch(args=args) as b:
        c = LabClient(a.url)
        sid = c.session
        c.request({"type": "run"})
        c.collect(1.5)  # at least one checkpoint on a
        c.close()
        r = LabClient(b.url, session=sid)  # the student's reload reached b
        assert r.welcome["resumed"]
        deadline = time.monotonic() + 10
        while "moved to another worker" not in a.output():
            assert time.monotonic() < deadline, a.output()[-2000:]
            time.sleep(0.2)
        r.close()
