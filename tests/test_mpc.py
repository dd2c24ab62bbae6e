"""The MPC controller in the engine, on the nonlinear CSTR (controllers/mpc)."""

from __future__ import annotations

import numpy as np
import pytest

from vcl.checks import check_controller
from vcl.engine import ConfigError, Simulation
from vcl.registry import Registry
from vcl.signals import Signal

REG = Registry.discover(entry_points=False)


def cstr_loop(params: dict | None = None) -> Simulation:
    """The CSTR at its steady state, the MPC closed on (c, h) with the set points there."""
    cls = REG.controller("mpc")
    params = dict(params or {})
    own = {p.name for p in cls.parameters}  # per-CV and per-MV ones follow the structure
    sim = Simulation(REG.plant("cstr")(), cls({k: v for k, v in params.items() if k in own}))
    sim.set_controller_params({k: v for k, v in params.items() if k not in own})
    sim.advance(1000)
    y = sim.controller_signals().y
    sim.set_signal("setpoint:c", Signal("constant", offset=float(y[0])))
    sim.set_signal("setpoint:h", Signal("constant", offset=float(y[1])))
    sim.set_mode("auto")
    return sim


def at(sim: Simulation, name: str, t: float) -> float:
    cols, data = sim.history.table()
    return float(data[np.argmin(np.abs(data[:, 0] - t)), cols.index(name)])


def test_contract():
    check_controller(REG.controller("mpc"))


def test_row_and_choices_agree():
    ctrl = REG.controller("mpc")({"row": 23})
    assert (ctrl.params["method"], ctrl.params["state_eq"], ctrl.params["output_eq"],
            ctrl.params["estimator"]) == (2, 1, 1, 1)
    params, _ = type(ctrl).convert_params(ctrl.params, {"method": 4})
    assert params["row"] == 47


def test_method_I_is_offset_free_on_the_nonlinear_reactor():
    """A step of the concentration's set point at 10 min and the inlet-flow step of Figure 4-2
    (10 % of F0) at 40 min: the model is the linearisation at the start, so the mismatch is
    real, and no offset remains."""
    sim = cstr_loop({"row": 1})
    c0 = at(sim, "c", 0.9)
    sim.set_signal("setpoint:c", Signal("step", offset=c0, amplitude=-0.05, start=10))
    sim.set_signal("disturbance:dF0", Signal("step", amplitude=0.01, start=40))
    sim.advance(99_000)
    assert abs(at(sim, "e_c", 39)) < 1e-5 and abs(at(sim, "e_h", 39)) < 1e-5
    assert abs(at(sim, "e_h", 42)) > 1e-4  # the disturbance is felt
    assert abs(at(sim, "e_c", 99)) < 1e-6 and abs(at(sim, "e_h", 99)) < 1e-6
    assert at(sim, "F", 99) == pytest.approx(0.11, abs=1e-6)  # the outlet matches the inlet


def test_method_II_standard_has_an_offset_under_the_disturbance():
    """Row 13 (no integral state, standard forms, no estimator): Table 4-1 says it rejects no
    disturbance; the level's offset under the inlet-flow step is there to see."""
    sim = cstr_loop({"row": 13})
    sim.set_signal("disturbance:dF0", Signal("step", amplitude=0.01, start=5))
    sim.advance(60_000)
    assert abs(at(sim, "e_h", 60) - at(sim, "e_h", 50)) < 1e-4  # settled...
    assert abs(at(sim, "e_h", 60)) > 1e-2  # ...with an offset


def test_take_over_is_bumpless_and_the_first_sample_holds():
    sim = cstr_loop({"row": 4})
    sim.set_signal("setpoint:c", Signal("constant", offset=0.85))
    sim.advance(2500)
    assert at(sim, "Tc", 1.9) == 300.0 and at(sim, "F", 1.9) == 0.1  # the first sample holds
    assert at(sim, "Tc", 2.4) != 300.0  # then it acts


