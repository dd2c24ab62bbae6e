"""More than one server behind HAProxy (issue 13, docs/deploy.md), with the real redis-server,
HAProxy and `vcl serve` processes on loopback ports: a session opened through the proxy is
resumed on the other server, with its history, after the server that holds it is killed; and
`vcl serve --workers 2` runs two workers behind HAProxy and starts one again when it dies."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request

import numpy as np
import pytest

from tests._services import free_port, haproxy, need, redis_server
from tests.conftest import ROOT, LabClient
from vcl.launch import launch


@pytest.fixture(scope="module")
def redis_url():
    with redis_server() as url:
        yield url


def _connect(url: str, session: str | None = None, timeout: float = 20.0) -> LabClient:
    """A client through the proxy; while HAProxy has not yet seen a server die, a connection
    may land on it and fail: the browser's page retries, and so does this."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            return LabClient(url, session=session)
        except Exception:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


def _holder(redis_url: str, sid: str) -> int:
    """The pid of the worker that owns the session (its Redis owner key, ``host:pid``)."""
    import asyncio

    from vcl.sessions.store import SessionStore

    async def owner() -> str | None:
        store = SessionStore(redis_url, ttl=60)
        try:
            return await store.owner(sid)
        finally:
            await store.close()

    name = asyncio.run(owner())
    assert name is not None, "the session was never checkpointed"
    return int(name.rsplit(":", 1)[1])


def _history(c: LabClient) -> np.ndarray:
    frames = [m for m in c.messages if m["type"] == "frame"]
    return np.array([r for f in frames for r in f["rows"]], dtype=float)


def test_a_session_behind_haproxy_survives_the_server_that_held_it(redis_url):
    args = ["--redis", redis_url]
    with launch(args=args) as a, launch(args=args) as b:
        servers = [s.url.removeprefix("http://") for s in (a, b)]
        with haproxy(servers) as url:
            c = _connect(url)
            sid = c.session
            c.request({"type": "set_params", "target": "controller", "values": {"Kc": 7.5}})
            c.request({"type": "set_setpoint", "value": 2.0})
            c.request({"type": "set_mode", "mode": "auto"})
            c.request({"type": "run"})
            c.collect(2.0)
            st = c.request({"type": "stop"})
            time.sleep(1.6)  # a checkpoint after the stop
            before = _history(c)
            c.close()
            pid = _holder(redis_url, sid)
            dead, alive = (a, b) if a.proc.pid == pid else (b, a)
            assert dead.proc.pid == pid
            dead.proc.kill()
            dead.proc.wait(10)

            r = _connect(url, session=sid)
            assert r.welcome["resumed"], "the session did not come back on the other server"
            assert _holder(redis_url, sid) == alive.proc.pid
            state = r.welcome["state"]
            assert state["t"] == pytest.approx(st["t"], abs=1e-9)
            assert state["mode"] == "auto" and state["controller_params"]["Kc"] == 7.5
            got = np.array(r.wait("history")["rows"], dtype=float)
            assert got.shape == before.shape
            np.testing.assert_allclose(np.nan_to_num(got), np.nan_to_num(before), atol=1e-12)
            assert "restored by another server" in r.wait("notice")["message"]
            r.request({"type": "run"})  # and it runs on from where it was
            r.wait("frame", where=lambda f: f["rows"] and f["rows"][-1][0] > st["t"] + 0.2)
            r.close()


def test_vcl_serve_workers_runs_two_behind_haproxy_and_restarts_one_that_dies(redis_url):
    need("haproxy", "haproxy")
    port = free_port()
    with tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(
            [sys.executable, "-m", "vcl.cli", "serve", "--workers", "2", "--host", "127.0.0.1",
             "--port", str(port), "--redis", redis_url],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=err, text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"})
        try:
            line = proc.stdout.readline()  # type: ignore[union-attr]
            assert "2 workers behind HAProxy" in line, line
            url = re.search(r"(http://\S+)", line).group(1)  # type: ignore[union-attr]
            pids = set()
            for _ in range(6):  # leastconn spreads new clients over both workers
                c = _connect(url)
                c.request({"type": "run"})
                c.collect(1.3)
                pids.add(_holder(redis_url, c.session))
                c.close()
            assert len(pids) == 2, "every session went to one worker"
            os.kill(pids.pop(), signal.SIGKILL)
            deadline = time.monotonic() + 30
            while "starting it again" not in (err.seek(0) or err.read()):
                assert time.monotonic() < deadline, err.read()[-2000:]
                time.sleep(0.2)
            with urllib.request.urlopen(url + "/api/health", timeout=5) as resp:
                assert resp.status == 200
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(30)
        assert proc.returncode == 0


def test_a_lecture_is_followed_and_forked_from_another_server(redis_url):
    """The instructor broadcasts on one server; a student whose page reached the other follows
    it live (the same frames), the instructor counts that follower, and the student's Fork
    there starts from the lecture's latest checkpoint."""
    token = "lecture-token-for-the-test"
    args, env = ["--redis", redis_url], {"VCL_INSTRUCTOR_TOKEN": token}
    with launch(args=args, env=env) as a, launch(args=args, env=env) as b:
        teacher = LabClient(a.url, instructor=token)
        teacher.request({"type": "set_setpoint", "value": 4.0})
        teacher.request({"type": "set_mode", "mode": "auto"})
        code = teacher.request({"type": "broadcast", "on": True}, kind="broadcast")["code"]
        teacher.request({"type": "run"})
        teacher.collect(2.0)  # a checkpoint and a registration of the lecture
        student = LabClient(b.url, follow=code)
        assert student.welcome["following"] == code
        assert student.welcome["session"] == f"lecture-{code}"  # never the instructor's id
        student.collect(1.5)
        teacher.collect(0.5)  # what the instructor's page got meanwhile
        seen = {f["t"]: f["rows"] for f in student.frames()}
        sent = {f["t"]: f["rows"] for f in teacher.frames()}
        common = sorted(set(seen) & set(sent))
        assert len(common) > 10, "the follower on the other server got none of the frames"
        assert all(seen[t] == sent[t] for t in common)
        counted = [m for m in teacher.messages if m["type"] == "broadcast" and m["followers"]]
        if not counted:  # the instructor hears of the follower at the next round (1 s)
            counted = [teacher.wait("broadcast", timeout=5, where=lambda m: m["followers"])]
        assert counted[-1]["followers"] == 1
        fork = student.request({"type": "fork"}, kind="welcome")
        assert fork["forked"] and fork["session"] != teacher.session
        assert fork["state"]["mode"] == "auto"
        assert fork["state"]["t"] > 1.0  # from the checkpoint, not from the start
        teacher.close()
        student.close()
