"""CSV and ASCII export of a Simulation (pure functions), checked against python-control."""

from __future__ import annotations

import csv
import io
from datetime import UTC, datetime

import control
import numpy as np
import pytest

from vcl.engine import Simulation
from vcl.export import export_filename, to_ascii, to_csv
from vcl.registry import Registry
from vcl.signals import Signal

NOW = datetime(2026, 3, 1, 12, 30, 5, tzinfo=UTC)
J, B, K, R, L = 0.01, 0.1, 0.01, 1.0, 0.5


@pytest.fixture
def sim() -> Simulation:
    """DC motor with V = 2 V in Manual for 1 s, then Auto with a set point of 0.1 rad/s."""
    reg = Registry.discover(entry_points=False)
    s = Simulation(reg.plant("dc_motor")(), reg.controller("pid")({"Kc": 3.0}))
    s.set_bias("V", 2.0)
    s.advance(1000)
    s.set_signal("setpoint:omega", Signal(kind="constant", offset=0.1))
    s.set_mode("auto")
    s.advance(500)
    return s


def split(text: str) -> tuple[list[str], list[str]]:
    lines = text.splitlines()
    n = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    assert all(not ln.startswith("#") for ln in lines[n:])
    return lines[:n], lines[n:]


def test_csv_header_comments_name_the_whole_configuration(sim):
    comments, _ = split(to_csv(sim, now=NOW))
    text = "\n".join(comments)
    assert "# plant: dc_motor (DC motor)" in comments
    assert "# controller: pid (PID)" in comments
    for p in sim.plant.parameters:
        assert f"# plant parameter: {p.name} = " in text
    assert "# controller parameter: Kc = 3" in text
    assert "# plant parameter: J = 0.01 kg·m²" in text
    assert "# mode: auto (closed loop)" in comments
    assert "# pairing: V -> omega" in comments
    assert "# signal setpoint:omega: " + Signal(offset=0.1).describe() in comments
    assert any(ln.startswith("# solver: rk4, fixed step dt = 0.001 s") for ln in comments)
    assert "# exported: 2026-03-01T12:30:05+00:00" in comments
    assert any(ln.startswith("# column omega: ω [rad/s], colour #2ca02c") for ln in comments)


def test_csv_data_are_the_history_with_nan_as_empty_cells(sim):
    _, body = split(to_csv(sim, now=NOW))
    rows = list(csv.reader(io.StringIO("\n".join(body))))
    header, data = rows[0], rows[1:]
    cols, table = sim.history.table()
    assert header == cols == ["t", "theta", "omega", "i", "V", "TL", "r", "e"]
    assert len(data) == len(table) == 150
    manual = [r for r in data if float(r[0]) < 1.0 - 1e-9]
    assert manual and all(r[6] == "" and r[7] == "" for r in manual)  # r, e: Manual
    values = np.array([[float(v) if v else np.nan for v in r] for r in data])
    np.testing.assert_allclose(values, table, rtol=1e-9, equal_nan=True)
    # Independent check of the Manual part: a 2 V step through the motor's transfer function.
    t = values[: len(manual), 0]
    _, ref = control.step_response(2 * control.tf([K], [J * L, J * R + B * L, B * R + K**2]),
                                   T=t)
    np.testing.assert_allclose(values[: len(manual), 2], ref, atol=1e-7)
    auto = values[len(manual):]
    np.testing.assert_allclose(auto[:, 6], 0.1)
    np.testing.assert_allclose(auto[:, 7], 0.1 - auto[:, 2], atol=1e-9)


def test_ascii_has_the_same_header_and_aligned_columns(sim):
    csv_comments, _ = split(to_csv(sim, now=NOW))
    text = to_ascii(sim, now=NOW)
    comments, body = split(text)
    assert comments == csv_comments
    assert body[0].split() == sim.history.table()[0]
    widths = {len(ln) for ln in body[1:]}
    assert len(widths) == 1  # fixed width
    table = np.loadtxt(io.StringIO("\n".join(body[1:])))
    np.testing.assert_allclose(table, sim.history.table()[1], rtol=1e-7, equal_nan=True)


