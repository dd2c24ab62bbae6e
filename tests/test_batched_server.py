"""Batched stepping on the real server (issue 13): a class of sessions at real time is advanced
together, and what each student records is what its run gives alone.

The reference is `vcl replay` of each session's run file: the same start and changes replayed
headless, one simulation by itself (`Simulation.advance`), whose exports the replay tests check
bit for bit against runs one session long."""

from __future__ import annotations

import json
import time

from tests._helpers import csv_rows, http_get
from vcl.cli import main

STUDENTS = 6


def test_a_class_at_real_time_is_stepped_together_and_records_what_it_would_alone(
        live_server, lab, tmp_path):
    _, before = http_get(f"{live_server}/api/health")
    clients = [lab(live_server) for _ in range(STUDENTS)]
    for i, c in enumerate(clients):
        c.request({"type": "set_signal", "target": "setpoint:omega",
                   "signal": {"kind": "square", "amplitude": 0.2 + 0.1 * i, "period": 0.7}})
        c.request({"type": "set_mode", "mode": "auto"})
        c.request({"type": "set_params", "target": "controller",
                   "values": {"Kc": 1.0 + 0.5 * i}})
    for c in clients:
        c.request({"type": "run"})
    time.sleep(1.5)
    for i, c in enumerate(clients[::2]):  # retuned while they run, as students do
        c.request({"type": "set_params", "target": "plant", "values": {"J": 0.02 + 0.01 * i}})
    time.sleep(1.5)
    for c in clients:
        c.request({"type": "stop"})
    _, after = http_get(f"{live_server}/api/health")
    together = json.loads(after)["periods"]["together"] - json.loads(before)["periods"]["together"]
    # Six sessions for some 3 s at 20 periods a second: most of their periods were batched.
    assert together > STUDENTS * 20, (before, after)
    for i, c in enumerate(clients):
        base = f"{live_server}/api/sessions/{c.session}/export"
        status, export = http_get(base + "?format=csv")
        assert status == 200
        status, run = http_get(base + "?format=run")
        assert status == 200
        path = tmp_path / f"run{i}.json"
        path.write_text(run, encoding="utf-8")
        out = tmp_path / f"again{i}.csv"
        assert main(["replay", str(path), "--out", str(out)]) == 0
        rows = csv_rows(export)
        assert len(rows) > 200, len(rows)  # some 3 s at 100 rows a second
        assert csv_rows(out.read_text(encoding="utf-8")) == rows, f"student {i}"
