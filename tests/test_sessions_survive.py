"""A server that lost a session to another lets its copy go (issue 13), with the real
redis-server and two real servers. (That a session resumes on another server after its own is
killed, with its configuration, state and history, is tests/test_deploy.py, through HAProxy.)"""

from __future__ import annotations

import time

import pytest

from tests._services import redis_server
from tests.conftest import LabClient
from vcl.launch import launch


@pytest.fixture(scope="module")
def redis_url():
    with redis_server() as url:
        yield url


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