def test_bounds_are_respected_and_said():
    sim = cstr_loop({"row": 1, "umax_Tc": 300.3, "dumax_F": 0.002})
    sim.set_signal("setpoint:c", Signal("step", offset=at(sim, "c", 0.9), amplitude=-0.05,
                                        start=2))
    sim.advance(6000)
    cols, data = sim.history.table()
    assert data[:, cols.index("Tc")].max() <= 300.3 + 1e-9
    notes = sim.controller.notes()
    assert any("Tc at its upper bound at move 1" in n for n in notes), notes
    assert np.max(np.abs(np.diff(data[:, cols.index("F")]))) <= 0.002 + 1e-9


def test_the_actuators_range_bounds_every_planned_move():
    # The CSTR's coolant is liquid water (273.15 ... 373.15 K) and its valve opens to
    # 0.25 m³/min (plants/cstr.py): umin/umax narrow that range, never widen it.
    for given, lo, hi in (({}, [273.15, 0.0], [373.15, 0.25]),
                          ({"umax_Tc": 310.0, "umin_F": -1.0}, [273.15, 0.0], [310.0, 0.25]),
                          ({"umax_Tc": 500.0, "umin_Tc": 290.0}, [290.0, 0.0], [373.15, 0.25])):
        b = cstr_loop(given).controller.bounds()
        assert list(b.u_min) == lo and list(b.u_max) == hi, given


def test_every_constrained_sample_of_a_closed_loop_is_scipys_bounded_least_squares():
    """daqp is warm-started from the last sample's active set: along a closed loop whose
    active bounds come and go, every sample's moves are those of scipy's lsq_linear (bvls) on
    the same problem (box bounds on the moves: a bounded linear least-squares problem)."""
    from scipy.optimize import lsq_linear

    sim = cstr_loop({"row": 2, "umax_Tc": 302.0, "umin_Tc": 298.5, "umax_F": 0.101})
    ctrl = sim.controller
    sim.set_signal("setpoint:c", Signal("step", offset=at(sim, "c", 0.9), amplitude=-0.03,
                                        start=2))
    sim.set_signal("setpoint:h", Signal("sine", offset=at(sim, "h", 0.9), amplitude=0.01,
                                        period=40.0))
    lo, hi = np.array([298.5, -np.inf]), np.array([302.0, 0.101])
    seen, active, worst, n = None, set(), 0.0, 0
    for _ in range(200):
        sim.advance(1000)  # one sample (Ts = 1 min, dt = 1 ms)
        if ctrl._last is None or ctrl._last is seen or ctrl._last[1] is None:
            continue
        seen = ctrl._last
        n += 1
        v, U = seen[:2]
        law = ctrl._law
        th = ctrl._fast.T @ v
        ref = lsq_linear(law.Au, -law.Ath @ th, bounds=(np.tile(lo, law.Nc),
                                                       np.tile(hi, law.Nc)),
                         method="bvls", tol=1e-14)
        worst = max(worst, float(np.max(np.abs(U - ref.x) / (1 + np.abs(ref.x)))))
        active.add(tuple(np.isclose(ref.x, np.tile(lo, law.Nc))
                         | np.isclose(ref.x, np.tile(hi, law.Nc))))
    assert n >= 100 and len(active) >= 4, (n, active)  # the active set changed on the way
    assert worst < 1e-9, worst


def test_a_copy_of_the_loop_samples_with_its_own_qp():
    """A lecture's fork copies the simulation: its MPC builds its own daqp workspace (shared,
    two loops would overwrite each other's problem), and both go on as the original would."""
    from vcl.sessions.lecture import fork_simulation

    sim = cstr_loop({"row": 2, "umax_Tc": 302.0, "umin_Tc": 298.5, "umax_F": 0.101})
    sim.set_signal("setpoint:c", Signal("step", offset=at(sim, "c", 0.9), amplitude=-0.03,
                                        start=2))
    sim.advance(20000)
    fork = fork_simulation(sim)
    for _ in range(20):  # interleaved, as two sessions' samples are
        sim.advance(1000)
        fork.advance(1000)
    assert fork.controller._qp is not sim.controller._qp
    a, b = sim.history.table()[1], fork.history.table()[1]
    assert a.shape == b.shape
    np.testing.assert_array_equal(a, b)


