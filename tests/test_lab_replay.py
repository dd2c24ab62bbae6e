"""Replay in a lab (issue 10), through the real server of ``vcl serve --labs DIR``: a run saved
in a lab plays back in that lab's page read-only and ends with the original's samples, and
``vcl replay`` gives them too; a run file the lab's locks forbid, or another lab's, is refused
in plain words, and the playback lends no student another's run (no change, no export; Clear
goes back to the student's own start)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from tests._helpers import csv_rows as _rows
from tests._helpers import http_get as _get
from tests._helpers import post_json as _post
from tests.conftest import LabClient, start_server
from vcl.cli import main
from vcl.labs.example import EXAMPLE

TOKEN = "instructor-token-of-the-replay-tests"


@pytest.fixture(scope="module")
def labs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("labs")
    (folder / "hw.toml").write_text(EXAMPLE, encoding="utf-8")
    (folder / "other.toml").write_text(EXAMPLE.replace("Tune the PI²", "Tune again the PI²"),
                                       encoding="utf-8")
    secret = tmp_path_factory.mktemp("config") / "secret"
    with start_server(args=["--labs", str(folder)], env={"VCL_SECRET_FILE": str(secret),
                                                         "VCL_INSTRUCTOR_TOKEN": TOKEN}) as url:
        yield url


@pytest.fixture(scope="module")
def recorded(labs):
    """Ann's run in the lab hw, with changes made while it runs: (export, run file)."""
    ann = LabClient(labs, lab="hw", name="Ann")
    try:
        ann.request({"type": "set_speed", "factor": 10})
        ann.request({"type": "run"})
        time.sleep(0.8)
        ann.request({"type": "set_params", "target": "controller", "values": {"Kc": 2.5}})
        time.sleep(0.8)
        ann.request({"type": "set_signal", "target": "disturbance:d",
                     "signal": {"kind": "step", "amplitude": 0.2, "start": 12.0}})
        time.sleep(0.8)
        ann.request({"type": "stop"})
        base = f"{labs}/api/sessions/{ann.session}/export"
        return _get(base + "?format=csv")[1], _get(base + "?format=run")[1]
    finally:
        ann.close()


def test_a_labs_run_replays_read_only_in_that_lab(labs, recorded):
    export, run = recorded
    assert json.loads(run)["lab"]["name"] == "hw"
    bob = LabClient(labs, lab="hw", name="Bob")
    try:
        own_k = bob.welcome["state"]["plant_params"]["K"]
        status, answer = _post(f"{labs}/api/sessions/{bob.session}/replay?name=ann.run.json",
                               run)
        assert status == 200, answer
        state = bob.wait("state", where=lambda m: (m.get("replay") or {}).get("read_only"))
        assert state["plant_params"]["K"] != own_k  # Ann's draw, shown as her run had it
        # The instructor's class overview says Bob's time and checks are a replayed run's.
        teacher = LabClient(labs, lab="hw", instructor=TOKEN)
        try:
            rows = teacher.request({"type": "overview"}, kind="overview")["sessions"]
            assert {r["student"]: r["replaying"] for r in rows}["Bob"] is True
        finally:
            teacher.close()
        # Read-only: a change is refused (no taking over), and so is an export.
        bob.send({"type": "set_params", "target": "controller", "values": {"Kc": 3.0}})
        error = bob.wait("error")
        assert "plays the run file back read-only" in error["message"]
        assert _get(f"{labs}/api/sessions/{bob.session}/export?format=csv")[0] == 409
        bob.request({"type": "set_speed", "factor": 0})  # the playback's speed is free
        assert bob.wait("stopped", timeout=60)["reason"] == "replayed"
        ended = bob.wait("state", where=lambda m: (m.get("replay") or {}).get("ended"))
        assert ended["replay"]["read_only"] and not ended["running"]
        bob.send({"type": "run"})  # the run ended: nothing of Ann's goes on
        assert "read-only" in bob.wait("error")["message"]
        # The replay's samples are the original's (an export of the playback is refused:
        # read back through the look-back's history, to the CSV's ten digits).
        hist = bob.request({"type": "history", "t0": 0, "t1": 1e9, "max_points": 20000},
                           kind="history")
        header, *lines = _rows(export)
        cols = header.split(",")
        assert len(hist["rows"]) == len(lines) > 100
        for line, row in zip(lines, hist["rows"], strict=True):
            shown = dict(zip(hist["columns"], row, strict=True))
            for c, text in zip(cols, line.split(","), strict=True):
                assert float(text) == pytest.approx(shown[c], rel=1e-9, abs=1e-12)
        # Clear goes back to the lab's start, Bob's own draw, and his changes are his again.
        bob.send({"type": "clear"})
        back = bob.wait("state", where=lambda m: m.get("replay") is None)
        assert back["plant_params"]["K"] == own_k and back["t"] == 0
        bob.request({"type": "set_params", "target": "controller", "values": {"Kc": 3.0}})
        assert _get(f"{labs}/api/sessions/{bob.session}/export?format=csv")[0] == 200
    finally:
        bob.close()


def _changed(run: str, edit) -> str:
    data = json.loads(run)
    edit(data)
    return json.dumps(data)


def _locked_tau(data: dict) -> None:
    last = data["events"][-1]
    data["events"].append({"k": last["k"], "t": last["t"], "kind": "plant_params",
                           "values": {"tau": 1.0}})


@pytest.mark.parametrize("edit, says", [
    (_locked_tau, "changes the plant parameter tau (tau), which this lab locks"),
    (lambda d: d["lab"]["draws"].update({"plant.K": 9.0}),
     "the run file's draw plant.K = 9 lies outside this lab's range [0.8, 1.6]"),
    (lambda d: d["start"]["plant_params"].update({"theta": 0.5}),
     "does not start as this lab starts"),
    (lambda d: d["lab"].update({"name": "other"}), "was saved in the lab"),
    (lambda d: d.update({"lab": None}), "was saved in the free lab"),
])
def test_a_run_file_the_lab_does_not_allow_is_refused_in_plain_words(labs, recorded, edit,
                                                                       says):
    _, run = recorded
    carol = LabClient(labs, lab="hw", name="Carol")
    try:
        status, answer = _post(f"{labs}/api/sessions/{carol.session}/replay?name=x.json",
                               _changed(run, edit))
        assert status == 403 and says in answer["detail"], answer
        # Nothing changed: the session is still Carol's own, and hers to change.
        carol.request({"type": "set_params", "target": "controller", "values": {"Kc": 2.0}})
    finally:
        carol.close()


def test_the_other_lab_refuses_this_labs_run(labs, recorded):
    _, run = recorded
    dave = LabClient(labs, lab="other", name="Dave")
    try:
        status, answer = _post(f"{labs}/api/sessions/{dave.session}/replay", run)
        assert status == 403 and "this lab plays back only its own runs" in answer["detail"]
    finally:
        dave.close()


def test_vcl_replay_of_a_labs_run_gives_its_export_bit_for_bit(recorded, tmp_path: Path):
    """`vcl replay` reads the run file alone: the lab's start (its set-up, the student's
    draws) is in it."""
    export, run = recorded
    path = tmp_path / "run.json"
    path.write_text(run)
    out = tmp_path / "out.csv"
    assert main(["replay", str(path), "--out", str(out)]) == 0
    assert _rows(out.read_text()) == _rows(export) and len(_rows(export)) > 100
