"""Lab files (issue 10): validation by file, line and key; the rules the server enforces; the
per-student draws; a folder read again when a file changes; `vcl lab new`."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from vcl.cli import main
from vcl.engine import ConfigError
from vcl.labs import (
    LabError,
    LabLocked,
    LabStore,
    export_lines,
    lab_from_locks,
    load_lab,
    locate,
    parse_lab,
    resolve,
)
from vcl.labs.example import EXAMPLE
from vcl.registry import default_registry
from vcl.settings import Locks


@pytest.fixture(scope="module")
def registry():
    return default_registry([])


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _problems(text: str, registry, file: str = "hw.toml") -> list[str]:
    with pytest.raises(LabError) as info:
        resolve("hw", parse_lab(text, file), registry, text=text, source=file)
    return [str(p) for p in info.value.problems]


def test_the_example_lab_loads_and_starts_as_it_says(tmp_path, registry):
    lab = load_lab(_write(tmp_path, "pi2_homework", EXAMPLE), registry)
    assert lab.name == "pi2_homework" and len(lab.sha256) == 64
    sim, draws = lab.build(registry, "name:ann")
    assert sim.plant.name == "fopdt" and sim.controller.name == "pi2" and sim.mode == "auto"
    assert set(draws) == {"plant.K"} and 0.8 <= draws["plant.K"] <= 1.6
    assert sim.plant.params == {"K": draws["plant.K"], "tau": 10.0, "theta": 2.0}
    assert sim.signals["setpoint:y"].kind == "step" and sim.signals["setpoint:y"].start == 1.0
    assert sim.events == []  # the lab's start is the configuration, not a change
    assert "<h2>" in lab.html and "<math" in lab.html  # the experiment, rendered with its maths


@pytest.mark.parametrize(("text", "expected"), [
    # a misspelt key: its line and its full key
    ('title = "x"\n[plant]\nname = "fopdt"\n[plant.params]\nK = 2.0\n'
     'tau = { value = 5.0, lockd = true }\n',
     "hw.toml, line 6, plant.params.tau.lockd: unknown key (misspelt?)"),
    # a value outside the module's own range
    ('title = "x"\n[plant]\nname = "fopdt"\n\n[plant.params]\nK = { min = -500, max = 2 }\n',
     "hw.toml, line 6, plant.params.K.min: -500 is outside the plant's own range "
     "[-100, 100] for K"),
    # an unknown module, with the name it probably meant
    ('title = "x"\n\n[controller]\nname = "pi3"\n',  # (and "did you mean 'pi2'?")
     "hw.toml, line 4, controller.name: unknown controller 'pi3'"),
    # an unknown parameter
    ('title = "x"\n[plant]\nname = "fopdt"\nparams.J = 1\n',
     "hw.toml, line 4, plant.params.J: the plant fopdt has no parameter 'J' "
     "(its parameters: K, tau, theta)"),
    # a random draw without its bounds
    ('title = "x"\n[plant]\nname = "fopdt"\n[plant.params]\nK = { random = "uniform" }\n',
     "hw.toml, line 5, plant.params.K: a uniform draw needs min and max"),
    # the second check of an array of tables
    ('title = "x"\n[[checks]]\nmetric = "overshoot"\nmax = 5\n\n[[checks]]\n'
     'metric = "settling_time"\n',
     "hw.toml, line 6, checks[1]: the check on settling_time needs max (or min)"),
    # a pairing the plant does not allow (found by building the lab)
    ('title = "x"\npairing = [["V", "i"]]\n[plant]\nname = "dc_motor"\n',
     "hw.toml, line 2, pairing: V cannot be paired with 'i' (allowed: omega, theta)"),
    # not TOML at all: the parser's line
    ('title = "x"\n[plant\nname = "fopdt"\n',
     "hw.toml, line 2: not valid TOML: Expected ']' at the end of a table declaration"),
])
def test_a_malformed_lab_is_reported_by_file_line_and_key(text, expected, registry):
    problems = _problems(text, registry)
    assert any(expected in p for p in problems), problems


def test_locate_reads_tables_dotted_keys_and_multiline_strings():
    text = ('title = "x"\nexperiment = """\n[plant]\nK = 1\n"""\n[plant]\nname = "a"\n'
            '[plant.params]\nK = { value = 1 }\nparams.tau = 3\n')
    assert locate(text, ("plant", "name")) == 7  # not the text inside the string
    assert locate(text, ("plant", "params", "K", "min")) == 9
    assert locate(text, ("experiment",)) == 2
    assert locate(text, ("nothing",)) is None


def test_rules_refuse_exactly_what_they_describe(tmp_path, registry):
    lab = load_lab(_write(tmp_path, "hw", EXAMPLE), registry)
    sim, _ = lab.build(registry, "session:x")
    rules = lab.rules
    held = rules.describe(sim)["params"]
    for target, module in (("plant", sim.plant), ("controller", sim.controller)):
        for p in module.parameters:
            if p.kind != "float":
                continue
            now = module.params[p.name]
            new = now + 0.5 * (p.max - now) if p.max > now else now - 0.5 * (now - p.min)
            rule = held.get(f"{target}.{p.name}")
            try:
                rules.check_params(target, module, {p.name: new})
                refused = None
            except LabLocked:
                refused = "locked"
            except ConfigError as exc:
                refused = "range"
                assert "outside this lab's range" in exc.message
            expected = (None if rule is None else "locked" if rule.get("locked")
                        else None if rule["min"] <= new <= rule["max"] else "range")
            assert refused == expected, (target, p.name, new, rule)
    # The module is locked, its free parameters are not; a bounded one within its range passes.
    rules.check_params("controller", sim.controller, {"Kc": 19.0, "tau_i1": 3.0})
    with pytest.raises(ConfigError, match=r"\[0.05, 20\]"):
        rules.check_params("controller", sim.controller, {"Kc": 25.0})
    with pytest.raises(LabLocked):
        rules.check_swap("plant", "dc_motor")
    with pytest.raises(LabLocked):
        rules.check_mode("manual")
    with pytest.raises(LabLocked):
        rules.check_signal("setpoint:y")
    rules.check_signal("disturbance:d")
    rules.check_speed(10.0)  # a start value, not a lock
    assert not rules.actions_locked(sim.controller)
    # The page's ranges are the lab's.
    info = rules.narrow(type(sim.controller).info(sim.controller), "controller")
    kc = next(p for p in info["parameters"] if p["name"] == "Kc")
    assert (kc["min"], kc["max"]) == (0.05, 20.0)


def test_the_lock_options_are_a_lab(registry):
    lab = lab_from_locks(Locks(plant="fopdt", controller_params=True, mode="manual"))
    sim, _ = lab.build(registry, "session:x")
    assert sim.plant.name == "fopdt"
    held = lab.rules.describe(sim)
    assert held["plant"] == "fopdt" and held["mode"] == "manual" and held["actions"] is True
    # plant=NAME locks the module only: none of its parameters
    assert not any(k.startswith("plant.") for k in held["params"])
    assert {k for k in held["params"]} == {f"controller.{p.name}"
                                           for p in sim.controller.parameters}


def test_draws_follow_the_key_and_their_distribution(tmp_path, registry):
    lab = load_lab(_write(tmp_path, "hw", EXAMPLE), registry)
    assert lab.draws("name:ann") == lab.draws("name:ann")
    assert lab.seed_key("s1", " Ann ") == lab.seed_key("s2", "ann")  # the name, not the tab
    values = np.array([lab.draws(f"session:{i}")["plant.K"] for i in range(2000)])
    assert values.min() >= 0.8 and values.max() <= 1.6
    # Uniform on [0.8, 1.6] (rounded to 4 digits): Kolmogorov-Smirnov against scipy's uniform.
    assert stats.kstest(values, stats.uniform(loc=0.8, scale=0.8).cdf).pvalue > 0.01
    lines = export_lines(lab, "Ann", lab.draws("name:ann"), "the student's name")
    assert lines[0] == "lab: hw (Tune the PI² on a plant with dead time)"
    assert lines[1] == f"lab file sha256: {lab.sha256}"
    assert lines[2] == "student: Ann"
    assert lines[3].startswith(f"lab draw: plant.K = {lab.draws('name:ann')['plant.K']:.10g} "
                               "(uniform in [0.8, 1.6], drawn from the student's name)")


def test_normal_draws_are_clipped_into_their_bounds(registry):
    text = ('title = "x"\n[plant]\nname = "fopdt"\n[plant.params]\n'
            'tau = { random = "normal", mean = 10, sd = 3, min = 8, max = 12 }\n')
    lab = resolve("n", parse_lab(text, "n.toml"), registry, text=text)
    values = np.array([lab.draws(f"s{i}")["plant.tau"] for i in range(3000)])
    assert values.min() >= 8 and values.max() <= 12
    # The share clipped to each bound is the normal tail beyond it (scipy's normal cdf).
    tail = stats.norm(10, 3).cdf(8)
    assert abs(np.mean(values == 8) - tail) < 0.03 and abs(np.mean(values == 12) - tail) < 0.03


def test_a_folder_is_read_again_when_a_file_changes(tmp_path, registry):
    path = _write(tmp_path, "hw", 'title = "first"\nmode = "manual"\n')
    store = LabStore(tmp_path, registry)
    first = store.get("hw")
    assert first is not None and first.title == "first"
    # A broken edit keeps the last good version in service and lists the problem.
    path.write_text('title = "second"\nmode = "cruise"\n', encoding="utf-8")
    os.utime(path, ns=(time.time_ns(), time.time_ns() + 10**9))
    assert store.get("hw") is first
    entry = next(e for e in store.entries() if e.name == "hw")
    assert [str(p) for p in entry.problems] == [
        f"{path}, line 2, mode.value: Input should be 'manual' or 'auto'"]
    path.write_text('title = "third"\nmode = "auto"\n', encoding="utf-8")
    os.utime(path, ns=(time.time_ns(), time.time_ns() + 2 * 10**9))
    assert store.get("hw").title == "third" and store.get("hw").sha256 != first.sha256
    _write(tmp_path, "other", 'title = "other"\n')
    assert store.get("other").title == "other"  # a new file is found without a restart
    assert store.get("missing") is None


def test_lab_new_writes_the_example_and_check_reads_it(tmp_path, capsys):
    target = tmp_path / "homework.toml"
    assert main(["lab", "new", str(target)]) == 0
    assert target.read_text(encoding="utf-8") == EXAMPLE
    assert main(["lab", "new", str(target)]) == 2  # never overwritten silently
    assert "--force" in capsys.readouterr().err
    assert main(["lab", "check", str(target)]) == 0
    target.write_text(EXAMPLE.replace('name = "pi2"', 'name = "pi3"'), encoding="utf-8")
    assert main(["lab", "check", str(target)]) == 1
    assert "controller.name: unknown controller 'pi3'" in capsys.readouterr().err


def test_a_lab_sets_and_may_lock_set_point_tracking(tmp_path, registry):
    lab = load_lab(_write(tmp_path, "hw", 'title = "t"\ntracking = false\n'), registry)
    sim, _ = lab.build(registry, "session:x")
    assert not sim.track_setpoint and "tracking" not in lab.rules.describe(sim)
    lab.rules.check_tracking(True)  # a start value: free
    text = 'title = "t"\ntracking = { value = false, locked = true }\n'
    lab = load_lab(_write(tmp_path, "hw", text), registry)
    sim, _ = lab.build(registry, "session:x")
    assert not sim.track_setpoint and lab.rules.describe(sim)["tracking"] is False
    lab.rules.check_tracking(False)  # no change
    with pytest.raises(LabLocked, match="set point tracking in Manual"):
        lab.rules.check_tracking(True)
