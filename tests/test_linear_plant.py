"""Linear plants from matrices (plants/linear): presets, exact discrete simulation, TOML files,
and the MPC on the seed's discrete reactor."""

from __future__ import annotations

import control
import numpy as np
import pytest
from vcl.plants.linear import load_toml_folder, plant_class
from vcl.plants.linear.spec import PRESETS
from vcl.plants.linear.toml_spec import LinearFileError, load_spec

from vcl.checks import check_plant
from vcl.controller import ControlStructure
from vcl.engine import ConfigError, Simulation
from vcl.registry import Registry
from vcl.signals import Signal

REG = Registry.discover(entry_points=False)


def test_every_preset_keeps_the_contract_and_runs():
    cls = REG.plant("linear")
    check_plant(cls)
    for preset in range(1, len(PRESETS) + 1):
        sim = Simulation(cls({"preset": preset}), REG.controller("pid")())
        sim.advance(3000)
        cols, data = sim.history.table()
        values = [j for j, c in enumerate(cols) if c not in ("r", "e") and c[:2] not in
                  ("r_", "e_")]  # r and e are empty in Manual
        assert np.all(np.isfinite(data[:, values]))


def test_discrete_plant_moves_exactly_at_its_samples():
    """Rawlings plant A under a unit step of u from t = 0: the engine's outputs on the record
    grid equal the recursion x(k+1) = A x(k) + B u(k), held between samples."""
    sim = Simulation(REG.plant("linear")({"preset": 4}), REG.controller("pid")())
    sim.set_bias("u1", 1.0)
    sim.advance(8000)
    cols, data = sim.history.table()
    A = np.array([[4 / 3, -2 / 3], [1, 0]])
    C = np.array([-2 / 3, 1])
    x, ys = np.zeros(2), []
    for _ in range(8):
        ys.append(C @ x)
        x = A @ x + np.array([1.0, 0.0])
    t, y = data[:, 0], data[:, cols.index("y1")]
    for k in range(8):
        inside = (t >= k - 1e-9) & (t < k + 1 - 1e-9)
        assert np.all(y[inside] == pytest.approx(ys[k], abs=1e-14)), k


def test_continuous_preset_matches_python_control():
    sim = Simulation(REG.plant("linear")({"preset": 1}), REG.controller("pid")())
    sim.set_bias("q1", 1.0)
    sim.advance(3000)
    cols, data = sim.history.table()
    sys = control.ss([[-3, 2], [4, -5]], [[1], [0]], np.eye(2), 0)
    t = data[:, 0]
    ref = control.forced_response(sys, t, np.ones_like(t)).outputs
    assert np.max(np.abs(data[:, cols.index("y1")] - ref[0])) < 1e-9
    assert np.max(np.abs(data[:, cols.index("y2")] - ref[1])) < 1e-9


@pytest.mark.slow
def test_mpc_on_the_discrete_reactor_is_offset_free_with_a_gain_mismatch():
    """Figure 4-2's experiment through the engine: the seed's CSTR with its plant's B 20 %
    above the model's, row 1 with the weights of (4-102), set-point steps, then the
    disturbance (4-101) at t = 175."""
    sim = Simulation(REG.plant("linear")({"preset": 2, "gain": 1.2}),
                     REG.controller("mpc")({"row": 1, "Np": 12, "Nc": 3}))
    sim.set_structure(ControlStructure(("Tc", "F"), ("yc", "yh")))
    assert sim.controller.params["Ts"] == 1.0  # the plant's own sample time
    sim.set_controller_params({"Q_yc": 10, "Q_yh": 1, "S_yc": 10, "S_yh": 1, "R_Tc": 0.5,
                               "R_F": 0.5, "scaled": 0})
    # The seed's weights on the seed's variables: the law is the one of (4-35)-(4-37).
    from vcl.controllers.mpc.core import Law, Model, Variant, Weights

    A, B, _ = (np.asarray(m) for m in PRESETS[2].model())
    ref = Law(Model(A, B, np.eye(3)[[0, 2]]), Variant.of_row(1), 12, 3,
              Weights.of([10, 1], [0.5, 0.5], [10, 1]))

    sim.set_mode("auto")
    assert np.allclose(sim.controller.law().K, ref.K, rtol=1e-12, atol=1e-12)
    sim.set_signal("setpoint:yc", Signal("step", amplitude=0.02, start=20))
    sim.set_signal("setpoint:yh", Signal("step", amplitude=0.02, start=70))
    sim.set_signal("disturbance:d", Signal("step", amplitude=1.0, start=175))
    sim.advance(600_000)
    cols, data = sim.history.table()
    e = data[:, [cols.index("e_yc"), cols.index("e_yh")]]
    t = data[:, 0]
    assert np.max(np.abs(e[(t > 176) & (t < 185)])) > 1e-3  # the disturbance is felt
    assert np.max(np.abs(e[t > 590])) < 1e-8  # and leaves no offset


