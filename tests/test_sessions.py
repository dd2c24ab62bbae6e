"""The server end to end: a real uvicorn subprocess, real websocket clients (tests/conftest.py).

Numbers are checked against python-control (the DC motor's transfer function) and against the
PID formula, never against the server's own earlier output.
"""

from __future__ import annotations

import csv
import io
import json
import textwrap
import time
import urllib.error
import urllib.request
from datetime import datetime
from pathlib import Path

import control
import numpy as np
import pytest
from conftest import LabClient, start_server
from websockets.exceptions import ConnectionClosed

# DESIGN.md section 4 (the DC motor's defaults).
J, B, K, R, L = 0.01, 0.1, 0.01, 1.0, 0.5


def motor_speed_tf(b: float = B) -> control.TransferFunction:
    return control.tf([K], [J * L, J * R + b * L, b * R + K**2])


def rows_of(frames: list[dict], name: str) -> tuple[np.ndarray, np.ndarray]:
    """(t, column) over every row of ``frames``."""
    t, v = [], []
    for f in frames:
        i, j = f["columns"].index("t"), f["columns"].index(name)
        for row in f["rows"]:
            t.append(row[i])
            v.append(row[j])
    return np.array(t, dtype=float), np.array(v, dtype=float)


def history_of(client: LabClient) -> dict:
    return client.request({"type": "history", "t0": 0, "t1": 1e9, "max_points": 20000},
                          kind="history")


def assert_alive(client: LabClient) -> None:
    """The session still answers."""
    assert client.request({"type": "ping"}, kind="pong")["type"] == "pong"


def http_get(url: str) -> tuple[int, dict[str, str], str]:
    try:
        with urllib.request.urlopen(url, timeout=10) as r:
            return r.status, dict(r.headers), r.read().decode("utf-8")
    except urllib.error.HTTPError as exc:
        return exc.code, dict(exc.headers), exc.read().decode("utf-8")


# ---------------------------------------------------------------------- welcome and state
def test_hello_gives_a_new_session_with_catalog_and_state(live_server, lab):
    a, b = lab(live_server), lab(live_server)
    w = a.welcome
    assert w["resumed"] is False
    assert len(a.session) >= 32 and a.session != b.session  # secrets.token_urlsafe(24)
    plants = {p["name"]: p for p in w["catalog"]["plants"]}
    assert "dc_motor" in plants and "pid" in {c["name"] for c in w["catalog"]["controllers"]}
    assert plants["dc_motor"]["animation_url"] in (None, "/modules/plant/dc_motor/animation.js")
    st = w["state"]
    assert (st["plant"], st["controller"], st["mode"], st["loop"]) == ("dc_motor", "pid",
                                                                       "manual", "open")
    assert st["running"] is False and st["speed"] == 1
    cols = {c["name"]: c for c in st["columns"]}
    assert cols["omega"]["color"] == "#2ca02c" and cols["omega"]["unit"] == "rad/s"
    assert [c["name"] for c in st["columns"]][0] == "t"
    assert st["locks"] == {}


def test_controller_coefficients_follow_the_gains(live_server, lab):
    c = lab(live_server)
    kc, ti = 2.0, 0.5
    st = c.request({"type": "set_params", "target": "controller",
                    "values": {"Kc": kc, "tau_i": ti}})
    tf = st["transfer_functions"][0]
    assert (tf["mv"], tf["pv"]) == ("V", "omega")
    # PI: Kc (1 + 1/(tau_i s)) = (Kc tau_i s + Kc) / (tau_i s), compared after normalising.
    num, den = np.array(tf["num"]), np.array(tf["den"])
    np.testing.assert_allclose(num / den[0], np.array([kc * ti, kc]) / ti)
    np.testing.assert_allclose(den / den[0], [1.0, 0.0])
    # The server keeps the last coefficients while nothing they depend on changes (a mode
    # here); new gains, or a new plant, bring new ones.
    c.request({"type": "set_mode", "mode": "auto"})
    for kc, ti in ((3.0, 0.25), (1.5, 2.0)):
        st = c.request({"type": "set_params", "target": "controller",
                        "values": {"Kc": kc, "tau_i": ti}})
        tf = st["transfer_functions"][0]
        num, den = np.array(tf["num"]), np.array(tf["den"])
        np.testing.assert_allclose(num / den[0], np.array([kc * ti, kc]) / ti)
    st = c.request({"type": "set_plant", "name": "fopdt"})
    assert st["transfer_functions"][0]["pv"] == "y"


