"""Real services for the tests that need them: redis-server and HAProxy from Debian.

Each starts on a free loopback port in a temporary folder and is stopped when the block ends.
A test that needs one is skipped with the apt package to install when the binary is missing,
except where ``VCL_REQUIRE_SERVICES`` is set (`.ci/run` installs both and sets it): there a
missing service fails the test.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

__all__ = ["free_port", "redis_server", "haproxy", "need"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def need(binary: str, package: str) -> str:
    path = shutil.which(binary) or (f"/usr/sbin/{binary}" if Path(f"/usr/sbin/{binary}").exists()
                                    else None)
    if path is None:
        why = f"{binary} is not installed (apt-get install {package})"
        if os.environ.get("VCL_REQUIRE_SERVICES"):
            pytest.fail(why)
        pytest.skip(why)
    return path


@contextlib.contextmanager
def _serving(proc: subprocess.Popen, port: int, what: str, timeout: float = 10.0
             ) -> Iterator[None]:
    """Wait until ``proc`` listens on ``port``; stop it when the block ends."""
    try:
        deadline = time.monotonic() + timeout
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"{what} exited with {proc.returncode}")
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port),
                                                                        0.2):
                break
            if time.monotonic() > deadline:
                raise RuntimeError(f"{what} did not listen on {port} within {timeout} s")
            time.sleep(0.05)
        yield
    finally:
        proc.terminate()
        proc.wait(10)


@contextlib.contextmanager
def redis_server() -> Iterator[str]:
    """A fresh redis-server (no persistence); yields its URL."""
    binary = need("redis-server", "redis-server")
    port = free_port()
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.Popen([binary, "--port", str(port), "--bind", "127.0.0.1",
                                 "--save", "", "--appendonly", "no", "--dir", tmp],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        with _serving(proc, port, "redis-server"):
            yield f"redis://127.0.0.1:{port}/0"


@contextlib.contextmanager
def haproxy(servers: list[str]) -> Iterator[str]:
    """HAProxy on a free port in front of ``servers`` (HOST:PORT each), with the configuration
    `vcl haproxy` prints; yields its base URL."""
    need("haproxy", "haproxy")
    from vcl.cluster.haproxy import render_config, start_haproxy

    port = free_port()
    with tempfile.TemporaryDirectory() as tmp:
        proc = start_haproxy(render_config(f"127.0.0.1:{port}", servers), Path(tmp))
        with _serving(proc, port, "haproxy"):
            yield f"http://127.0.0.1:{port}"
