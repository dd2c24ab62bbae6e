"""`vcl check --render` (issue 10): a plant's animation is drawn in headless Chromium through
the real server; one that throws while it draws is named at its `animation` line, one that
draws passes."""

from __future__ import annotations

from pathlib import Path

from vcl.authoring import check_path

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