# ---------------------------------------------------------------------- running
def test_frames_arrive_in_real_time_and_match_python_control(live_server, lab):
    c = lab(live_server)
    c.request({"type": "set_bias", "mv": "V", "value": 1.0})
    c.request({"type": "run"})
    start = time.monotonic()
    c.collect(2.0)
    wall = time.monotonic() - start
    frames = c.frames()
    # About 20 frames a second and simulated time close to wall time (loose: a shared host).
    assert 0.5 * 20 * wall < len(frames) < 1.5 * 20 * wall
    assert 0.6 * wall < frames[-1]["t"] < 1.4 * wall + 0.1
    t, omega = rows_of(frames, "omega")
    assert np.all(np.diff(t) > 0)
    _, ref = control.step_response(motor_speed_tf(), T=t)
    np.testing.assert_allclose(omega, ref, atol=1e-6 * 0.1)


def test_set_params_mid_run_changes_the_traces(live_server, lab):
    c = lab(live_server)
    c.request({"type": "set_bias", "mv": "V", "value": 1.0})
    c.request({"type": "set_speed", "factor": 5})
    c.request({"type": "run"})
    c.wait("frame", where=lambda f: f["t"] >= 2.5)
    t_change = c.request({"type": "set_params", "target": "plant", "values": {"b": 0.05}})["t"]
    c.wait("frame", where=lambda f: f["t"] >= t_change + 3.0, timeout=15)
    t, omega = rows_of(c.frames(), "omega")
    before = t <= t_change
    _, ref = control.step_response(motor_speed_tf(), T=t[before])
    np.testing.assert_allclose(omega[before], ref, atol=1e-7)
    # Half the friction nearly doubles the steady speed: K / (b R + K^2).
    new_gain = K / (0.05 * R + K**2)
    assert omega[-1] == pytest.approx(new_gain, rel=0.05)
    assert omega[-1] > 1.8 * control.dcgain(motor_speed_tf())


def test_state_carries_the_controller_notes_as_the_gains_change(live_server, lab):
    c = lab(live_server)
    assert c.welcome["state"]["controller_notes"] == []  # the PID has none
    st = c.request({"type": "set_controller", "name": "pi2"})
    assert st["controller_notes"] == []  # scheme 3 is always two PI in series
    # Typed by hand: Ki1² = 0.09 < 4·Kc·Ki2 = 0.4, complex zeros, no scheme-2 form.
    st = c.request({"type": "set_params", "target": "controller",
                    "values": {"scheme": 1, "Kc": 2.0, "Ki1": 0.3, "Ki2": 0.05}})
    assert len(st["controller_notes"]) == 1
    assert "no real scheme-2 form" in st["controller_notes"][0]
    # Ki1² = 1 > 0.4: real zeros, the note goes away.
    st = c.request({"type": "set_params", "target": "controller", "values": {"Ki1": 1.0}})
    assert st["controller_notes"] == []
    assert_alive(c)


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("raw", "field", "words"),
    [
        ("{not json", "message", "not valid JSON"),
        ('{"type": "warp"}', "type", "unknown message type"),
        ('{"type": "set_bias", "mv": "V", "value": NaN}', "value", "finite"),
        ('{"type": "set_bias", "mv": "V", "value": 1e999}', "value", "finite"),
        ('{"type": "set_params", "target": "controller", "values": {"Kc": 1e7}}',
         "controller.Kc", "out of range"),
        ('{"type": "set_params", "target": "plant", "values": {"Jx": 1}}', "plant.Jx",
         "unknown parameter"),
        ('{"type": "set_plant", "name": "dc_motr"}', "name", "unknown plant"),
        ('{"type": "set_controller", "name": "pdi"}', "name", "unknown controller"),
        ('{"type": "set_mode", "mode": "auto", "colour": 1}', "colour", "xtra"),
        ('{"type": "set_pairing", "pairing": [["V", "i"]]}', "pairing", "cannot be paired"),
    ],
)
def test_bad_messages_get_an_error_naming_the_field(live_server, lab, raw, field, words):
    c = lab(live_server)
    c.request({"type": "set_bias", "mv": "V", "value": 1.0})
    c.request({"type": "set_speed", "factor": 0})
    c.request({"type": "run"})
    c.wait("frame", where=lambda f: f["t"] > 0.5)
    c.request({"type": "stop"})
    before = history_of(c)
    c.send(raw)
    err = c.wait("error")
    assert err["field"] == field
    assert words in err["message"]
    assert_alive(c)
    after = history_of(c)
    assert after["rows"] == before["rows"] and len(after["rows"]) > 40
    st = c.request({"type": "set_speed", "factor": 1})
    assert st["plant"] == "dc_motor" and st["bias"]["V"] == 1.0