def test_a_qp_that_cannot_be_solved_holds_the_last_move_and_says_why():
    """An upper bound below the coolant temperature now, reachable only at 0.1 K per sample:
    no first move meets both bounds."""
    sim = cstr_loop({"row": 1})
    sim.set_controller_params({"umax_Tc": 299.0, "dumax_Tc": 0.1})
    sim.advance(3000)
    assert at(sim, "Tc", 2.9) == 300.0
    notes = " ".join(sim.controller.notes())
    assert "could not be solved" in notes and "Tc" in notes and "held" in notes


def test_live_weights_do_not_rebuild_structural_parameters_do():
    sim = cstr_loop({"row": 1})
    sim.advance(3000)
    ctrl = sim.controller
    law = ctrl.law()
    sim.set_controller_params({"Q_c": 5.0})
    assert sim.controller is ctrl
    sim.advance(1000)
    assert ctrl.law() is not law  # the law follows the weight
    u = sim.probe()[0]
    sim.set_controller_params({"Np": 20})
    assert sim.controller is not ctrl and sim.controller.preview == 21
    assert np.array_equal(sim.probe()[0], u)  # bumpless


def test_plant_parameter_change_relinearises():
    sim = cstr_loop({"row": 1})
    sim.advance(2000)
    A0 = sim.controller.law().model.A.copy()
    sim.set_plant_params({"U": 60.0})
    sim.advance(1000)
    assert not np.allclose(sim.controller.law().model.A, A0)
    sim.advance(60_000)
    assert abs(at(sim, "e_c", 62.9)) < 1e-5  # and stays offset-free at the new heat transfer


def test_estimator_none_needs_the_state():
    # The DC motor's current is neither measured nor an output: choosing row 1 (estimator
    # 'none') there is refused, and says what to choose instead.
    sim = Simulation(REG.plant("dc_motor")(), REG.controller("mpc")({"row": 2}))
    with pytest.raises(ConfigError, match="choose the standard or the incremental estimator"):
        sim.set_controller_params({"row": 1})
    with pytest.raises(ConfigError, match="estimator 'none' needs the plant state"):
        sim.set_controller_params({"estimator": 0})
    assert sim.controller.params["row"] == 2


@pytest.mark.parametrize("start", ["fopdt", "cstr", None])
def test_the_default_row_on_a_plant_of_unknown_state_takes_the_standard_estimator(start):
    """The MPC picked from the list (or kept through a plant swap) at its default row 1,
    whose estimator needs the state, runs that variant with the standard estimator on the
    DC motor and the tank cascade, and says so, instead of refusing the lab's defaults."""
    MPC = REG.controller("mpc")
    for plant in ("dc_motor", "tank_cascade"):
        if start is None:
            sim = Simulation(REG.plant(plant)(), REG.controller("pid")())
            sim.set_controller(MPC)
        else:
            sim = Simulation(REG.plant(start)(), MPC())
            assert int(sim.controller.params["row"]) == 1
            sim.set_plant(REG.plant(plant))
        v = MPC.variant_of(sim.controller.params)
        row1 = MPC.variant_of(MPC.convert_params(dict(sim.controller.params), {"row": 1})[0])
        assert (v.estimator, v.method, v.state, v.output) == (
            "standard", row1.method, row1.state, row1.output)
        assert any("the MPC runs row" in n and plant in n for n in sim.controller.notes())
        sim.set_mode("auto")
        sim.advance(2000)
        assert np.isfinite(sim.history.table()[1]).all()


