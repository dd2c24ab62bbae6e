"""A read-only replay in a lab does not survive its server as a run the student could take
over (issue 10 with issue 13's checkpoints): restored by another server from Redis, the
session is back at the lab's start with the student's own draws, and says so. With the real
redis-server and two real servers of the same labs."""

from __future__ import annotations

import json
import time

from tests._helpers import http_get, post_json
from tests._services import redis_server
from tests.conftest import LabClient
from vcl.labs.example import EXAMPLE
from vcl.launch import launch


def test_a_replay_restored_elsewhere_goes_back_to_the_labs_start(tmp_path):
    folder = tmp_path / "labs"
    folder.mkdir()
    (folder / "hw.toml").write_text(EXAMPLE, encoding="utf-8")
    env = {"VCL_SECRET_FILE": str(tmp_path / "secret")}
    with redis_server() as url:
        args = ["--labs", str(folder), "--redis", url]
        with launch(args=args, env=env) as a, launch(args=args, env=env) as b:
            ann = LabClient(a.url, lab="hw", name="Ann")
            ann.request({"type": "set_speed", "factor": 10})
            ann.request({"type": "run"})
            time.sleep(0.8)
            ann.request({"type": "stop"})
            status, run = http_get(f"{a.url}/api/sessions/{ann.session}/export?format=run")
            assert status == 200, run
            ann.close()

            bob = LabClient(a.url, lab="hw", name="Bob")
            own = bob.welcome["state"]["plant_params"]
            status, answer = post_json(f"{a.url}/api/sessions/{bob.session}/replay", run)
            assert status == 200, answer
            bob.wait("state", where=lambda m: (m.get("replay") or {}).get("read_only"))
            bob.collect(1.5)  # at least one checkpoint of the playback on a
            sid = bob.session
            bob.close()

            back = LabClient(b.url, session=sid, lab="hw")  # the reload reached b
            try:
                assert back.welcome["resumed"]
                st = back.welcome["state"]
                assert st["replay"] is None and st["t"] == 0 and not st["running"]
                assert st["plant_params"] == own  # Bob's own draws, not Ann's
                back.collect(0.5)
                notes = [m["message"] for m in back.messages if m.get("type") == "notice"]
                assert any("replaying read-only" in n for n in notes), notes
                # His own run again: his changes apply, his export is his.
                back.request({"type": "set_params", "target": "controller",
                              "values": {"Kc": 3.0}})
                status, csv = http_get(f"{b.url}/api/sessions/{sid}/export?format=csv")
                assert status == 200, csv
                assert json.loads(http_get(
                    f"{b.url}/api/sessions/{sid}/export?format=run")[1])["lab"]["name"] == "hw"
            finally:
                back.close()