def test_oversize_message_is_refused_and_the_connection_stays(live_server, lab):
    c = lab(live_server)
    limit = c.welcome["catalog"]["limits"]["max_message_bytes"]
    for size in (limit + 10, 200_000):  # just over, and far over (past 64 KiB frames)
        c.send(json.dumps({"type": "ping", "pad": "x" * size}))
        err = c.wait("error")
        assert err["field"] == "message" and "too long" in err["message"]
        assert_alive(c)


def test_a_flood_is_refused_and_the_session_recovers(live_server, lab):
    c = lab(live_server)
    limits = c.welcome["catalog"]["limits"]
    n = 3 * limits["burst"]
    for _ in range(n):
        c.send({"type": "ping"})
    msgs = c.collect(1.5)
    pongs = sum(m["type"] == "pong" for m in msgs)
    errors = [m for m in msgs if m["type"] == "error"]
    assert errors and all(e["field"] == "message" for e in errors)
    assert "too many messages" in errors[0]["message"]
    assert limits["burst"] - 1 <= pongs < n  # the hello took one token
    time.sleep(1.0)
    assert_alive(c)


# ---------------------------------------------------------------------- divergence
def test_a_diverging_run_stops_without_nan_and_clear_recovers(live_server, lab):
    c = lab(live_server)
    c.request({"type": "set_mode", "mode": "auto"})
    c.request({"type": "set_setpoint", "value": 1.0})
    c.request({"type": "set_params", "target": "controller", "values": {"Kc": -1e4}})
    # Reverse action alone is held at the PID's output limits (+-1e6 V, no overflow for hours
    # of simulated time); a stiff rotor (b/J = 1e5 1/s, beyond RK4's stability at 1 ms) makes
    # the integration itself blow up within a few steps.
    c.request({"type": "set_speed", "factor": 0})
    c.request({"type": "run"})
    c.wait("frame", where=lambda f: f["t"] > 1.0)
    c.send({"type": "set_params", "target": "plant", "values": {"J": 1e-4, "b": 10.0}})
    err = c.wait("error", timeout=20)
    assert err["field"] == "simulation" and "diverged" in err["message"]
    stopped = c.wait("stopped")
    assert stopped["reason"] == "diverged"
    state = c.wait("state")
    assert state["running"] is False
    # Every message was parsed by a JSON parser that rejects NaN and Infinity (LabClient).
    for f in c.frames():
        assert all(v is None or np.isfinite(v) for row in f["rows"] for v in row)
    kept = history_of(c)
    assert kept["rows"], "the history before the divergence is kept"
    c.request({"type": "set_params", "target": "controller", "values": {"Kc": 1.0}})
    c.request({"type": "set_params", "target": "plant", "values": {"J": 0.01, "b": 0.1}})
    cleared = c.request({"type": "clear"})
    assert cleared["t"] == 0 and cleared["rows"] == 0 and cleared["stopped_reason"] is None
    c.request({"type": "run"})
    frame = c.wait("frame", where=lambda f: f["t"] > 0.5)
    assert frame["running"] is True


# ---------------------------------------------------------------------- resume
def test_reconnect_within_the_grace_period_resumes_with_the_history(live_server, lab):
    a = lab(live_server)
    a.request({"type": "set_bias", "mv": "V", "value": 2.0})
    a.request({"type": "set_speed", "factor": 0})
    a.request({"type": "run"})
    a.wait("frame", where=lambda f: f["t"] > 1.0)
    a.request({"type": "stop"})
    kept = history_of(a)
    a.close()
    time.sleep(0.3)
    b = lab(live_server, session=a.session)
    assert b.welcome["resumed"] is True and b.session == a.session
    assert b.welcome["state"]["bias"]["V"] == 2.0
    hist = b.wait("history")
    assert hist["reason"] == "resume" and hist["columns"] == kept["columns"]
    np.testing.assert_array_equal(np.array(hist["rows"], dtype=float),
                                  np.array(kept["rows"], dtype=float))


