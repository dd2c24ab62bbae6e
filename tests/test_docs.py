"""The documentation's examples work: the code in docs/authoring.md keeps the contract, the
signal examples of docs/user-guide.md parse, and the README's quick start is two commands."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from vcl.checks import check_controller, check_plant
from vcl.cli import main
from vcl.registry import Registry
from vcl.signals import parse_signal

DOCS = Path(__file__).resolve().parents[1] / "docs"
README = DOCS.parent / "README.md"


def blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", text, re.S)


def test_the_authoring_examples_register_and_keep_the_contract(tmp_path):
    text = (DOCS / "authoring.md").read_text(encoding="utf-8")
    modules = [b for b in blocks(text, "python") if "@register_" in b]
    assert len(modules) >= 2
    for k, code in enumerate(modules):
        (tmp_path / f"example_{k}.py").write_text(code, encoding="utf-8")
    reg = Registry.discover([tmp_path], entry_points=False)
    assert not reg.problems, reg.problems
    check_plant(reg.plant("tank"))
    check_controller(reg.controller("p_only"))


def test_the_entry_point_example_is_valid_toml():
    import tomllib

    text = (DOCS / "authoring.md").read_text(encoding="utf-8")
    toml = [b for b in blocks(text, "toml") if "vcl.plants" in b]
    data = tomllib.loads(toml[0].replace("\n   ", "\n"))
    assert set(data["project"]["entry-points"]) == {"vcl.plants", "vcl.controllers"}


def signal_examples() -> list[str]:
    text = (DOCS / "user-guide.md").read_text(encoding="utf-8")
    section = text.split("## Signals", 1)[1].split("\n## ", 1)[0]
    found = re.findall(r"`((?:[A-Za-z_]+@)?(?:constant|step|ramp|sine|square|pulse|sawtooth)"
                       r":[^`]*)`", section)
    return [f.split("@", 1)[-1].strip("'") for f in found]


@pytest.mark.parametrize("text", signal_examples())
def test_every_signal_example_of_the_user_guide_parses(text):
    parse_signal(text)


def test_the_user_guide_vcl_run_example_runs(tmp_path):
    text = (DOCS / "user-guide.md").read_text(encoding="utf-8")
    cmd = next(b for b in blocks(text, "bash") if b.startswith("vcl run"))
    argv = shlex.split(cmd.replace("\\\n", " "))[1:]
    out = tmp_path / "run.csv"
    argv[argv.index("--out") + 1] = str(out)
    argv[argv.index("--duration") + 1] = "1"
    assert main(argv) == 0 and out.read_text(encoding="utf-8").startswith("#")


def test_the_readme_quick_start_is_two_commands():
    text = README.read_text(encoding="utf-8")
    quick = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    commands = [ln for b in blocks(quick, "bash") for ln in b.splitlines() if ln.strip()]
    assert commands == ["pip install . && vcl serve", "pip install '.[test]' && python -m pytest"]
    ci = (DOCS.parent / ".ci" / "run").read_text(encoding="utf-8")
    assert commands[1] in ci and "set -euo pipefail" in ci and "VCL_REQUIRE_BROWSER=1" in ci


def test_the_readme_names_every_built_in_module_and_the_swarms_range():
    """The README's first paragraph is what the lab ships: each built-in plant and controller
    (by its title's first words) and the swarm's declared range of robots."""
    from vcl.registry import Registry

    intro = " ".join(README.read_text(encoding="utf-8").split("## Quick start")[0].split())
    names = {"dc_motor": "DC motor", "fopdt": "FOPDT", "cstr": "CSTR", "two_tanks": "two "
             "interacting tanks", "tank_cascade": "cascade of n tanks", "linear": "appendix "
             "B.2.3", "swarm": "unicycle robots", "pid": "PID", "pi2": "PI²",
             "mpc": "offset-free MPC", "lqr": "LQR", "flocking": "flocking law"}
    reg = Registry.discover(entry_points=False)
    assert set(reg.plants) | set(reg.controllers) == set(names)
    for text in names.values():
        assert text in intro, text
    n = next(p for p in reg.plants["swarm"].parameters if p.name == "N")
    assert f"swarm of {int(n.min)} to {int(n.max)} unicycle robots" in intro
