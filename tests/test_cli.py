"""The ``vcl`` command line: run, list, serve's errors, and one real process of the script."""

from __future__ import annotations

import csv
import io
import json
import shutil
import socket
import subprocess
import sys
import textwrap

import control
import numpy as np
import pytest

from tests._helpers import PLUGINS
from vcl.cli import main


def read_export(text: str) -> tuple[list[str], list[str], np.ndarray]:
    comments = [ln for ln in text.splitlines() if ln.startswith("#")]
    body = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    rows = list(csv.reader(io.StringIO("\n".join(body))))
    data = np.array([[float(c) if c else np.nan for c in r] for r in rows[1:]])
    return comments, rows[0], data


def test_run_writes_the_closed_loop_that_python_control_predicts(tmp_path):
    out = tmp_path / "run.csv"
    status = main(["run", "--plant", "dc_motor", "--controller", "pid", "--mode", "auto",
                   "--pv", "omega", "--set", "Kc=2", "--set", "tau_i=0.5",
                   "--setpoint", "step:value=1,at=0.5", "--duration", "10", "--out", str(out)])
    assert status == 0
    comments, header, data = read_export(out.read_text(encoding="utf-8"))
    assert header[0] == "t" and {"theta", "omega", "i", "V", "TL", "r", "e"} <= set(header)
    assert any("Kc = 2" in c for c in comments) and any("auto" in c for c in comments)
    t, omega = data[:, 0], data[:, header.index("omega")]
    assert t[-1] == pytest.approx(10.0)
    # Independent reference: the DESIGN.md transfer function in a unity loop with PI control.
    s = control.tf("s")
    J, b, K, R, L = 0.01, 0.1, 0.01, 1.0, 0.5
    G = K / ((J * s + b) * (L * s + R) + K**2)
    C = 2.0 * (1 + 1 / (0.5 * s))
    after = t >= 0.5
    _, y = control.step_response(control.feedback(C * G, 1), T=t[after] - 0.5)
    ref = np.zeros_like(t)
    ref[after] = y
    np.testing.assert_allclose(omega, ref, atol=3e-4)  # a step inside one RK step
    assert omega[-1] > 0.9  # it did follow the set point
    e = data[:, header.index("e")]
    np.testing.assert_allclose(e, data[:, header.index("r")] - omega, atol=1e-12)


def test_run_ascii_and_manual_with_signals(capsys):
    status = main(["run", "--duration", "1", "--format", "ascii", "--mv", "ramp:slope=2",
                   "--disturbance", "TL@step:value=0.001,at=0.505", "--bias", "V=1"])
    assert status == 0
    text = capsys.readouterr().out
    lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")]
    header = lines[0].split()
    data = np.array([[float(x) for x in ln.split()] for ln in lines[1:]])
    t, v = data[:, 0], data[:, header.index("V")]
    np.testing.assert_allclose(v, 1 + 2 * t, atol=1e-9)  # bias + ramp
    tl = data[:, header.index("TL")]
    np.testing.assert_allclose(tl, np.where(t >= 0.505, 0.001, 0.0))


