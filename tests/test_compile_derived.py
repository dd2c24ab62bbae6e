"""Derived outputs are computed at the recorded steps only (a swarm's pairwise distances cost
one evaluation per record interval, not one per step)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from vcl import Parameter, Plant, Variable
from vcl.compile import EXPAND_MAX, compile_program
from vcl.controller import ControlStructure
from vcl.engine import EngineSettings, Simulation
from vcl.registry import Registry

REG = Registry.discover()


class Heavy(Plant):
    """One lag whose derived output costs many instructions (``heavy`` of them) per step."""

    name, title, doc = "heavy", "Heavy", "A lag with an expensive derived output."
    parameters = (Parameter("heavy", "heavy", "", 0, 0, 1, "Derived output on", live=False,
                            kind="int"),
                  Parameter("big", "big", "", 0, 0, 1, "A step too large to expand", live=False,
                            kind="int"))
    states = (Variable("y", "y", "", "#1f77b4", "state"),)
    inputs = (Variable("u", "u", "", "#d62728", "mv"),)
    outputs = (Variable("y", "y", "", "#1f77b4", "pv"),)
    pairings = {"u": ("y",)}

    def build(self):
        self.derived = ((Variable("g", "g", "", "#2ca02c", "derived"),)
                        if self.params["heavy"] else ())

    def f(self, t, x, u, d, p):
        slow = 0
        if self.params["big"]:  # 2,400 operations that come to 0, past EXPAND_MAX in 4 stages
            for k in range(800):
                slow = slow + 1e-300 * ca.sin(x[0] + k)
        return [u[0] - x[0] + 1e-300 * slow]  # underflows to 0

    def derive(self, t, x, u, d, p):
        g = x[0]
        for k in range(200):  # 200 dependent operations nothing else needs
            g = ca.sin(g + k)
        return [g]


def _instructions(heavy: int, n: int, every: int) -> int:
    plant = Heavy({"heavy": heavy})
    ctrl = REG.controller("pid")(plant=plant,
                                 structure=ControlStructure.from_pairs(plant.default_pairing()))
    st = EngineSettings()
    prog = compile_program(plant, ctrl, (0,), (0,), auto=True, delayed=False, dt=st.dt,
                           table=st.table)
    width = prog.layout.width
    fn = prog._pack(n, (True,) * width, (0, every))
    return fn.fn.n_instructions()


def test_derived_outputs_cost_only_at_recorded_steps():
    n, every = 50, 10
    extra = _instructions(1, n, every) - _instructions(0, n, every)
    # 5 recorded steps of 400 operations (an addition and a sine 200 times); computed at all
    # 50 steps it would be 20 000.
    assert 5 * 400 <= extra < 2 * 5 * 400


@pytest.mark.parametrize("big", [0, 1])
def test_the_recorded_derived_values_are_right(big):
    sim = Simulation(Heavy({"heavy": 1, "big": big}), REG.controller("pid")())
    sim.set_bias("u", 1.0)
    sim.advance(100)
    cols, data = sim.history.table()
    y, g = data[:, cols.index("y")], data[:, cols.index("g")]
    ref = y.copy()
    for k in range(200):
        ref = np.sin(ref + k)
    assert np.allclose(g, ref, atol=1e-12)


def test_the_derived_outputs_are_traced_once_per_compile():
    calls = []

    class Counted(Heavy):
        name = "counted"

        def derive(self, t, x, u, d, p):
            calls.append(1)
            return super().derive(t, x, u, d, p)

    plant = Counted({"heavy": 1})
    ctrl = REG.controller("pid")(plant=plant,
                                 structure=ControlStructure.from_pairs(plant.default_pairing()))
    st = EngineSettings()
    compile_program(plant, ctrl, (0,), (0,), auto=True, delayed=False, dt=st.dt, table=st.table)
    assert len(calls) == 1  # the step's start only, not each of the four RK stages


def test_the_repeated_step_of_a_large_plant_leaves_the_derived_outputs_out():
    """Above `EXPAND_MAX` a period is CasADi's repeated step, which computes all its outputs at
    every step: the derived outputs are a separate function, called at the recorded steps."""
    progs = []
    for heavy in (0, 1):
        plant = Heavy({"heavy": heavy, "big": 1})
        ctrl = REG.controller("pid")(
            plant=plant, structure=ControlStructure.from_pairs(plant.default_pairing()))
        st = EngineSettings()
        progs.append(compile_program(plant, ctrl, (0,), (0,), auto=True, delayed=False,
                                     dt=st.dt, table=st.table))
    assert progs[0].step.n_instructions() > EXPAND_MAX
    assert progs[1].step.n_instructions() == progs[0].step.n_instructions()
    assert progs[0].derived is None and progs[1].derived.n_instructions() >= 400
