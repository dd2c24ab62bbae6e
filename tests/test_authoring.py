"""Authoring that checks itself (issue 10): `vcl check` names the file, the line and the module
of each problem in a sentence, and `--watch` checks again on every save.

The reference for each line is the module's own text: the line that holds what the message
names (found by reading the file here, not by the checker's code).
"""

from __future__ import annotations

import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from vcl.authoring import check_path
from vcl.cli import main

BROKEN = Path(__file__).parent / "plugins" / "broken"
GOOD = Path(__file__).parent / "plugins" / "good"

UNSTABLE = '''"""x' = x: it leaves any start but 0."""

from vcl import Plant, Variable, register_plant


@register_plant
class Unstable(Plant):
    name = "unstable"
    title = "Unstable"
    doc = "x' = x"
    states = (Variable("x", "x", "", "#1f77b4", "state"),)
    inputs = (Variable("u", "u", "", "#d62728", "mv"),)
    outputs = (Variable("x", "x", "", "#1f77b4", "pv"),)
    pairings = {"u": ("x",)}

    def x0(self):
        return [1.0]

    def f(self, t, x, u, d, p):
        return [x[0] + u[0]]
'''


def _line_of(path: Path, text: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if text in line)


def test_each_problem_is_named_by_file_line_and_module():
    passed, findings = check_path(BROKEN, run_steps=0)
    by_file = {Path(f.file).name: f for f in findings}
    colour = by_file["bad_colour.py"]
    assert colour.line == _line_of(BROKEN / "bad_colour.py", '"blue", "state"')
    assert colour.name == "plant 'bad_colour'" and "colour 'blue' is not #rrggbb" in \
        colour.message
    length = by_file["wrong_length.py"]
    assert length.line == _line_of(BROKEN / "wrong_length.py", "def f(")
    assert "f returns 2 values for 1 states" in length.message
    raises = by_file["raises_on_import.py"]
    assert raises.line == _line_of(BROKEN / "raises_on_import.py", "raise RuntimeError")
    assert "cannot be imported (RuntimeError: this plugin is broken on purpose)" in \
        raises.message
    assert by_file["exits_on_import.py"].line == _line_of(BROKEN / "exits_on_import.py",
                                                          'sys.exit("')
    assert "plant 'integrator'" in passed  # good_plant.py, beside the broken ones


def test_a_syntax_error_and_a_plant_that_blows_up(tmp_path):
    bad = tmp_path / "typo.py"
    bad.write_text("from vcl import Plant\n\nclass A(Plant)\n    pass\n")
    (finding,) = check_path(bad)[1]
    assert (finding.line, finding.name) == (3, "typo.py")
    assert "a syntax error: expected ':'" in finding.message
    unstable = tmp_path / "unstable.py"
    unstable.write_text(UNSTABLE)
    (finding,) = check_path(unstable)[1]
    # x = e^t passes 1e9 at t = ln(1e9) = 20.7 s, well within 10^5 steps of 1 ms.
    assert "100,000 RK steps at the defaults in Manual do not stay finite" in finding.message
    assert "diverged at t = 20.7" in finding.message
    assert finding.line == _line_of(unstable, "def f(")


def test_vcl_check_prints_one_line_per_problem_and_its_status(capsys):
    assert main(["check", str(GOOD / "first_order.py"), "--steps", "1000"]) == 0
    assert "plant 'first_order': OK" in capsys.readouterr().out
    assert main(["check", str(BROKEN / "wrong_length.py")]) == 1
    out = capsys.readouterr().out
    line = _line_of(BROKEN / "wrong_length.py", "def f(")
    assert f"wrong_length.py:{line}: plant 'wrong_length': f returns 2 values" in out