# ---------------------------------------------------------------------- export
def test_export_csv_parses_and_matches_the_frames(live_server, lab):
    c = lab(live_server)
    c.request({"type": "set_params", "target": "plant", "values": {"R": 2.0}})
    c.request({"type": "set_bias", "mv": "V", "value": 1.5})
    c.request({"type": "set_speed", "factor": 4})
    c.request({"type": "run"})
    c.wait("frame", where=lambda f: f["t"] > 1.0)
    c.request({"type": "stop"})
    time.sleep(0.1)
    status, headers, text = http_get(f"{live_server}/api/sessions/{c.session}/export?format=csv")
    assert status == 200
    disp = headers["content-disposition"]
    assert disp.startswith("attachment;") and 'filename="vcl-dc_motor-' in disp
    assert disp.endswith('.csv"')
    lines = text.splitlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    body = [ln for ln in lines if not ln.startswith("#")]
    assert lines[: len(comments) - 1] == comments[:-1]  # comments first
    assert lines[-1] == comments[-1] and lines[-1].startswith("# signature: hmac-sha256 ")
    joined = "\n".join(comments)
    for needle in ("plant: dc_motor", "controller: pid", "plant parameter: R = 2 Ω",
                   "controller parameter: Kc = 1", "mode: manual", "pairing: V -> omega",
                   "solver: rk4", "dt = 0.001 s", "signal mv:V: constant:"):
        assert needle in joined
    stamp = next(ln for ln in comments if ln.startswith("# exported: "))
    assert datetime.fromisoformat(stamp.removeprefix("# exported: ")).tzinfo is not None
    rows = list(csv.reader(io.StringIO("\n".join(body))))
    header, data = rows[0], rows[1:]
    assert header == c.frames()[-1]["columns"]
    assert header[:6] == ["t", "theta", "omega", "i", "V", "TL"]
    values = np.array([[float(v) if v else np.nan for v in r] for r in data])
    assert np.isnan(values[:, header.index("r")]).all()  # Manual: no set point
    t_frames, omega_frames = rows_of(c.frames(), "omega")
    np.testing.assert_allclose(values[:, 0], t_frames, atol=1e-9)
    np.testing.assert_allclose(values[:, header.index("omega")], omega_frames, rtol=1e-8,
                               atol=1e-12)
    # And the data are the motor's: V = 1.5 step through K / ((J s + b)(L s + R) + K^2).
    ref_tf = control.tf([K], [J * L, J * 2.0 + B * L, B * 2.0 + K**2])
    _, ref = control.step_response(1.5 * ref_tf, T=values[:, 0])
    np.testing.assert_allclose(values[:, header.index("omega")], ref, atol=1e-7)

    status, headers, text = http_get(f"{live_server}/api/sessions/{c.session}/export"
                                     "?format=ascii")
    assert status == 200 and headers["content-disposition"].endswith('.txt"')
    lead = next(i for i, ln in enumerate(text.splitlines()) if not ln.startswith("#"))
    # The header comments, the column names, then the data (and the signature, a comment).
    table = np.loadtxt(io.StringIO(text), comments="#", skiprows=lead + 1)
    np.testing.assert_allclose(table[:, 2], omega_frames, rtol=1e-7, atol=1e-12)


def test_export_of_an_unknown_session_is_404(live_server):
    status, _, _ = http_get(f"{live_server}/api/sessions/nope/export?format=csv")
    assert status == 404
    status, _, _ = http_get(f"{live_server}/api/sessions/nope/export?format=xls")
    assert status == 422


def test_page_assets_are_served(live_server):
    status, headers, text = http_get(f"{live_server}/vendor/plotly.min.js")
    assert status == 200 and "javascript" in headers["content-type"] and len(text) > 100_000
    status, _, catalog = http_get(f"{live_server}/api/catalog")
    cat = json.loads(catalog)
    assert status == 200 and {"plants", "controllers", "problems"} <= set(cat)
    status, _, _ = http_get(f"{live_server}/")
    assert status == 200
    status, _, _ = http_get(f"{live_server}/modules/plant/no_such_plant/animation.js")
    assert status == 404
    for plant in cat["plants"]:
        if plant["animation_url"]:
            status, headers, _ = http_get(live_server + plant["animation_url"])
            assert status == 200 and "javascript" in headers["content-type"]


