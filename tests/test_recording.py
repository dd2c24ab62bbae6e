"""Record and replay (issue 10): every change a simulation makes is a typed, timed event, and a
run file replayed from its start reproduces the recorded samples.

The reference is the original run's own history, made the way the server makes it (irregular
advances on the record grid, a sampled controller's samples taken outside `advance` and applied
with their wall time, overruns among them); the replay takes another path (`Player`: one advance
per stretch between events). Both must give the same samples to 1e-12.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests._helpers import test_registry
from vcl.engine import Simulation
from vcl.export import to_csv
from vcl.recording import RunFile, RunFileError, load_run, replay, run_file
from vcl.signals import Signal

REG = test_registry()


def _sim(plant: str, controller: str, **params: float) -> Simulation:
    return Simulation(REG.plant(plant)(params), REG.controller(controller)())


def _pace(sim: Simulation, steps: int, overrun: set[int] = frozenset()) -> None:
    """Advance as the pacer does: whole record intervals in uneven pieces; a sampled
    controller's samples are computed outside `advance` and applied with a wall time (one
    that overran at the steps in ``overrun``)."""
    every = sim.settings.record_every
    pieces = [3, 7, 1, 12, 5]
    i = 0
    end = sim.k + steps
    while sim.k < end:
        n = min(pieces[i % len(pieces)] * every, end - sim.k)
        i += 1
        stop = sim.k + n
        while sim.k < stop:
            if sim.sample_due():
                uc = sim.controller.step(sim.sample_signals())
                sim.apply_sample(uc, 10.0 if sim.k in overrun else 1e-5)
                continue
            sim.advance(stop - sim.k, until_sample=True)


def _same_history(a: Simulation, b: Simulation) -> None:
    ca, da = a.history.table()
    cb, db = b.history.table()
    assert ca == cb
    assert da.shape == db.shape and da.shape[0] >= 70
    both = np.isfinite(da)
    assert (both == np.isfinite(db)).all()
    assert np.max(np.abs(da[both] - db[both])) <= 1e-12


def _roundtrip(sim: Simulation) -> RunFile:
    """The run file through JSON, as it travels (an export line or a file)."""
    return load_run(json.dumps(run_file(sim).model_dump(mode="json")))


def test_pid_run_with_every_kind_of_change_replays_exactly():
    sim = _sim("dc_motor", "pid")
    _pace(sim, 300)
    sim.set_signal("setpoint:omega", Signal(kind="step", amplitude=0.1, start=0.7))
    sim.set_bias("V", 2.0)
    _pace(sim, 200)
    sim.set_mode("auto", track=True)
    _pace(sim, 400)
    sim.set_controller_params({"Kc": 2.5, "tau_i": 0.4})
    sim.set_plant_params({"J": 0.02})
    sim.note("speed", factor=4.0)
    _pace(sim, 500)
    sim.set_signal("disturbance:TL", Signal(kind="square", amplitude=0.05, period=0.6))
    sim.set_setpoint_tracking(False)
    _pace(sim, 300)
    sim.set_mode("manual")
    _pace(sim, 200)
    sim.clear()
    sim.set_mode("auto")
    _pace(sim, 700)
    run = _roundtrip(sim)
    kinds = [e.kind for e in run.events]
    for kind in ("signal", "bias", "mode", "controller_params", "plant_params", "speed",
                 "tracking", "clear"):
        assert kind in kinds
    # A change made inside another (the track's set point, the Clear of a new plant) is not
    # an event of its own: the outer call makes it again.
    assert kinds.count("signal") == 2
    back = replay(run, REG)
    assert back.k == sim.k == 700
    _same_history(sim, back)
    assert run_file(back).events == run.events


def test_swaps_pairing_and_dead_time_replay_exactly():
    sim = _sim("two_tanks", "pid")
    sim.set_mode("auto")
    _pace(sim, 300)
    sim.set_pairing((("q1", "h2"), ("q2", "h1")))
    _pace(sim, 300)
    sim.set_signal("setpoint:h1", Signal(kind="step", amplitude=0.2, start=0.4))
    _pace(sim, 300)
    sim.set_plant(REG.plant("fopdt"), {"theta": 0.35, "tau": 1.0})
    sim.set_mode("auto")
    sim.set_signal("setpoint:y", Signal(kind="step", amplitude=1.0, start=0.1))
    _pace(sim, 900)
    sim.set_controller(REG.controller("pi2"))
    _pace(sim, 600)
    back = replay(_roundtrip(sim), REG)
    _same_history(sim, back)


def test_a_sampled_controller_with_overruns_replays_exactly():
    """The MPC's samples overrun where the recorded run's did, and nowhere else."""
    sim = _sim("two_tanks", "mpc")
    sim.set_mode("auto")
    sim.set_signal("setpoint:h1", Signal(kind="step", amplitude=0.3, start=0.2))
    every = round(sim.controller.sample_time(sim.controller.params) / sim.settings.dt)
    _pace(sim, 3500, overrun={every, 2 * every})
    assert sim.overruns[0] == 2
    sim.set_controller_params({"Q_h1": 4.0})
    _pace(sim, 2000)
    run = _roundtrip(sim)
    assert sum(e.kind == "overrun" for e in run.events) == sim.overruns[0]
    back = replay(run, REG)
    assert back.overruns[0] == sim.overruns[0]
    _same_history(sim, back)


def test_the_csv_of_a_replay_has_the_original_samples():
    sim = _sim("dc_motor", "pid")
    sim.set_mode("auto")
    sim.set_signal("setpoint:omega", Signal(kind="step", amplitude=0.5, start=0.2))
    _pace(sim, 1200)
    text = to_csv(sim)
    back = replay(load_run(text, "the export"), REG)  # the export carries the run file
    rows = [line for line in text.splitlines() if not line.startswith("#")]
    again = [line for line in to_csv(back).splitlines() if not line.startswith("#")]
    assert rows == again and len(rows) > 100


def test_bad_run_files_say_what_is_wrong():
    sim = _sim("dc_motor", "pid")
    _pace(sim, 100)
    sim.set_bias("V", 1.0)
    _pace(sim, 100)
    data = run_file(sim).model_dump(mode="json")
    with pytest.raises(RunFileError, match="not valid JSON"):
        load_run("{nope")
    with pytest.raises(RunFileError, match="neither a run file"):
        load_run("t,y\n0,1\n")
    bad = dict(data, events=[dict(data["events"][0], kind="teleport")])
    with pytest.raises(RunFileError, match="events.0"):
        load_run(json.dumps(bad))
    late = dict(data, events=[dict(data["events"][0], mv="nope")])
    with pytest.raises(RunFileError, match=r"events\[0\] \(bias at t = 0.1 s\).*nope"):
        replay(load_run(json.dumps(late)), REG)
    with pytest.raises(RunFileError, match="incomplete"):
        replay(load_run(json.dumps(dict(data, complete=False))), REG)


def test_vcl_replay_writes_the_samples_of_vcl_runs_export(tmp_path, capsys):
    """`vcl run`'s export carries its run file; `vcl replay` of it writes the same samples."""
    from vcl.cli import main

    first = tmp_path / "run.csv"
    assert main(["run", "--plant", "fopdt", "--controller", "pi2", "--mode", "auto",
                 "--setpoint", "step:value=1,at=0.5", "--duration", "6",
                 "--out", str(first)]) == 0
    again = tmp_path / "again.csv"
    assert main(["replay", str(first), "--out", str(again)]) == 0
    assert "samples written to" in capsys.readouterr().err

    def data(path):
        return [line for line in path.read_text().splitlines() if not line.startswith("#")]

    assert data(first) == data(again) and len(data(first)) > 500
    assert main(["replay", str(first), "--list"]) == 0
    assert "mode {'mode': 'auto'" in capsys.readouterr().out
    (tmp_path / "bad.json").write_text('{"format": "vcl-run"}')
    assert main(["replay", str(tmp_path / "bad.json")]) == 2
    assert "start: Field required" in capsys.readouterr().err