def test_watch_checks_again_on_every_save(tmp_path):
    module = tmp_path / "lag.py"
    module.write_text((GOOD / "first_order.py").read_text())
    proc = subprocess.Popen([sys.executable, "-m", "vcl.cli", "check", "--watch", "--steps",
                             "0", str(module)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    lines: queue.Queue[str] = queue.Queue()
    # A reader thread, so that a watcher that prints nothing fails the test instead of hanging it.
    threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout], daemon=True).start()
    try:
        seen: list[str] = []

        def until(text: str, timeout: float = 120.0) -> None:
            deadline = time.monotonic() + timeout
            while (left := deadline - time.monotonic()) > 0:
                try:
                    line = lines.get(timeout=left)
                except queue.Empty:
                    break
                seen.append(line)
                if text in line:
                    return
            raise AssertionError(f"{text!r} never printed: {seen}")

        until("watching for changes")
        module.write_text(module.read_text().replace('"#1f77b4", "state"', '"navy", "state"'))
        until("colour 'navy' is not #rrggbb")
        assert f"lag.py:{_line_of(module, 'navy')}: plant 'first_order'" in seen[-1]
        module.write_text((GOOD / "first_order.py").read_text())
        until("plant 'first_order': OK")
    finally:
        proc.kill()
        proc.wait()


def test_a_linear_model_that_disagrees_with_f_is_named_and_a_drift_is_noted(tmp_path):
    """The reference is the plant's own analytic model K / (tau s + 1), written by hand here:
    given with twice the gain, it is refused at its line; given right, it passes."""
    text = (GOOD / "first_order.py").read_text()
    model = '''

    def linear_model(self, p):
        import control

        return control.ss([[-1 / p["tau"]]], [[GAIN * p["K"] / p["tau"]]], [[1.0]], [[0.0]])
'''
    right = tmp_path / "right.py"
    right.write_text(text + model.replace("GAIN", "1"))
    passed, findings = check_path(right, run_steps=0)
    assert not findings and passed == ["plant 'first_order'"]
    wrong = tmp_path / "wrong.py"
    wrong.write_text(text + model.replace("GAIN", "2"))
    (finding,) = check_path(wrong, run_steps=0)[1]
    assert finding.line == _line_of(wrong, "def linear_model(")
    # At 0 rad/s the true gain is K = 2 and the wrong model's 2K = 4: (4 - 2) / 2 = 1.
    assert "differ by 1 (relative) at 0 rad/s" in finding.message
    drifting = tmp_path / "drifting.py"
    drifting.write_text(text + "\n    def x0(self):\n        return [1.0]\n")
    (note,) = check_path(drifting, run_steps=0)[0]
    # dy/dt = (-y + K u) / tau = -1 at y = 1, u = 0.
    assert note == "plant 'first_order' (note: not at rest at its defaults: dy/dt = -1 at " \
        "x0, u0 (a step response then starts on a drift))"


def test_a_registered_module_is_checked_by_its_name(capsys):
    assert main(["check", "pid", "--steps", "0"]) == 0
    out = capsys.readouterr().out
    assert "controllers/pid.py: controller 'pid': OK" in out
    assert main(["check", "no_such_module"]) == 2
    assert "neither a file or folder nor a registered module (known: " in \
        capsys.readouterr().err


def test_the_render_gives_an_animation_the_state_the_lab_page_gives():
    """`vcl check` draws on a tiny page of its own: the state it hands the animation must
    be the lab's state message (validated by the server's own model), and the frames the
    last recorded rows."""
    from vcl.authoring_render import _frames, page_state
    from vcl.engine import Simulation
    from vcl.messages import State
    from vcl.registry import Registry

    reg = Registry.discover(entry_points=False)
    sim = Simulation(reg.plant("dc_motor")(), reg.controller("pid")())
    state = State(**page_state(sim))
    assert (state.plant, state.running, state.plant_info["name"]) == ("dc_motor", True,
                                                                      "dc_motor")
    columns, rows = _frames(sim, 5)
    assert columns == sim.history.columns and len(rows) == 5
    assert rows[-1][columns.index("t")] == pytest.approx(sim.t - sim.settings.record_every
                                                         * sim.settings.dt)
