"""`vcl check --render` (issue 10): a plant's animation is drawn in headless Chromium through
the real server; one that throws while it draws is named at its `animation` line, one that
draws passes."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from vcl.authoring import check_path
from vcl.authoring_render import find_chromium


@pytest.fixture(autouse=True)
def _needs_chromium() -> None:
    if find_chromium() is None and os.environ.get("VCL_REQUIRE_BROWSER") != "1":
        pytest.skip("no Chromium to draw with (apt-get install chromium)")

PLANT = '''"""A first-order lag with an animation."""

from vcl import Plant, Variable, register_plant


@register_plant
class Lag(Plant):
    name = "NAME"
    title = "NAME"
    doc = "y' = u - y"
    states = (Variable("y", "y", "", "#1f77b4", "state"),)
    inputs = (Variable("u", "u", "", "#d62728", "mv"),)
    outputs = (Variable("y", "y", "", "#1f77b4", "pv"),)
    pairings = {"u": ("y",)}
    animation = ("export default function create(root) { root.textContent = 'lag'; "
                 "return { update(v) { BODY } }; }")

    def f(self, t, x, u, d, p):
        return [u[0] - x[0]]
'''


def test_an_animation_that_throws_is_found_at_its_line(tmp_path: Path):
    (tmp_path / "drawn.py").write_text(PLANT.replace("NAME", "drawn_lag").replace(
        "BODY", "root.title = String(v.y ?? 0);"))
    bad = tmp_path / "broken.py"
    bad.write_text(PLANT.replace("NAME", "broken_lag").replace(
        "BODY", "if (v.y !== undefined) throw new Error('cannot draw ' + v.y);"))
    passed, findings = check_path(tmp_path, run_steps=0, render=True)
    assert passed == ["plant 'drawn_lag'"], (passed, findings)
    (f,) = findings
    line = next(i for i, t in enumerate(bad.read_text().splitlines(), 1) if "animation =" in t)
    assert (Path(f.file).name, f.line, f.name) == ("broken.py", line, "plant 'broken_lag'")
    assert f.message.startswith("the animation fails in Chromium: animation update failed")


def test_vcl_check_draws_by_default_and_says_when_it_does_not(tmp_path: Path, capsys):
    from vcl.cli import main

    module = tmp_path / "unloadable.py"
    # A syntax error in the animation: the lab's page falls back to bar gauges.
    module.write_text(PLANT.replace("NAME", "unloadable_lag").replace("BODY", "} }"))
    assert main(["check", str(module), "--steps", "0"]) == 1
    out = capsys.readouterr().out
    line = next(i for i, t in enumerate(module.read_text().splitlines(), 1) if "animation =" in t)
    assert f"unloadable.py:{line}: plant 'unloadable_lag': the animation fails in Chromium: " \
        "animation of unloadable_lag failed to load; using bar gauges" in out, out
    assert main(["check", str(module), "--steps", "0", "--no-render"]) == 0
    captured = capsys.readouterr()
    assert "plant 'unloadable_lag': OK" in captured.out
    assert "animations not drawn: --no-render was given" in captured.err


def test_one_renderer_draws_every_round(tmp_path: Path):
    """`vcl check --watch` keeps one Chromium: a module fixed between two rounds passes."""
    from vcl.authoring_render import Renderer

    module = tmp_path / "mended.py"
    module.write_text(PLANT.replace("NAME", "mended_lag").replace(
        "BODY", "throw new Error('not yet');"))
    with Renderer() as renderer:
        assert renderer.skipped() is None
        (f,) = check_path(module, run_steps=0, render=True, renderer=renderer)[1]
        assert f.message == "the animation fails in Chromium: animation update failed Error: " \
            "not yet", f.message
        module.write_text(PLANT.replace("NAME", "mended_lag").replace("BODY", ""))
        assert check_path(module, run_steps=0, render=True, renderer=renderer) == (
            ["plant 'mended_lag'"], [])
