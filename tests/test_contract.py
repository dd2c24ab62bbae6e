"""The contract, run over every registered module (after Gymnasium's check_env over every env).

Each plant runs with PID and each controller with the DC motor, for a moment in Manual and then
in Auto with the set point held at the present PV, and everything must stay finite.
"""

from __future__ import annotations

import numpy as np
import pytest

from vcl.checks import check_controller, check_plant
from vcl.engine import ConfigError, EngineSettings, Simulation
from vcl.registry import Registry
from vcl.signals import Signal

REG = Registry.discover()


def test_every_module_loaded():
    assert not REG.problems, [f"{p.origin}: {p.message}" for p in REG.problems]


def short_run(plant_cls, ctrl_cls) -> Simulation:
    sim = Simulation(plant_cls(), ctrl_cls(), EngineSettings())
    sim.advance(200)
    for _, pv in sim.loops:
        y = sim.controller_signals().y[[p for _, p in sim.loops].index(pv)]
        sim.set_signal(f"setpoint:{pv}", Signal("constant", offset=float(y)))
    sim.set_mode("auto")
    sim.advance(300)
    cols, data = sim.history.table()
    assert len(data) >= 40
    finite = np.isfinite(data)
    # r and e are empty (NaN) in Manual by design, and so is what a sampled controller
    # records (`Controller.recorded`, an MPC's estimates); everything else must be finite.
    own = {v.name for v in sim.controller.recorded} if sim.controller.sampled else set()
    loop_cols = [j for j, c in enumerate(cols)
                 if c in ("r", "e") or c[:2] in ("r_", "e_") or c in own]
    finite[:, loop_cols] = True
    assert finite.all(), f"non-finite values in {[cols[j] for j in np.nonzero(~finite.all(0))[0]]}"
    assert np.isfinite(sim.x).all() and np.isfinite(sim.xc).all()
    return sim


@pytest.mark.parametrize("name", sorted(REG.plants))
def test_plant_keeps_the_contract(name):
    cls = REG.plants[name]
    check_plant(cls)
    info = cls.info()
    assert info["name"] == name and info["parameters"] == [p.info() for p in cls.parameters]
    short_run(cls, REG.controller("pid"))


@pytest.mark.parametrize("name", sorted(REG.controllers))
def test_controller_keeps_the_contract(name):
    """Checked, then run on every plant it can be built for (an LQR needs the plant state:
    not the DC motor, whose current is not an output); there must be one."""
    cls = REG.controllers[name]
    check_controller(cls)
    ran = []
    for plant in sorted(REG.plants):
        try:
            Simulation(REG.plant(plant)(), cls())
        except ConfigError:
            continue
        sim = short_run(REG.plant(plant), cls)
        assert sim.mode == "auto"
        ran.append(plant)
    assert ran, f"{name} cannot be built for any registered plant"
