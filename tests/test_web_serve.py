"""`vcl serve` as an instructor runs it (issue 13): back on its port at once after a kill, and
the host and port taken from VCL_HOST / VCL_PORT when no option names them."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager

from conftest import ROOT, LabClient

_URL = re.compile(r"VCL is running at (http://\S+)")
# The `vcl` command as installed, but importing this checkout (cwd) like the other server tests.
VCL = [sys.executable, "-c", "import sys; from vcl.cli import main; sys.exit(main())"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def _vcl_serve(args: list[str], env: dict[str, str] | None = None,
               timeout: float = 60) -> Iterator[tuple[subprocess.Popen, str]]:
    """``vcl serve ARGS``: the process and the URL of its banner (AssertionError without one)."""
    full_env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen([*VCL, "serve", *args], cwd=ROOT, env=full_env, stdout=out,
                                stderr=err, text=True)
        try:
            deadline = time.monotonic() + timeout
            while not (m := _URL.search(out.seek(0) or out.read())):
                if proc.poll() is not None or time.monotonic() > deadline:
                    err.seek(0)
                    raise AssertionError(f"vcl serve {' '.join(args)} did not start (exit "
                                         f"{proc.poll()}): {err.read()[-1500:]}")
                time.sleep(0.05)
            yield proc, m.group(1)
        finally:
            if proc.poll() is None:
                proc.terminate()
                proc.wait(10)


def test_serve_restarts_on_its_port_at_once_after_a_kill() -> None:
    port = _free_port()
    with _vcl_serve(["--port", str(port)]) as (proc, url):
        client = LabClient(url)  # an open connection: the kill leaves it in TIME_WAIT
        client.request({"type": "run"})
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        client.close()
    start = time.monotonic()
    with _vcl_serve(["--port", str(port)], timeout=20) as (_, url):
        took = time.monotonic() - start
        assert url.endswith(f":{port}")
        client = LabClient(url)
        assert client.welcome["type"] == "welcome"
        client.close()
    assert took < 15, f"the restart took {took:.1f} s"


def test_serve_takes_host_and_port_from_the_environment() -> None:
    port = _free_port()
    with _vcl_serve([], env={"VCL_HOST": "127.0.0.1", "VCL_PORT": str(port),
                             "VCL_GRACE_PERIOD": "7"}) as (_, url):
        assert url == f"http://127.0.0.1:{port}"
        client = LabClient(url)
        assert client.welcome["catalog"]["limits"]["grace_period"] == 7
        client.close()


def test_an_option_beats_the_environment() -> None:
    port = _free_port()
    with _vcl_serve(["--port", str(port)], env={"VCL_PORT": "1"}) as (_, url):
        assert url.endswith(f":{port}")


def test_python_m_server_takes_the_port_from_the_environment_too() -> None:
    port = _free_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "VCL_PORT": str(port)}
    with tempfile.TemporaryFile("w+") as out:
        proc = subprocess.Popen([sys.executable, "-m", "vcl.web.server"], cwd=ROOT, env=env,
                                stdout=out, stderr=subprocess.DEVNULL, text=True)
        try:
            deadline = time.monotonic() + 60
            while not _URL.search(out.seek(0) or out.read()) and time.monotonic() < deadline:
                time.sleep(0.05)
            out.seek(0)
            assert f"127.0.0.1:{port}" in out.read()
        finally:
            proc.terminate()
            proc.wait(10)