def test_mpc_sample_time_must_be_a_multiple_of_the_plants():
    sim = Simulation(REG.plant("linear")({"preset": 5}), REG.controller("mpc")({"row": 1}))
    with pytest.raises(ConfigError, match="multiple"):
        sim.set_controller_params({"Ts": 1.5})
        sim.set_mode("auto")


GOOD = """title = "Two-state example"
Ts = 0.5
A = [[0.9, 0.1], [0.0, 0.8]]
B = [[0.0], [0.5]]
C = [[1.0, 0.0]]
Bd = [1.0, 0.0]
states = ["x1", { name = "x2", unit = "m" }]
inputs = [{ name = "q", unit = "m3/s", range = [0.0, 2.0] }]
outputs = ["level"]
x0 = [0.1, 0.0]
"""


def test_toml_plant(tmp_path):
    (tmp_path / "example.toml").write_text(GOOD)
    reg = Registry()
    load_toml_folder(reg, tmp_path)
    assert not reg.problems, reg.problems
    cls = reg.plant("example")
    plant = cls()
    assert plant.title == "Two-state example" and plant.sample_time() == 0.5
    assert [v.name for v in plant.inputs] == ["q"] and plant.inputs[0].unit == "m3/s"
    sim = Simulation(plant, REG.controller("pid")())
    sim.set_bias("q", 1.0)
    sim.advance(1000)  # two samples
    assert np.allclose(sim.x, [[0.9, 0.1], [0, 0.8]] @ (np.array([0.09, 0.5])) + [0, 0.5])


@pytest.mark.parametrize(("text", "line", "key", "words"), [
    (GOOD.replace("B = [[0.0], [0.5]]", "B = [[0.0]]"), 4, "B", "has 1 rows"),
    (GOOD.replace("C = [[1.0, 0.0]]", "C = [[1.0, nan]]"), 5, "C", "finite"),
    (GOOD + "Foo = 1\n", 11, "Foo", "unknown key"),
    (GOOD.replace("x0 = [0.1, 0.0]", "x0 = [0.1]"), 10, "x0", "one per state"),
    (GOOD.replace('outputs = ["level"]', 'outputs = ["r"]'), 9, "outputs", "reserved"),
    (GOOD.replace("Ts = 0.5", "Ts = 0.5 0.5"), 2, "", "not valid TOML"),
])
def test_malformed_toml_is_named_by_file_line_and_key(tmp_path, text, line, key, words):
    path = tmp_path / "broken.toml"
    path.write_text(text)
    with pytest.raises(LinearFileError) as info:
        load_spec(path)
    err = info.value
    assert (err.line, err.key) == (line, key), str(err)
    assert words in str(err) and str(err).startswith(f"{path}:{line}: ")
    reg = Registry()
    load_toml_folder(reg, tmp_path)  # a broken file is a load problem, never a crash
    assert [p.origin for p in reg.problems] == [str(path)] and not reg.plants


def test_plant_class_keeps_the_contract():
    check_plant(plant_class(PRESETS[6], "plant_c_copy"))


def test_analysis_takes_a_discrete_plant_as_it_is():
    """Plant C's poles are its A's eigenvalues in z (0.5, 0.6: stable), not those of A read
    as a continuous system; closed by the MPC, the loop's poles lie inside the unit circle."""
    from vcl.analysis import analyse

    sim = Simulation(REG.plant("linear")({"preset": 5}), REG.controller("mpc")({"row": 17}))
    out = analyse(sim)
    assert sorted(round(p["re"], 12) for p in out["poles"]) == [0.5, 0.5, 0.6, 0.6]
    assert out["summary"]["stability"] == "stable"
    assert any("discrete plant" in n for n in out["notes"])
    sim.set_mode("auto")
    sim.advance(3000)
    out = analyse(sim)
    assert "error" not in out and out["summary"]["stability"] == "stable"
    assert all(abs(complex(p["re"], p["im"])) < 1 for p in out["poles"])


def test_plant_tab_shows_matrices_and_poles(tmp_path):
    from vcl.docs_render import render_markdown

    (tmp_path / "example.toml").write_text(GOOD)
    reg = Registry()
    load_toml_folder(reg, tmp_path)
    doc = reg.plant("example").doc
    assert "Poles (eigenvalues of $A$, in $z$): 0.9, 0.8." in doc
    assert "<math" in render_markdown(doc)
    assert "Rawlings plant C" in REG.plant("linear").doc and "0.5, 0.6, 0.5, 0.6" in \
        REG.plant("linear").doc


