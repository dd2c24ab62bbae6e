"""The MPC through the real server (issue 8): a frame brings the latest sample's prediction
once, in the first frame after the sample, validated as the typed `frame` message."""

from __future__ import annotations

import pytest

from vcl.messages import Frame


def test_each_sample_s_prediction_comes_once_in_a_valid_frame(live_server, lab):
    c = lab(live_server)
    c.request({"type": "set_plant", "name": "cstr"})
    st = c.request({"type": "set_controller", "name": "mpc"}, timeout=60)
    assert st["controller_info"]["predicts"] is True
    assert st["plant_info"]["time_unit"] == "min"
    c.request({"type": "set_params", "target": "controller", "values": {"row": 2}}, timeout=60)
    c.request({"type": "set_mode", "mode": "auto"})
    c.request({"type": "set_speed", "factor": 4})
    c.request({"type": "run"})
    msgs = c.collect(4.0)
    c.request({"type": "stop"})
    frames = [m for m in msgs if m["type"] == "frame"]
    with_pred = [f for f in frames if f.get("prediction")]
    assert len(with_pred) >= 3, [f["t"] for f in frames]
    samples = [f["prediction"]["sample"] for f in with_pred]
    assert samples == sorted(set(samples))  # each sample's once, in order
    for f in with_pred:
        Frame.model_validate(f)  # (the client validated every message too)
        p = f["prediction"]
        assert set(p["series"]) == {"c", "h", "Tc", "F"}
        assert p["t0"] <= f["t"] + 1e-9
        c_t = p["series"]["c"]["t"]
        assert c_t[0] == pytest.approx(p["t0"]) and len(c_t) == 12 + 1
    assert all(f.get("prediction") is None for f in frames if f not in with_pred)
