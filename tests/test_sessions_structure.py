"""Structural changes through the real server (issue 7): declarations of the built modules in
the state, a slow compile prepared off the event loop, a failed swap that changes nothing."""

from __future__ import annotations


def _names(group: list[dict]) -> list[str]:
    return [v["name"] for v in group]


def test_the_state_declares_the_modules_as_built(live_server, lab):
    """After a structural change the page must not build its controls from a default
    instance: the state carries the variables and parameters of the built ones."""
    c = lab(live_server)
    c.request({"type": "set_plant", "name": "tank_cascade"})
    st = c.request({"type": "set_params", "target": "plant", "values": {"n": 12}})
    assert _names(st["plant_info"]["states"]) == [f"h{i}" for i in range(1, 13)]
    recorded = [v["name"] for v in st["plant_info"]["states"] if v["recorded"]]
    assert recorded == ["h1", "h10", "h12"]
    assert [col["name"] for col in st["columns"]][:4] == ["t", "h1", "h10", "h12"]
    assert st["plant_info"]["pairings"] == {"q": ["h12"]}
    c.request({"type": "set_plant", "name": "two_tanks"})
    st = c.request({"type": "set_controller", "name": "lqr"})
    params = [p["name"] for p in st["controller_info"]["parameters"]]
    assert {"q_h1", "q_h2", "r_q1", "r_q2"} <= set(params)
    st = c.request({"type": "set_structure", "mvs": ["q1", "q2"], "cvs": ["h2"]})
    params = [p["name"] for p in st["controller_info"]["parameters"]]
    assert "q_h2" in params and "q_h1" not in params
    assert st["structure"] == {"mvs": ["q1", "q2"], "cvs": ["h2"]}


def test_a_slow_compile_is_prepared_while_every_session_runs_on(live_server, lab):
    """500 tanks take a second or more to compile: the session says it is preparing, keeps
    running its old structure meanwhile, and another session's frames never stop."""
    a, b = lab(live_server), lab(live_server)
    for c in (a, b):
        c.request({"type": "run"})
    a.request({"type": "set_plant", "name": "tank_cascade"})
    a.send({"type": "set_params", "target": "plant", "values": {"n": 500}})
    preparing = a.wait("state", where=lambda m: bool(m.get("preparing")))
    assert "rebuilding the plant" in preparing["preparing"]
    done = a.wait("state", timeout=60, where=lambda m: not m.get("preparing"))
    assert len(done["plant_info"]["states"]) == 500
    during = [m for m in a.messages[a.messages.index(preparing):a.messages.index(done)]
              if m["type"] == "frame"]
    assert during, "the preparing session stopped running"
    b_frames = [m for m in b.collect(0.5) if m["type"] == "frame"]
    assert b_frames


def test_a_swap_that_cannot_be_built_leaves_the_session_as_it_was(live_server, lab):
    c = lab(live_server)
    st = c.request({"type": "set_mode", "mode": "auto"})
    before = {k: st[k] for k in ("plant", "controller", "mode", "structure", "pairing")}
    c.send({"type": "set_controller", "name": "lqr"})  # the DC motor's current is no output
    err = c.wait("error")
    assert err["field"] == "controller" and "needs the plant state" in err["message"]
    st = c.request({"type": "ping"}, kind="pong") and c.request({"type": "run"})
    assert {k: st[k] for k in before} == before
    assert c.wait("frame")