def test_a_plugin_folder_serves_its_toml_plants_and_reports_a_broken_one(tmp_path):
    """`vcl serve --plugins DIR` with matrices in TOML: the good file is a plant of the
    registry like any module, the broken one a load problem naming its file, line and key."""
    (tmp_path / "example.toml").write_text(GOOD)
    (tmp_path / "broken.toml").write_text(GOOD.replace("A = [[0.9, 0.1], [0.0, 0.8]]",
                                                       "A = [[0.9, 0.1]]"))
    reg = Registry.discover([tmp_path], entry_points=False)
    assert reg.plant("example")().sample_time() == 0.5
    assert "dc_motor" in reg.plants  # the built-ins are untouched
    [problem] = [p for p in reg.problems if p.origin.endswith("broken.toml")]
    assert "broken.toml:3" in problem.message and "A" in problem.message


def test_the_cstr_presets_absolute_units_are_those_its_matrices_have_against_the_reactor():
    """The reactor drawing of preset 2 shows offset + scale * deviation. The scales are the
    units in which the seed's matrices agree with the ZOH at 1 min of the nonlinear reactor
    (plants/cstr.py) at its published point: the level in 0.1 m (A's level column), the outlet
    flow in 0.001 m³/min (F's effect on the level, with that level unit), the disturbance an
    inlet flow in the same unit (its effect on the level is -F's); c, T and Tc as they are.
    The offsets are the published steady state, which the reactor's equations give to 3-4
    digits."""
    from vcl.analysis.linearise import linearise

    reactor = REG.plant("cstr")()
    sys, _ = linearise(reactor, reactor.x0(), reactor.u0(), np.zeros(1))
    zoh = control.c2d(control.ss(sys.A, sys.B[:, :2], sys.C, 0), 1.0, "zoh")
    Az, Bz = np.asarray(zoh.A), np.asarray(zoh.B)
    spec = PRESETS[2]
    absolute = {n: (a, o, k) for n, a, o, k in spec.absolute}
    h_unit = spec.A[1, 2] / Az[1, 2]  # metres per seed unit of level
    assert absolute["h"][2] == pytest.approx(h_unit, rel=0.01)
    f_unit = spec.B[2, 1] * h_unit / Bz[2, 1]  # m³/min per seed unit of flow
    assert absolute["F"][2] == pytest.approx(f_unit, rel=0.01)
    assert spec.Bd[2, 0] == -spec.B[2, 1]  # on the level, d is an inlet flow in F's unit
    assert absolute["d"] == ("dF0", 0.0, absolute["F"][2])
    for name in ("c", "T", "Tc"):
        assert absolute[name][2] == 1.0
    x, u = reactor.x0(), reactor.u0()
    assert absolute["c"][1] == pytest.approx(x[0], abs=5e-4)
    assert absolute["T"][1] == pytest.approx(x[1], abs=5e-3)
    assert absolute["h"][1] == pytest.approx(x[2], abs=1e-9)
    assert (absolute["Tc"][1], absolute["F"][1]) == tuple(u)
    # The outputs are drawn as the states they measure (C = I).
    assert [absolute[f"y{v}"][0] for v in "cTh"] == ["c", "T", "h"]
    info = REG.plant("linear").info(REG.plant("linear")({"preset": 2}))
    assert {a["name"] for a in info["absolute"]} == set(absolute)
    assert REG.plant("linear").info(REG.plant("linear")({"preset": 5}))["absolute"] is None


def test_the_time_unit_is_declared_once_and_followed(tmp_path):
    """Plant.time_unit: the CSTR and the linear CSTR preset run in minutes, the other presets
    and plants in seconds; an instructor's TOML file may say so (and nothing else); the MPC's
    sample time is in the plant's unit."""
    linear = REG.plant("linear")
    assert REG.plant("cstr").info()["time_unit"] == "min"
    assert REG.plant("dc_motor").info()["time_unit"] == "s"
    assert linear.info(linear({"preset": 2}))["time_unit"] == "min"
    assert linear.info(linear({"preset": 5}))["time_unit"] == "s"
    (tmp_path / "slow.toml").write_text(GOOD + '\ntime_unit = "min"\n')
    assert load_spec(tmp_path / "slow.toml").time_unit == "min"
    (tmp_path / "bad.toml").write_text(GOOD + '\ntime_unit = "hours"\n')
    with pytest.raises(LinearFileError, match="time_unit"):
        load_spec(tmp_path / "bad.toml")
    for plant, unit in (("cstr", "min"), ("fopdt", "s")):
        sim = Simulation(REG.plant(plant)(), REG.controller("mpc")({"estimator": 1}))
        ts = next(p for p in sim.controller.parameters if p.name == "Ts")
        assert ts.unit == unit
