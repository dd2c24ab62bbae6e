"""The nonlinear CSTR (Pannocchia and Rawlings 2003): published steady state, simulation, model."""

from __future__ import annotations

import casadi as ca
import control
import numpy as np
import pytest

from vcl.analysis.linearise import linearise
from vcl.checks import check_plant
from vcl.engine import Simulation
from vcl.registry import Registry
from vcl.signals import Signal

PUBLISHED_X = (0.878, 324.5, 0.659)
PUBLISHED_U = (300.0, 0.1)


@pytest.fixture(scope="module")
def reg():
    return Registry.discover(entry_points=False)


def _f(plant):
    x, u, d = ca.SX.sym("x", 3), ca.SX.sym("u", 2), ca.SX.sym("d", 1)
    return ca.Function("f", [x, u, d], [ca.vertcat(*plant.f(0, x, u, d, plant.params))])


def test_contract(reg):
    check_plant(reg.plant("cstr"))


def test_published_steady_state_solves_f(reg):
    plant = reg.plant("cstr")()
    dx = np.asarray(_f(plant)(PUBLISHED_X, PUBLISHED_U, [0.0])).ravel()
    # The published values are rounded (c to 3 digits, T to 4): f vanishes to what that
    # rounding leaves. The residence term alone is F0 (c0 - c) / (pi r^2 h) = 0.123 /min, the
    # cooling term 2U/(r rho Cp) (Tc - T) = 51 K/min.
    assert abs(dx[0]) < 1e-3 and abs(dx[1]) < 5e-3 and dx[2] == 0.0
    # The exact steady state (Newton) rounds to the published one.
    c, T, h = plant.x0()
    assert round(c, 3) == 0.878 and round(T, 1) == 324.5 and h == 0.659
    assert np.max(np.abs(np.asarray(_f(plant)([c, T, h], PUBLISHED_U, [0.0])))) < 1e-9


def test_manual_start_holds_the_steady_state(reg):
    plant = reg.plant("cstr")()
    sim = Simulation(plant, reg.controller("pid")())
    assert [sim.bias["Tc"], sim.bias["F"]] == list(PUBLISHED_U)  # u0: Manual starts there
    x0 = sim.x.copy()
    sim.advance(10_000)  # 10 min
    assert np.max(np.abs(sim.x - x0)) < 1e-9


def test_inlet_flow_step_fills_the_tank_at_the_integrator_rate(reg):
    plant = reg.plant("cstr")()
    sim = Simulation(plant, reg.controller("pid")())
    sim.set_signal("disturbance:dF0", Signal(kind="step", amplitude=0.01))
    sim.advance(5_000)  # 5 min
    area = np.pi * 0.219**2
    assert sim.x[2] == pytest.approx(0.659 + 0.01 * 5.0 / area, rel=1e-9)


def test_zoh_linearisation_against_the_seed_matrices(reg):
    """The seed's (4-97), (4-98) are not the ZOH of these equations at this point: the
    concentration-temperature block agrees within 15 %, the level and outlet-flow couplings do
    not (docs/mpc.md quotes these figures)."""
    plant = reg.plant("cstr")()
    sys, _ = linearise(plant, plant.x0(), plant.u0(), np.zeros(1))
    d = control.c2d(control.ss(sys.A, sys.B[:, :2], sys.C, 0), 1.0, "zoh")
    A_seed = np.array([[0.2511, -3.368e-3, -7.056e-4], [11.06, 0.3296, -2.545], [0, 0, 1]])
    B_seed = np.array([[-5.426e-3, 1.530e-5], [1.297, 0.1218], [0, -6.592e-2]])
    rel = np.abs(np.asarray(d.A)[:2, :2] / A_seed[:2, :2] - 1)
    assert rel.max() < 0.15
    assert abs(np.asarray(d.B)[1, 0] / B_seed[1, 0] - 1) < 0.01  # Tc on T
    # The level column of A is ten times the seed's; F acts on h a hundred times more.
    assert np.asarray(d.A)[1, 2] / A_seed[1, 2] == pytest.approx(10.0, rel=0.01)
    assert np.asarray(d.B)[2, 1] / B_seed[2, 1] == pytest.approx(100.7, rel=0.01)