def test_export_does_not_change_the_simulation(sim):
    before = (sim.t, sim.history.rows, sim.mode, dict(sim.controller.params), sim.x.copy())
    to_csv(sim)
    to_ascii(sim)
    assert (sim.t, sim.history.rows, sim.mode, dict(sim.controller.params)) == before[:4]
    np.testing.assert_array_equal(sim.x, before[4])


def test_an_empty_run_exports_its_header():
    reg = Registry.discover(entry_points=False)
    s = Simulation(reg.plant("dc_motor")(), reg.controller("pid")())
    comments, body = split(to_csv(s, now=NOW))
    assert body == ["t,theta,omega,i,V,TL,r,e"]
    assert "# no samples recorded yet" in comments


def test_filename():
    reg = Registry.discover(entry_points=False)
    s = Simulation(reg.plant("dc_motor")(), reg.controller("pid")())
    assert export_filename(s, "csv", NOW) == "vcl-dc_motor-20260301T123005Z.csv"
    assert export_filename(s, "ascii", NOW) == "vcl-dc_motor-20260301T123005Z.txt"


def test_a_snapshot_is_independent_of_the_running_simulation():
    from vcl.sessions import snapshot

    reg = Registry.discover(entry_points=False)
    names = [n for n in reg.plants if reg.plants[n]().dead_time(reg.plants[n]().params) > 0]
    for name in ["dc_motor", *names]:
        s = Simulation(reg.plant(name)(), reg.controller("pid")())
        s.set_bias(s.plant.inputs[0].name, 1.0)
        s.advance(300)
        snap = snapshot(s)
        text = to_csv(snap, now=NOW)
        s.advance(300)
        s.set_controller_params({"Kc": 5.0})
        assert to_csv(snap, now=NOW) == text  # the original ran on; the copy did not change
        assert snap.controller.params["Kc"] == 1.0 and snap.history.rows == 30
        snap.advance(300)  # and the copy can run by itself without touching the original
        assert s.history.rows == 60 and s.t == pytest.approx(0.6)


def test_changes_made_during_the_run_are_listed_with_their_times():
    reg = Registry.discover()
    sim = Simulation(reg.plant("dc_motor")(), reg.controller("pid")())
    sim.set_mode("auto")
    sim.set_signal("setpoint:omega", Signal(offset=2.0))
    sim.advance(500)
    sim.set_controller_params({"Kc": 2.0})
    sim.advance(500)
    sim.set_pairing((("V", "theta"),))  # re-pairs through Manual: one event, not three
    sim.advance(200)
    lines = [ln for ln in to_csv(sim).splitlines() if ln.startswith("# at t = ")]
    assert lines == [
        "# at t = 0 s: mode auto",
        "# at t = 0 s: signal setpoint:omega: " + Signal(offset=2.0).describe(),
        "# at t = 0.5 s: controller Kc = 2",
        "# at t = 1 s: pairing V -> theta; r and e now refer to the new process variables",
    ]
    # The rows around the change carry the set point of the PV in force at their time.
    cols, data = sim.history.table()
    r, t = data[:, cols.index("r")], data[:, 0]
    assert np.all(r[t < 1.0] == 2.0)
    sim.clear()
    assert "# at t = " not in to_csv(sim)


def test_a_plant_in_minutes_exports_its_times_in_minutes():
    """The CSTR's time is in minutes (Plant.time_unit): the time column, the solver's step and
    a controller's time parameters say min; the DC motor's say s (above)."""
    reg = Registry.discover(entry_points=False)
    s = Simulation(reg.plant("cstr")(), reg.controller("pid")())
    s.advance(100)
    comments, _ = split(to_csv(s, now=NOW))
    text = "\n".join(comments)
    assert "# column t: t [min], colour #000000, Time" in comments
    assert "fixed step dt = 0.001 min, one sample every 10 steps (0.01 min)" in text
    assert "# controller parameter: tau_i = 1 min" in text
    assert "# plant parameter: F0 = 0.1 m³/min" in text