def test_a_session_restored_from_its_checkpoint_keeps_its_run_file():
    """A checkpoint (Redis) carries the record: the restored run's file replays the whole run,
    the part before the restore included."""
    from vcl.sessions.checkpoint import Checkpoint, capture, decode_block, encode_block, restore

    sim = _sim("dc_motor", "pid")
    sim.set_signal("setpoint:omega", Signal(kind="step", amplitude=0.4, start=0.3))
    sim.set_mode("auto")
    _pace(sim, 600)
    cp = capture(sim, rows=sim.history.rows, saved_at=0.0, speed=1.0, running=True, epoch=0)
    cp = Checkpoint.model_validate_json(cp.model_dump_json())
    blocks = [decode_block(encode_block(c, d)) for c, d in sim.history.since(0)]
    back = restore(cp, blocks, REG)
    back.set_controller_params({"Kc": 1.7})
    _pace(back, 500)
    run = _roundtrip(back)
    assert [e.kind for e in run.events] == ["signal", "mode", "controller_params"]
    _same_history(back, replay(run, REG))
    old = cp.model_copy(update={"start": None, "changes": None})
    assert not run_file(restore(old, blocks, REG)).complete


def test_a_run_past_the_most_changes_kept_is_marked_incomplete():
    from vcl.engine import MAX_CHANGES

    sim = _sim("dc_motor", "pid")
    for i in range(MAX_CHANGES):
        sim.set_bias("V", float(i % 7))
    assert run_file(sim).complete
    sim.set_bias("V", 1.0)
    run = run_file(sim)
    assert not run.complete and len(run.events) == MAX_CHANGES
    # About 100 bytes a change (the figure vcl.engine states): the file stays small.
    assert len(run.model_dump_json()) < 110 * MAX_CHANGES
    with pytest.raises(RunFileError, match="incomplete"):
        replay(run, REG)