# ---------------------------------------------------------------------- a server of its own
ACTION_PLUGIN = textwrap.dedent(r'''
    import time
    import control
    from vcl import Action, ActionResult, Controller, Parameter, register_controller

    @register_controller
    class DoubleP(Controller):
        """P-only controller whose action doubles its gain (a stand-in for a tuning rule)."""
        name = "double_p"
        title = "P with a doubling button"
        doc = "## P with a button\n\n$u = \\bar u + K_c e$; the button doubles $K_c$."
        parameters = (Parameter("Kc", "Kc", "", 1.0, -100.0, 100.0, "Gain"),)
        actions = (Action("double", "Double Kc", "Doubles the gain"),)

        def output(self, xc, sig, p, dt):
            return [sig.bias[j] + p["Kc"] * (sig.r[j] - sig.y[j]) for j in range(self.n_loops)]

        def initial_state(self, sig, p, dt):
            import numpy as np
            return np.zeros(0), np.asarray(sig.u - p["Kc"] * (sig.r - sig.y), dtype=float)

        def transfer_function(self, p, dt):
            return control.tf([p["Kc"]], [1])

        def run_action(self, name, plant, progress):
            if name != "double":
                raise KeyError(name)
            for i in range(6):
                progress(i / 6, f"step {i}")
                time.sleep(0.15)
            return ActionResult(params={"Kc": 2 * self.params["Kc"]}, message="doubled",
                                details={"plant": plant.name})
''')


@pytest.fixture(scope="module")
def special_server(tmp_path_factory):
    """Locked to Manual with fixed plant parameters, a 1 s grace period, an action plugin."""
    folder: Path = tmp_path_factory.mktemp("plugins")
    (folder / "double_p.py").write_text(ACTION_PLUGIN)
    with start_server(plugins=[folder], args=["--lock", "mode=manual", "--lock",
                                              "plant_params=true"],
                      env={"VCL_GRACE_PERIOD": "1"}) as url:
        yield url


def test_locks_are_announced_and_enforced(special_server, lab):
    c = lab(special_server)
    # --lock plant_params=true is the lab that locks every parameter of the plant in use.
    locks = c.welcome["state"]["locks"]
    plant = c.welcome["state"]["plant_params"]
    assert locks == {"mode": "manual",
                     "params": {f"plant.{name}": {"locked": True} for name in plant}}
    c.send({"type": "set_mode", "mode": "auto"})
    err = c.wait("error")
    assert err["field"] == "mode" and "locked by the instructor" in err["message"]
    c.send({"type": "set_params", "target": "plant", "values": {"J": 0.02}})
    err = c.wait("error")
    assert err["field"] == "plant.J" and "locked by the instructor" in err["message"]
    st = c.request({"type": "set_params", "target": "controller", "values": {"Kc": 3}})
    assert st["mode"] == "manual" and st["plant_params"]["J"] == 0.01
    assert st["controller_params"]["Kc"] == 3


def test_a_session_expires_after_its_grace_period(special_server, lab):
    a = lab(special_server)
    a.close()
    time.sleep(2.0)
    b = lab(special_server, session=a.session)
    assert b.welcome["resumed"] is False and b.session != a.session
    assert any(m["type"] == "notice" and "expired" in m["message"] for m in b.messages)


def test_controller_action_reports_progress_and_applies_its_result(special_server, lab):
    c = lab(special_server)
    st = c.request({"type": "set_controller", "name": "double_p"})
    assert st["controller"] == "double_p" and st["controller_params"]["Kc"] == 1
    c.send({"type": "action", "name": "triple"})
    err = c.wait("error")
    assert err["field"] == "name" and "no action 'triple'" in err["message"]
    c.request({"type": "run"})
    c.send({"type": "action", "name": "double"})
    result = c.wait("action_result", timeout=15)
    progress = [m for m in c.messages if m["type"] == "action_progress"]
    assert progress and all(0 <= m["fraction"] <= 1 for m in progress)
    assert result["params"] == {"Kc": 2.0} and result["applied"] is True
    assert result["details"] == {"plant": "dc_motor"}
    st = c.wait("state", where=lambda s: s["action"] is None)
    assert st["controller_params"]["Kc"] == 2.0
    assert st["transfer_functions"][0]["num"] == [2.0]
    assert c.frames() and c.frames()[-1]["running"] is True  # the run went on meanwhile


