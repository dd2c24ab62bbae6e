"""A controller may name its own structure for a plant (`Controller.structure_for`) and the
plants the contract checker runs it on (`Controller.contract_plants`)."""

from __future__ import annotations

import numpy as np
import pytest

from vcl import Controller, ControlStructure, Parameter
from vcl.checks import ContractError, check_controller
from vcl.engine import Simulation
from vcl.registry import Registry

REG = Registry.discover()


class BothFromH2(Controller):
    """Drives both pumps of the two tanks from h2 alone: a structure of 2 MVs and 1 CV."""

    name, title, doc = "both_from_h2", "Both from h2", "u = bias + Kc (r - h2) on both MVs"
    decentralised = False
    parameters = (Parameter("Kc", "Kc", "", 1.0, -10.0, 10.0, "Gain"),)

    @classmethod
    def structure_for(cls, plant):
        if [v.name for v in plant.inputs] != ["q1", "q2"]:
            return None
        return ControlStructure(("q1", "q2"), ("h2",))

    @classmethod
    def contract_plants(cls):
        return [REG.plant("two_tanks")()]

    def build(self, plant):
        if plant.name != "two_tanks":
            raise ValueError("written for the two tanks")

    def output(self, xc, sig, p, dt):
        return [sig.bias[j] + p["Kc"] * (sig.r[0] - sig.y[0]) for j in range(2)]

    def initial_state(self, sig, p, dt):
        return np.zeros(0), np.asarray(sig.u) - p["Kc"] * (sig.r[0] - sig.y[0])


def test_a_controller_chosen_for_a_plant_takes_its_own_structure():
    sim = Simulation(REG.plant("two_tanks")(), BothFromH2())
    assert sim.structure == ControlStructure(("q1", "q2"), ("h2",))
    assert sim.columns()[-2:] == ["r", "e"]  # one CV: one loop in the record
    sim.set_controller(REG.controller("pid"))
    assert sim.structure.square and len(sim.structure.mvs) == 2
    sim.set_controller(BothFromH2)
    assert sim.structure == ControlStructure(("q1", "q2"), ("h2",))
    sim.set_plant(REG.plant("two_tanks"), {})  # a plant set anew: its structure again
    assert sim.structure == ControlStructure(("q1", "q2"), ("h2",))


def test_the_contract_runs_a_controller_on_the_plants_it_names():
    check_controller(BothFromH2)  # would fail on the first-order lags: build raises there

    class Unnamed(BothFromH2):
        @classmethod
        def contract_plants(cls):
            return []

    with pytest.raises(ContractError, match="build for contract_probe"):
        check_controller(Unnamed)