def test_linear_model_closes_the_loop_as_the_law_does():
    """The controller's linear model closed around plant C (by hand, as matrices) has the
    poles of the loop found by stepping the law itself (controllers/mpc/replicate.Loop), and
    no offset to a set-point step (row 17: method II, incremental state, estimator)."""
    from vcl.controllers.mpc.replicate import CASES, Loop

    plant = REG.plant("linear")({"preset": 5})
    sim = Simulation(plant, REG.controller("mpc")({"row": 17, "Np": 5, "Nc": 4}))
    ctrl = sim.controller
    K = ctrl.linear_model(ctrl.params, 1.0)
    assert K.dt == 1.0 and (K.ninputs, K.noutputs) == (4, 2)
    A, B, C = plant.current().A, plant.current().B, plant.current().C
    Ac, Bc, Cc, Dc = (np.asarray(m) for m in (K.A, K.B, K.C, K.D))
    Br, By, Dr, Dy = Bc[:, :2], Bc[:, 2:], Dc[:, :2], Dc[:, 2:]
    # x+ = A x + B u, y = C x, u = Cc xc + Dr r + Dy y, xc+ = Ac xc + Br r + By y.
    Acl = np.block([[A + B @ Dy @ C, B @ Cc], [By @ C, Ac]])
    Bcl = np.vstack([B @ Dr, Br])
    Ccl = np.hstack([C, np.zeros((2, Ac.shape[0]))])
    dc = Ccl @ np.linalg.lstsq(np.eye(Acl.shape[0]) - Acl, Bcl, rcond=None)[0]
    assert np.allclose(dc, np.eye(2), atol=1e-8)  # no offset
    loop = Loop(CASES["plant_c"](), ctrl.law(), B)

    def big(z):  # memory entries that only copy others give poles at 0
        return np.sort_complex(z[np.abs(z) > 1e-7])

    assert np.allclose(big(np.linalg.eigvals(Acl)), big(np.linalg.eigvals(loop.Acl)),
                       atol=1e-6)


def test_bounds_that_are_not_active_give_the_unconstrained_law():
    """Loose bounds: every sample is the closed-form law's (no QP is needed where its optimum
    meets the bounds), sample by sample equal to a loop without bounds."""
    loose = {"umax_Tc": 400.0, "umin_Tc": 200.0, "dumax_F": 1.0, "ymax_c": 5.0}
    runs = []
    for params in ({}, loose):
        sim = cstr_loop({"row": 2, **params})
        sim.set_signal("setpoint:c", Signal("step", offset=at(sim, "c", 0.9), amplitude=-0.02,
                                            start=2))
        sim.advance(8000)
        runs.append(sim.history.table()[1])
    # The same law (K T v against KT v: rounding apart); r, e are empty in Manual.
    np.testing.assert_allclose(runs[0], runs[1], rtol=1e-12, atol=1e-12, equal_nan=True)


def test_the_estimates_are_recorded_and_exported_like_any_variable():
    """d̂ and p̂ (issue 8): columns of the record, held from each sample, equal to what the
    law's memory holds, empty in Manual, and in the export with their labels."""
    from vcl.export import column_info

    sim = cstr_loop({"row": 2})  # Method I with the standard estimator: d̂ and p̂ move
    sim.set_signal("disturbance:dF0", Signal("step", amplitude=0.01, start=2.0))
    sim.advance(6000)
    cols, data = sim.history.table()
    names = [f"dhat_{v.name}" for v in sim.plant.states] + ["phat_c", "phat_h"]
    assert cols[-len(names):] == names
    d, p = sim.controller.estimates
    last = data[-1, [cols.index(n) for n in names]]
    np.testing.assert_allclose(last, [*d, *p], rtol=0, atol=1e-12)
    manual = data[data[:, 0] < 0.999]
    assert np.isnan(manual[:, cols.index("phat_c")]).all()
    assert any(np.ptp(data[data[:, 0] > 2.5, cols.index(n)]) > 0 for n in names)
    labels = {c["name"]: c["label"] for c in column_info(sim)}
    assert labels["phat_c"] == "p̂ c"


