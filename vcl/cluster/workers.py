"""``vcl serve --workers N``: N worker processes behind HAProxy on one port.

Each worker is a whole ``vcl serve`` on a loopback port of its own; HAProxy listens on the
lab's address and sticks every browser to one worker (`vcl.cluster.haproxy`). A worker that
exits is started again on its port, and HAProxy's health check takes it back; with ``--redis``
its students' sessions come back on the other workers meanwhile. Stopping ``vcl serve`` (Ctrl-C,
SIGTERM) stops HAProxy and every worker.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Sequence
from pathlib import Path

from .haproxy import render_config, start_haproxy

__all__ = ["serve_workers", "worker_command"]

log = logging.getLogger("vcl.cluster")

#: Seconds a worker may take to answer its health check after it starts (it compiles the
#: default structure and checks every module first).
START_TIMEOUT = 120.0


def _free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _start(port: int, forwarded: Sequence[str]) -> subprocess.Popen:
    # A worker's banner and log go to stderr: stdout holds the one address of the lab.
    return subprocess.Popen(worker_command(port, forwarded), stdout=sys.stderr)


def worker_command(port: int, forwarded: Sequence[str]) -> list[str]:
    """The command of one worker: the server on a loopback ``port`` with the lab's options."""
    return [sys.executable, "-m", "vcl.web.server", "--host", "127.0.0.1", "--port", str(port),
            *forwarded]


def _healthy(port: int) -> bool:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/health", timeout=2) as r:
            return r.status == 200
    except OSError:
        return False


def _wait_healthy(procs: dict[int, subprocess.Popen], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    for port, proc in procs.items():
        while not _healthy(port):
            if proc.poll() is not None:
                raise RuntimeError(f"the worker on port {port} exited with {proc.returncode}")
            if time.monotonic() > deadline:
                raise RuntimeError(f"the worker on port {port} did not start within "
                                   f"{timeout:.0f} s")
            time.sleep(0.2)


def serve_workers(host: str, port: int, n: int, forwarded: Sequence[str],
                  redis: str | None) -> int:
    """Run ``n`` workers behind HAProxy on ``host:port`` until stopped; the exit status."""
    ports = [_free_port("127.0.0.1") for _ in range(n)]
    procs = {p: _start(p, forwarded) for p in ports}
    stopping = False

    def stop(signum: int, frame: object) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    proxy: subprocess.Popen | None = None
    with tempfile.TemporaryDirectory(prefix="vcl-haproxy-") as tmp:
        try:
            _wait_healthy(procs, START_TIMEOUT)
            bind = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
            config = render_config(bind, [f"127.0.0.1:{p}" for p in ports])
            proxy = start_haproxy(config, Path(tmp))
            shown = f"[{host}]" if ":" in host else host
            print(f"VCL is running at http://{shown}:{port} ({n} workers behind HAProxy)",
                  flush=True)
            if redis is None:
                print("vcl: without --redis, a worker that stops loses its sessions "
                      "(docs/deploy.md)", file=sys.stderr, flush=True)
            while not stopping:
                if proxy.poll() is not None:
                    print(f"vcl: haproxy exited with {proxy.returncode}", file=sys.stderr)
                    return 1
                for p, proc in procs.items():
                    if proc.poll() is not None and not stopping:
                        # Its port is its name in HAProxy: the health check takes it back.
                        print(f"vcl: the worker on port {p} exited with {proc.returncode}; "
                              "starting it again", file=sys.stderr, flush=True)
                        procs[p] = _start(p, forwarded)
                time.sleep(0.5)
            return 0
        except RuntimeError as exc:
            print(f"vcl: {exc}", file=sys.stderr)
            return 1
        finally:
            for proc in [*procs.values(), *([proxy] if proxy is not None else [])]:
                with contextlib.suppress(ProcessLookupError):
                    proc.terminate()
            for proc in [*procs.values(), *([proxy] if proxy is not None else [])]:
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    proc.kill()
