"""Start a real ``vcl serve`` in a subprocess: the one launcher of the benchmarks and the tests.

The server binds port 0 and prints the port it got (``VCL is running at http://...``), so two
launches never race for a port; the launcher waits until the app answers, and the server's
output goes to files (an unread pipe fills up and then blocks the server).
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

__all__ = ["Launched", "launch"]

_URL = re.compile(r"VCL is running at (http://\S+)")


@dataclass
class Launched:
    """A running server: its base URL (``http://127.0.0.1:PORT``), process and output."""

    url: str
    proc: subprocess.Popen
    _out: IO[str]
    _err: IO[str]

    @property
    def ws_url(self) -> str:
        return self.url.replace("http://", "ws://", 1) + "/ws"

    def output(self) -> str:
        """Everything the server printed so far (stdout, then stderr: its log)."""
        self._out.seek(0)
        self._err.seek(0)
        return self._out.read() + self._err.read()


@contextlib.contextmanager
def launch(
    plugins: Sequence[Path | str] = (),
    args: Sequence[str] = (),
    env: Mapping[str, str] | None = None,
    timeout: float = 150.0,
    cwd: Path | str | None = None,
    workers: int = 1,
) -> Iterator[Launched]:
    """Run ``python -m vcl.web.server`` on a free loopback port until the block ends; with
    ``workers`` > 1, ``vcl serve --workers N`` (HAProxy in front, on a port chosen here)."""
    if workers > 1:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        cmd = [sys.executable, "-m", "vcl.cli", "serve", "--workers", str(workers),
               "--host", "127.0.0.1", "--port", str(port)]
    else:
        cmd = [sys.executable, "-m", "vcl.web.server", "--host", "127.0.0.1", "--port", "0"]
    for folder in plugins:
        cmd += ["--plugins", str(folder)]
    cmd += list(args)
    full_env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(cmd, cwd=cwd, env=full_env, stdout=out, stderr=err, text=True)
        try:
            try:
                url = _wait_for_url(proc, out, err, timeout)
            except _Hung as hung:
                # Seen twice in 700-test runs: a server that started and never answered. Its
                # threads' stacks (faulthandler, SIGUSR1) go to stderr for the next engineer,
                # and one more server is started in its place.
                print(f"vcl.launch: {hung}; a new server is started", file=sys.stderr)
                proc.kill()
                proc.wait(10)
                out.seek(0)
                out.truncate()
                proc = subprocess.Popen(cmd, cwd=cwd, env=full_env, stdout=out, stderr=err,
                                        text=True)
                url = _wait_for_url(proc, out, err, timeout)
            yield Launched(url, proc, out, err)
        finally:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)


class _Hung(RuntimeError):
    """The server printed its address and then did not answer."""


#: Seconds a server that printed its address may take to answer its first request.
ANSWER_WITHIN = 45.0


def _wait_for_url(proc: subprocess.Popen, out: IO[str], err: IO[str], timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        out.seek(0)
        m = _URL.search(out.read())
        if m:
            url = m.group(1)
            # The socket is bound before the banner; wait until the app answers too.
            answer_by = min(deadline, time.monotonic() + ANSWER_WITHIN)
            while time.monotonic() < answer_by:
                try:
                    with urllib.request.urlopen(url + "/api/catalog", timeout=2) as r:
                        if r.status == 200:
                            return url
                except OSError:
                    time.sleep(0.1)
                if proc.poll() is not None:
                    break
            if proc.poll() is None:
                with contextlib.suppress(OSError):
                    proc.send_signal(signal.SIGUSR1)  # the server dumps its threads' stacks
                time.sleep(1.0)
                err.seek(0)
                raise _Hung(f"the server at {url} did not answer within {ANSWER_WITHIN:.0f} s "
                            f"of starting: {err.read()[-6000:]}")
        if proc.poll() is not None:
            err.seek(0)
            raise RuntimeError(f"the server exited with {proc.returncode}: {err.read()[-2000:]}")
        time.sleep(0.05)
    err.seek(0)
    raise RuntimeError(f"the server did not start within {timeout} s: {err.read()[-2000:]}")