def test_list_json_parses_and_describes_the_parameters(capsys):
    assert main(["list", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    motor = next(p for p in data["plants"] if p["name"] == "dc_motor")
    J = next(p for p in motor["parameters"] if p["name"] == "J")
    assert (J["unit"], J["default"], J["min"], J["max"]) == ("kg·m²", 0.01, 1e-4, 1.0)
    assert any(c["name"] == "pid" for c in data["controllers"])
    assert isinstance(data["problems"], list)


def test_list_reports_modules_that_failed(capsys):
    assert main(["list", "--plugins", str(PLUGINS / "broken")]) == 0
    out = capsys.readouterr().out
    assert "plant integrator" in out
    assert "skipped modules:" in out and "raises_on_import.py" in out


@pytest.mark.parametrize(("argv", "message"), [
    (["--set", "Kcc=2"], "unknown parameter 'Kcc'"),
    (["--set", "Kcc=2"], "did you mean 'Kc'"),
    (["--set", "Kc"], "expected NAME=VALUE"),
    (["--set", "Kc=fast"], "not a number"),
    (["--set", "Kc=1e9"], "controller.Kc: 1e+09 is out of range"),
    (["--set", "plant.Kc=1"], "unknown plant parameter 'Kc'"),
    (["--plant", "dc_moter"], "did you mean 'dc_motor'"),
    (["--setpoint", "stp:value=1"], "unknown signal 'stp'"),
    (["--disturbance", "TX@step"], "unknown disturbance 'TX'"),
    (["--pv", "current"], "cannot be paired with 'current'"),
    (["--dt", "0"], "--dt"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, message):
    assert main(["run", "--duration", "0.1", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_a_name_both_modules_have_must_be_qualified(tmp_path, capsys):
    (tmp_path / "tau_ctrl.py").write_text(textwrap.dedent('''
        import numpy as np
        from vcl import Controller, Parameter, register_controller

        @register_controller
        class Lag(Controller):
            name = "tau_gain"
            title = "Gain with a tau"
            doc = "u = bias + e"
            parameters = (Parameter("tau", "tau", "s", 1.0, 0.1, 10.0),)

            def output(self, xc, sig, p, dt):
                return [sig.bias[j] + (sig.r[j] - sig.y[j]) for j in range(self.n_loops)]

            def initial_state(self, sig, p, dt):
                return np.zeros(0), np.asarray(sig.u) - (sig.r - sig.y)
    '''))
    base = ["run", "--plugins", str(PLUGINS / "good"), "--plugins", str(tmp_path),
            "--plant", "first_order", "--controller", "tau_gain", "--duration", "0.1"]
    assert main([*base, "--set", "tau=2"]) == 2
    assert "write plant.tau= or controller.tau=" in capsys.readouterr().err
    out = tmp_path / "ok.csv"
    assert main([*base, "--set", "plant.tau=2", "--set", "controller.tau=3", "--out",
                 str(out)]) == 0
    text = out.read_text(encoding="utf-8")
    assert "tau = 2 s" in text and "tau = 3 s" in text


def test_serve_on_a_busy_port_is_one_line(capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert main(["serve", "--port", str(port)]) == 2
    err = capsys.readouterr().err
    assert f"port {port} on 127.0.0.1 is already in use" in err and err.count("\n") == 1


def test_serve_rejects_a_bad_lock(capsys):
    assert main(["serve", "--lock", "mode=cruise"]) == 2
    assert "--lock mode" in capsys.readouterr().err


def test_the_installed_script_runs_and_fails_cleanly(tmp_path):
    exe = shutil.which("vcl") or pytest.skip("the vcl script is not on PATH")
    ok = subprocess.run([exe, "list", "--json"], capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0 and json.loads(ok.stdout)["plants"]
    bad = subprocess.run([exe, "run", "--set", "Kcc=2"], capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [
        bad.stderr.strip()] and "did you mean 'Kc'" in bad.stderr


def test_no_command_prints_help(capsys):
    assert main([]) == 2
    assert "serve" in capsys.readouterr().out


def test_python_dash_m_works():
    res = subprocess.run([sys.executable, "-m", "vcl.cli", "--version"], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0 and res.stdout.startswith("vcl ")


def test_bench_reports_its_figures_as_json(capsys):
    # Not a timed test: it checks that the figures exist and are consistent, not how fast.
    assert main(["bench", "--quick", "--no-server", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    step = data["step_us"]
    assert 0 < step["kernel"] and 0 < step["engine"]
    assert data["realtime_factor"] == pytest.approx(1e-3 / (step["engine"] * 1e-6))
    assert data["sessions_at_realtime"] is None and data["server_error"] is None


def test_bench_rejects_a_bad_ladder(capsys):
    assert main(["bench", "--ladder", "10,x"]) == 2
    assert "--ladder" in capsys.readouterr().err


def test_serve_prints_the_address_and_serves_the_page(tmp_path):
    import re
    import urllib.request

    proc = subprocess.Popen(
        [sys.executable, "-m", "vcl.cli", "serve", "--port", "0", "--plugins",
         str(PLUGINS / "good"), "--lock", "mode=manual"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()  # type: ignore[union-attr]
        match = re.search(r"http://127\.0\.0\.1:(\d+)", line)
        assert match, line
        url = match.group(0)
        with urllib.request.urlopen(url + "/", timeout=30) as res:
            assert res.status == 200 and "<html" in res.read().decode().lower()
        with urllib.request.urlopen(url + "/modules/plant/dc_motor/animation.js",
                                    timeout=30) as res:
            assert res.status == 200
        with urllib.request.urlopen(url + "/api/catalog", timeout=30) as res:
            catalog = json.loads(res.read().decode())
        assert "first_order" in json.dumps(catalog["plants"])  # --plugins reached the server
        from websockets.sync.client import connect

        with connect(url.replace("http://", "ws://") + "/ws", max_size=None) as ws:
            ws.send(json.dumps({"type": "hello", "session": None}))
            welcome = json.loads(ws.recv(timeout=30))
        assert welcome["state"]["locks"] == {"mode": "manual"}  # and so did --lock
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def test_serve_workers_default_to_one_process_and_alone_to_one_per_core():
    import os

    from vcl.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(["serve"]).workers == 1  # the quick start: nothing else needed
    cores = os.cpu_count() or 1
    assert parser.parse_args(["serve", "--workers", "--port", "8000"]).workers == cores
    assert parser.parse_args(["serve", "--workers", "auto"]).workers == cores
    assert parser.parse_args(["serve", "--workers", "3"]).workers == 3
