"""Discovery of plant and controller modules: built-ins, plugin folders, entry points."""

from __future__ import annotations

import sys
import textwrap

import pytest

from tests._helpers import PLUGINS
from vcl.registry import Registry, UnknownModule


def test_builtins_are_discovered():
    reg = Registry.discover(entry_points=False)
    assert "dc_motor" in reg.plants
    assert "pid" in reg.controllers
    assert reg.origins[("plant", "dc_motor")].endswith("dc_motor.py")


def test_a_broken_plugin_folder_registers_the_good_module_and_reports_the_others():
    reg = Registry.discover([PLUGINS / "broken"], entry_points=False)
    assert "integrator" in reg.plants
    assert "dc_motor" in reg.plants  # the built-ins are untouched
    problems = {p.origin.rsplit("/", 1)[-1]: p.message for p in reg.problems}
    assert "failed to import" in problems["raises_on_import.py"]
    assert "broken on purpose" in problems["raises_on_import.py"]
    assert "exits on purpose" in problems["exits_on_import.py"]
    assert "f returns 2 values for 1 states" in problems["wrong_length.py"]
    assert "colour 'blue'" in problems["bad_colour.py"]
    assert "_helper.py" not in problems  # helpers are never imported
    for name in ("wrong_length", "bad_colour"):
        assert name not in reg.plants


def test_a_missing_plugin_folder_is_a_problem_not_a_crash(tmp_path):
    reg = Registry.discover([tmp_path / "nope"], entry_points=False)
    assert any("not found" in p.message for p in reg.problems)
    assert "dc_motor" in reg.plants


def _first_order(name: str, title: str, rhs: str, imports: str = "") -> str:
    """The source of a plugin plant dx/dt = rhs with one state, input and output."""
    return textwrap.dedent(f'''
        from vcl import Plant, Variable, register_plant
        {imports}

        @register_plant
        class Plugin(Plant):
            name = "{name}"
            title = "{title}"
            doc = "x"
            states = (Variable("x", "x", "", "#000000", "state"),)
            inputs = (Variable("u", "u", "", "#000000", "mv"),)
            outputs = (Variable("x", "x", "", "#000000", "pv"),)
            pairings = {{"u": ("x",)}}

            def f(self, t, x, u, d, p):
                return [{rhs}]
    ''')


def test_a_second_module_with_a_taken_name_is_skipped(tmp_path):
    (tmp_path / "again.py").write_text(_first_order("dc_motor", "Another motor", "u[0]"))
    reg = Registry.discover([tmp_path], entry_points=False)
    assert reg.plants["dc_motor"].title == "DC motor"
    assert any("already registered" in p.message for p in reg.problems)


def test_a_module_may_be_a_package_with_helpers_beside_it(tmp_path):
    """An instructor's plant split over files: the package imports its helper relatively, and a
    package that fails to import is a problem, with none of its submodules left behind."""
    pkg = tmp_path / "lag"
    pkg.mkdir()
    (pkg / "gains.py").write_text("GAIN = 3.0\n")
    (pkg / "__init__.py").write_text(_first_order("lag_pkg", "A lag in a package",
                                                  "GAIN * u[0] - x[0]", "from .gains import GAIN"))
    bad = tmp_path / "bad_pkg"
    bad.mkdir()
    (bad / "helper.py").write_text("X = 1\n")
    (bad / "__init__.py").write_text("from .helper import X\nraise RuntimeError('no')\n")
    (tmp_path / "not_a_module").mkdir()  # a folder without __init__.py is not one
    reg = Registry.discover([tmp_path], entry_points=False)
    assert reg.plants["lag_pkg"]().f(0, [0.0], [1.0], [], {}) == [3.0]
    problems = {p.origin.rsplit("/", 1)[-1]: p.message for p in reg.problems}
    assert "RuntimeError: no" in problems["bad_pkg"]
    assert "not_a_module" not in problems
    assert not [m for m in sys.modules if m.endswith(".bad_pkg.helper")]


def test_builtin_packages_import_under_their_installed_names():
    """controllers/pi2/ is `vcl.controllers.pi2` from a checkout as when installed, so its
    tuning has one module whoever imports it first (the registry or a test)."""
    import vcl.controllers.pi2.itae as itae

    reg = Registry.discover(entry_points=False)
    assert reg.controllers["pi2"].__module__ == "vcl.controllers.pi2"
    assert sys.modules["vcl.controllers.pi2"].itae is itae


def test_unknown_names_suggest_the_closest():
    reg = Registry.discover(entry_points=False)
    with pytest.raises(UnknownModule, match="did you mean 'dc_motor'"):
        reg.plant("dc_moter")
    with pytest.raises(UnknownModule, match="did you mean 'pid'"):
        reg.controller("pdi")


@pytest.fixture
def installed_dist(tmp_path, monkeypatch):
    """A real (tiny) installed distribution with vcl entry points on a temporary sys.path."""
    site = tmp_path / "site"
    pkg = site / "vcl_thirdparty"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "tank.py").write_text(textwrap.dedent('''
        from vcl import Parameter, Plant, Variable, register_plant

        @register_plant
        class Tank(Plant):
            name = "tp_tank"
            title = "Third-party tank"
            doc = "$$A \\\\dot h = q$$"
            parameters = (Parameter("A", "A", "m^2", 1.0, 0.1, 10.0),)
            states = (Variable("h", "h", "m", "#1f77b4", "state"),)
            inputs = (Variable("q", "q", "m^3/s", "#d62728", "mv"),)
            outputs = (Variable("h", "h", "m", "#1f77b4", "pv"),)
            pairings = {"q": ("h",)}

            def f(self, t, x, u, d, p):
                return [u[0] / p["A"]]
    '''))
    (pkg / "ctrl.py").write_text(textwrap.dedent('''
        import numpy as np
        from vcl import Controller, Parameter, register_controller

        @register_controller
        class OnOff(Controller):
            name = "tp_gain"
            title = "Third-party gain"
            doc = "u = bias + k e"
            parameters = (Parameter("k", "k", "", 1.0, 0.0, 10.0),)

            def output(self, xc, sig, p, dt):
                return [sig.bias[j] + p["k"] * (sig.r[j] - sig.y[j]) for j in range(self.n_loops)]

            def initial_state(self, sig, p, dt):
                return np.zeros(0), np.asarray(sig.u) - p["k"] * (sig.r - sig.y)
    '''))
    (pkg / "bad.py").write_text("raise ImportError('missing dependency of a plugin')\n")
    info = site / "vcl_thirdparty-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: vcl-thirdparty\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(textwrap.dedent('''
        [vcl.plants]
        tank = vcl_thirdparty.tank
        [vcl.controllers]
        gain = vcl_thirdparty.ctrl:OnOff
        broken = vcl_thirdparty.bad
    '''))
    monkeypatch.syspath_prepend(str(site))
    yield site
    for name in [m for m in sys.modules if m.startswith("vcl_thirdparty")]:
        del sys.modules[name]


def test_entry_points_of_an_installed_package_register(installed_dist):
    reg = Registry.discover()
    assert "tp_tank" in reg.plants
    assert "tp_gain" in reg.controllers
    assert reg.origins[("controller", "tp_gain")].startswith("entry point gain")
    broken = [p for p in reg.problems if "broken" in p.origin]
    assert broken and "missing dependency of a plugin" in broken[0].message


def test_entry_points_can_be_switched_off(installed_dist):
    reg = Registry.discover(entry_points=False)
    assert "tp_tank" not in reg.plants