def test_an_action_works_on_the_state_of_its_request_and_blocks_swaps(special_server, lab):
    c = lab(special_server)
    c.request({"type": "set_controller", "name": "double_p"})
    c.request({"type": "set_params", "target": "controller", "values": {"Kc": 3}})
    c.send({"type": "action", "name": "double"})
    # Sent at once after the request: the action must still double 3, not 5.
    c.send({"type": "set_params", "target": "controller", "values": {"Kc": 5}})
    c.send({"type": "set_plant", "name": "two_tanks"})
    err = c.wait("error")
    assert err["field"] == "name" and "still running" in err["message"]
    result = c.wait("action_result", timeout=15)
    assert result["params"] == {"Kc": 6.0} and result["details"] == {"plant": "dc_motor"}
    st = c.wait("state", where=lambda s: s["action"] is None)
    assert st["plant"] == "dc_motor" and st["controller_params"]["Kc"] == 6.0


def test_analysis_is_sent_after_a_change_when_installed(live_server, lab):
    import importlib.util

    c = lab(live_server)
    c.request({"type": "set_params", "target": "controller", "values": {"Kc": 2}})
    msgs = c.collect(3.0)
    got = [m for m in msgs if m["type"] == "analysis"]
    if importlib.util.find_spec("vcl.analysis") is None:
        assert not got
    else:
        assert got


def test_a_port_in_use_is_one_line_and_exit_status_1():
    import socket
    import subprocess
    import sys

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        r = subprocess.run([sys.executable, "-m", "vcl.web.server", "--port", str(port)],
                           capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert r.stderr.strip().splitlines() == [
        f"vcl: port {port} on 127.0.0.1 is already in use; choose another with --port"]
    assert "Traceback" not in r.stderr and r.stdout == ""


def test_the_same_session_in_a_second_tab_takes_it_over(live_server, lab):
    a = lab(live_server)
    b = lab(live_server, session=a.session)
    assert b.welcome["resumed"] is True
    notice = a.wait("notice")
    assert notice["reason"] == "replaced"
    with pytest.raises(ConnectionClosed):  # the first tab's connection is closed
        a.collect(0.5) and a.recv(2.0)
    assert a.ws.close_code == 4000
    assert_alive(b)


def test_the_page_chooses_which_loop_of_a_mimo_plant_the_analysis_shows(live_server, lab):
    c = lab(live_server)
    st = c.request({"type": "set_plant", "name": "two_tanks"})
    pvs = [pv for _, pv in st["pairing"]]
    assert len(pvs) == 2
    c.send({"type": "analyse", "pv": pvs[1]})
    shown = c.wait("analysis", where=lambda m: m.get("pair", {}).get("pv") == pvs[1])
    assert [list(p) for p in shown["pairs"]] == [list(p) for p in st["pairing"]]
    # The choice sticks for the analyses that follow a change.
    c.send({"type": "set_params", "target": "controller", "values": {"Kc": 3}})
    again = c.wait("analysis")
    assert again["pair"]["pv"] == pvs[1]
    c.send({"type": "analyse", "pv": "nope"})
    err = c.wait("error")
    assert err["field"] == "pv" and "nope" in err["message"]


def test_at_a_divergence_every_frame_arrives_in_time_order_before_stopped(live_server, lab):
    # x' = 50 x (both tanks made unstable) at full speed: a blow-up within a tick of several
    # periods, whose good rows must reach the page in order and before "stopped".
    c = lab(live_server)
    c.request({"type": "set_plant", "name": "two_tanks"})
    c.request({"type": "set_params", "target": "plant", "values": {"a11": 50, "a22": 50}})
    c.request({"type": "set_bias", "mv": "q1", "value": 1})
    c.request({"type": "set_speed", "factor": 0})
    c.send({"type": "run"})
    c.wait("stopped", timeout=20)
    kinds = [m["type"] for m in c.messages]
    frames = [m for m in c.messages if m["type"] == "frame" and m["rows"]]
    assert frames and kinds.index("stopped") > kinds.index("frame")
    assert all(kinds.index("stopped") > i for i, m in enumerate(c.messages)
               if m["type"] == "frame" and m["rows"])
    times = [row[0] for f in frames for row in f["rows"]]
    assert times == sorted(times) and len(set(times)) == len(times)
