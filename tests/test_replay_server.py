"""Replay in the real server (issue 10): a session's run file, uploaded to another session and
played back by its pacer, reproduces the first session's export sample for sample; a change of
the user's own ends the playback; a bad file is refused in plain words."""

from __future__ import annotations

import json
import time

import pytest

from tests._helpers import csv_rows as _rows
from tests._helpers import http_get
from tests._helpers import post_json as _post


def _get(url: str) -> str:
    status, text = http_get(url)
    assert status == 200, text
    return text


def _recorded_run(live_server: str, lab) -> tuple[str, str]:
    """A run with changes made while it runs (as a student makes them): its export and run
    file."""
    c = lab(live_server)
    c.request({"type": "set_speed", "factor": 3})
    c.request({"type": "set_signal", "target": "setpoint:omega",
               "signal": {"kind": "step", "amplitude": 0.2, "start": 1.0}})
    c.request({"type": "run"})
    time.sleep(0.6)
    c.request({"type": "set_mode", "mode": "auto"})
    time.sleep(0.6)
    c.request({"type": "set_params", "target": "controller", "values": {"Kc": 2.0}})
    c.request({"type": "set_signal", "target": "disturbance:TL",
               "signal": {"kind": "sine", "amplitude": 0.01, "period": 0.5}})
    time.sleep(0.6)
    c.request({"type": "set_params", "target": "plant", "values": {"J": 0.02}})
    time.sleep(0.4)
    c.request({"type": "stop"})
    base = f"{live_server}/api/sessions/{c.session}/export"
    return _get(base + "?format=csv"), _get(base + "?format=run")


def test_a_run_file_replayed_in_another_session_gives_the_same_export(live_server, lab):
    export, run = _recorded_run(live_server, lab)
    kinds = [e["kind"] for e in json.loads(run)["events"]]
    assert kinds.count("speed") == 1 and "mode" in kinds and "plant_params" in kinds
    player = lab(live_server)
    status, answer = _post(f"{live_server}/api/sessions/{player.session}/replay?name=run.json",
                           run)
    assert status == 200, answer
    assert answer["events"] == len(kinds)
    state = player.wait("state", where=lambda m: m.get("replay") is not None)
    assert state["replay"]["name"] == "run.json" and state["running"]
    end = player.wait("stopped", timeout=60)
    assert end["reason"] == "replayed", end
    again = _get(f"{live_server}/api/sessions/{player.session}/export?format=csv")
    assert _rows(again) == _rows(export) and len(_rows(export)) > 100


def test_a_change_of_the_users_own_ends_the_playback(live_server, lab):
    _, run = _recorded_run(live_server, lab)
    player = lab(live_server)
    assert _post(f"{live_server}/api/sessions/{player.session}/replay", run)[0] == 200
    player.request({"type": "set_speed", "factor": 0.5})  # the speed leaves it playing
    player.send({"type": "set_bias", "mv": "V", "value": 1.0})
    note = player.wait("notice", where=lambda m: "Replay ended" in m["message"])
    assert "you took over" in note["message"]
    state = player.wait("state")
    assert state["replay"] is None


@pytest.mark.parametrize("body, says", [
    ("{nope", "not valid JSON"),
    ('{"format": "vcl-run", "version": 1}', "start: Field required"),
    ("t,y\n0,1\n", "neither a run file"),
])
def test_a_bad_run_file_is_refused_in_plain_words(live_server, lab, body, says):
    player = lab(live_server)
    status, answer = _post(f"{live_server}/api/sessions/{player.session}/replay", body)
    assert status == 422 and says in answer["detail"]


def test_a_run_with_a_plant_swap_and_a_clear_replays_to_the_same_export(live_server, lab):
    c = lab(live_server)
    c.request({"type": "set_speed", "factor": 4})
    c.request({"type": "run"})
    time.sleep(0.5)
    c.request({"type": "set_plant", "name": "fopdt"}, timeout=60)
    c.request({"type": "set_params", "target": "plant", "values": {"theta": 0.3, "tau": 1.0}},
              timeout=60)
    c.request({"type": "set_mode", "mode": "auto"}, timeout=60)
    c.request({"type": "set_signal", "target": "setpoint:y",
               "signal": {"kind": "step", "amplitude": 1.0, "start": 0.2}})
    time.sleep(1.0)
    c.request({"type": "clear"})
    time.sleep(0.8)
    c.request({"type": "stop"})
    base = f"{live_server}/api/sessions/{c.session}/export"
    export, run = _get(base + "?format=csv"), _get(base + "?format=run")
    assert "plant" in [e["kind"] for e in json.loads(run)["events"]]
    player = lab(live_server)
    assert _post(f"{live_server}/api/sessions/{player.session}/replay", run)[0] == 200
    assert player.wait("stopped", timeout=90)["reason"] == "replayed"
    again = _get(f"{live_server}/api/sessions/{player.session}/export?format=csv")
    assert "# plant: fopdt" in again
    assert _rows(again) == _rows(export) and len(_rows(export)) > 50


def test_an_mpc_run_whose_samples_were_computed_in_workers_replays_exactly(live_server, lab):
    """The server computes the MPC's samples in worker threads while changes arrive; the
    replay computes them in line, in the recorded order, and gets the same samples."""
    c = lab(live_server)
    c.request({"type": "set_plant", "name": "two_tanks"}, timeout=90)
    c.request({"type": "set_controller", "name": "mpc"}, timeout=120)
    c.request({"type": "set_mode", "mode": "auto"}, timeout=120)
    c.request({"type": "set_speed", "factor": 5})
    c.request({"type": "set_signal", "target": "setpoint:h1",
               "signal": {"kind": "step", "amplitude": 0.3, "start": 1.0}})
    c.request({"type": "run"})
    time.sleep(1.5)
    c.request({"type": "set_params", "target": "controller", "values": {"Q_h1": 3.0}})
    time.sleep(1.5)
    c.request({"type": "stop"})
    base = f"{live_server}/api/sessions/{c.session}/export"
    export, run = _get(base + "?format=csv"), _get(base + "?format=run")
    player = lab(live_server)
    assert _post(f"{live_server}/api/sessions/{player.session}/replay", run)[0] == 200
    assert player.wait("stopped", timeout=120)["reason"] == "replayed"
    again = _get(f"{live_server}/api/sessions/{player.session}/export?format=csv")
    assert "# controller: mpc" in again
    assert _rows(again) == _rows(export) and len(_rows(export)) > 500
