"""The server's worker processes end with it (a killed server left its analysis processes
behind, some 150 MB each: a test run's servers once filled the machine's 24 GB)."""

from __future__ import annotations

import os
import subprocess
import time

from conftest import ROOT, LabClient

from vcl.launch import launch


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


def test_analysis_processes_end_when_the_server_is_killed():
    with launch(cwd=ROOT) as server:
        client = LabClient(server.url)
        client.wait("analysis", timeout=60)  # the analysis process exists and has worked
        kids = _children(server.proc.pid)
        assert kids, "the server has no analysis process"
        client.close()
        server.proc.kill()
        server.proc.wait(10)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(os.path.exists(f"/proc/{k}") for k in kids):
            time.sleep(0.2)
        alive = [k for k in kids if os.path.exists(f"/proc/{k}")
                 and b"spawn_main" in open(f"/proc/{k}/cmdline", "rb").read()]
        assert not alive, f"analysis processes {alive} outlived their server"
