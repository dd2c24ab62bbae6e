"""Shared fixtures: the real server in a subprocess, and a real websocket client.

``live_server`` starts ``python -m vcl.web.server`` on a free 127.0.0.1 port (``--port 0``: the
server binds and prints the port it got, so two test runs never race for one) and yields its
base URL, e.g. ``http://127.0.0.1:40123``. Parametrise it indirectly for other plugin folders,
settings or locks::

    @pytest.mark.parametrize("live_server", [{"plugins": [PLUGINS / "good"],
                                              "args": ["--lock", "mode=manual"],
                                              "env": {"VCL_GRACE_PERIOD": "1"}}],
                             indirect=True)
    def test_something(live_server): ...

``start_server`` is the same as a context manager for a test that needs its own server, and
``LabClient`` (fixture ``lab``) is a websocket client that says hello and parses every message
with a JSON parser that rejects NaN and Infinity.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest
from websockets.sync.client import connect

from vcl.launch import launch
from vcl.messages import parse_outbound

ROOT = Path(__file__).resolve().parent.parent

# Servers started by the tests sign their exports with a secret of the tests' own, never the
# user's (vcl.labs.signing): set before any server starts, inherited by their processes.
os.environ.setdefault("VCL_SECRET_FILE", str(Path(tempfile.gettempdir()) / "vcl-tests-secret"))


@contextlib.contextmanager
def start_server(
    plugins: Sequence[Path | str] = (),
    args: Sequence[str] = (),
    env: dict[str, str] | None = None,
    timeout: float = 150.0,
) -> Iterator[str]:
    """Run the real server in a subprocess until the block ends; yield its base URL.

    The same launcher as the benchmarks' (`vcl.launch`)."""
    with launch(plugins, args, env, timeout, cwd=ROOT) as server:
        yield server.url


class _SharedServers:
    """The servers of `live_server`: one per set of options, started when a module first asks
    for it and kept until the test run ends.

    Every start imports the lab and compiles its default structure (4 to 10 s on a busy
    2-core machine); some thirty modules ask for the plain server alone. Sessions are private
    to their connection, so modules sharing a server do not see each other's runs; a test that
    needs a server of its own (its log, its slots, a kill) uses `start_server`.
    """

    def __init__(self) -> None:
        self._stack = contextlib.ExitStack()
        self._urls: dict[str, str] = {}

    def url(self, opts: dict[str, Any]) -> str:
        key = json.dumps(opts, sort_keys=True, default=str)
        if key not in self._urls:
            self._urls[key] = self._stack.enter_context(start_server(**opts))
        return self._urls[key]

    def close(self) -> None:
        self._stack.close()


@pytest.fixture(scope="session")
def _shared_servers() -> Iterator[_SharedServers]:
    servers = _SharedServers()
    try:
        yield servers
    finally:
        servers.close()


@pytest.fixture(scope="module")
def live_server(request: pytest.FixtureRequest, _shared_servers: _SharedServers) -> str:
    """Base URL of a real server for the tests of one module (see the module docstring),
    shared with the other modules that ask for the same options."""
    return _shared_servers.url(dict(getattr(request, "param", None) or {}))


def _reject_constant(name: str) -> float:
    raise ValueError(f"the server sent {name}, which is not JSON")


def strict_loads(text: str | bytes) -> Any:
    """json.loads that fails on NaN, Infinity and -Infinity."""
    return json.loads(text, parse_constant=_reject_constant)


class LabClient:
    """A websocket user of the lab: connects, says hello, keeps every message it receives.

    Parameters
    ----------
    base_url
        ``http://host:port`` of the server.
    session
        A session id to resume, or None for a new session.
    lab, name
        The lab to open (``/lab/NAME/`` of ``vcl serve --labs``) and the student's name.
    """

    def __init__(self, base_url: str, session: str | None = None, lab: str | None = None,
                 name: str | None = None, **hello_fields: Any) -> None:
        self.url = base_url.replace("http://", "ws://", 1) + "/ws"
        self._stack = contextlib.ExitStack()
        self.ws = self._stack.enter_context(connect(self.url, max_size=None, open_timeout=10))
        self.messages: list[dict[str, Any]] = []
        hello: dict[str, Any] = {"type": "hello", "session": session}
        if lab is not None:
            hello["lab"] = lab  # a lab of `vcl serve --labs DIR`
        if name is not None:
            hello["name"] = name
        hello.update(hello_fields)  # instructor=TOKEN, follow=CODE
        self.send(hello)
        self.welcome = self.wait("welcome")
        self.session: str = self.welcome["session"]

    def send(self, msg: dict[str, Any] | str | bytes) -> None:
        self.ws.send(msg if isinstance(msg, str | bytes) else json.dumps(msg))

    def recv(self, timeout: float = 5.0) -> dict[str, Any]:
        msg = strict_loads(self.ws.recv(timeout=timeout))
        # Every message the server sends is one of the typed outbound messages.
        parse_outbound(msg)
        self.messages.append(msg)
        return msg

    def wait(self, kind: str, timeout: float = 10.0,
             where: Callable[[dict[str, Any]], bool] | None = None) -> dict[str, Any]:
        """The next message of type ``kind`` (satisfying ``where``); others are kept too."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no {kind!r} message within {timeout} s")
            msg = self.recv(left)
            if msg.get("type") == kind and (where is None or where(msg)):
                return msg

    def collect(self, seconds: float) -> list[dict[str, Any]]:
        """Every message received in the next ``seconds``."""
        out = []
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            try:
                out.append(self.recv(left))
            except TimeoutError:
                break
        return out

    def request(self, msg: dict[str, Any], kind: str = "state",
                timeout: float = 10.0) -> dict[str, Any]:
        """Send ``msg`` and return the next reply of type ``kind`` (or raise on an error).

        A state that says the session is still preparing (a structure compiling in a worker)
        is not the answer yet: the one after it is.
        """
        self.send(msg)
        deadline = time.monotonic() + timeout
        while True:
            reply = self.recv(max(0.01, deadline - time.monotonic()))
            if reply["type"] == "error" and kind != "error":
                raise AssertionError(f"{msg} was refused: {reply}")
            if reply["type"] == "state" and reply.get("preparing") and kind == "state":
                continue
            if reply["type"] == kind:
                return reply

    def frames(self) -> list[dict[str, Any]]:
        return [m for m in self.messages if m.get("type") == "frame"]

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._stack.close()


@pytest.fixture
def lab() -> Iterator[Callable[..., LabClient]]:
    """Factory of `LabClient` connections, all closed after the test."""
    clients: list[LabClient] = []

    def make(base_url: str, session: str | None = None) -> LabClient:
        client = LabClient(base_url, session)
        clients.append(client)
        return client

    yield make
    for c in clients:
        c.close()