def test_a_swap_to_the_mpc_records_its_columns_from_then_on():
    """The MPC's d̂ and p̂ are columns of the record from the swap on, with no change of
    structure: the history takes the new columns (a server run failed on it)."""
    sim = Simulation(REG.plant("cstr")(), REG.controller("pid")())
    sim.advance(500)
    sim.set_controller(REG.controller("mpc"))
    sim.advance(500)
    cols, data = sim.history.table()
    assert "phat_c" in cols and len(data) == 100
    assert np.isnan(data[:, cols.index("phat_c")]).all()  # PID, then the MPC in Manual


def test_the_weights_and_bounds_are_declared_as_table_cells_named_as_shown():
    """Per CV and per MV parameters are cells of two tables (the page draws them as such);
    the contract checker holds each label to "column row", the name the page's headers give."""
    from vcl.checks import ContractError, _check_parameters
    from vcl.model import Parameter

    ctrl = cstr_loop({"row": 1}).controller
    cells = {p.name: p.cell for p in ctrl.parameters if p.cell}
    assert cells["Q_c"] == ("Per CV: weights and soft bounds", "c", "Q")
    assert cells["dumax_F"] == ("Per MV: weight and hard bounds", "F", "Δumax")
    assert len(cells) == 5 * 2 + 4 * 2
    units = {p.name: p.unit for p in ctrl.parameters}
    assert units["ymax_c"] == "kmol/m³" and units["umin_Tc"] == "K" and units["Q_c"] == ""
    _check_parameters(ctrl.parameters)
    bad = Parameter("Q_c", "Weight c", "", 1, 0, 2, cell=("t", "c", "Q"))
    with pytest.raises(ContractError, match="column row"):
        _check_parameters((bad,))


def test_the_prediction_is_the_models_recursion_from_the_estimate():
    """`MPC.predicted` (the chart's overlay) against the model run forward sample by sample
    from the estimate the sample used, with its moves held after Nc: x+ = A x + B u + c + d̂,
    y = C x + e + p̂ (row 2: standard state and output equations); it starts at the measured
    y(k), and the MVs' staircase starts at the move applied."""
    sim = cstr_loop({"row": 2, "umax_Tc": 302.0, "umin_Tc": 298.5})
    ctrl = sim.controller
    sim.set_signal("setpoint:c", Signal("step", offset=at(sim, "c", 0.9), amplitude=-0.03,
                                        start=2))
    sim.advance(5000)
    p = ctrl.predicted()
    assert p is not None and p.sample == ctrl._k
    mem, law = ctrl.mem, ctrl._law
    m = law.model
    Ts = ctrl.params["Ts"]
    U = ctrl._last[1].reshape(law.Nc, -1)
    x = mem.x.copy()  # x̂(k), the estimate the sample used
    t_c, y_c = p.series["c"]
    assert t_c[0] == pytest.approx(p.t0) and y_c[0] == pytest.approx(mem.y1[0], abs=1e-12)
    for j in range(1, law.Np + 1):
        x = m.A @ x + m.B @ U[min(j - 1, law.Nc - 1)] + m.c + mem.d
        y = m.C @ x + m.e + mem.p
        assert t_c[j] == pytest.approx(p.t0 + j * Ts)
        assert y_c[j] == pytest.approx(y[0], rel=1e-10, abs=1e-12)
        assert p.series["h"][1][j] == pytest.approx(y[1], rel=1e-10, abs=1e-12)
    t_tc, u_tc = p.series["Tc"]
    assert t_tc[:4] == pytest.approx([p.t0, p.t0 + Ts, p.t0 + Ts, p.t0 + 2 * Ts])
    assert u_tc[0] == u_tc[1] == pytest.approx(at(sim, "Tc", sim.t))  # the move applied
    assert max(u_tc) <= 302.0 + 1e-9  # the bounded moves, not the unconstrained law's
