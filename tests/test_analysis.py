"""vcl.analysis against references computed here without the code under test.

References: numpy polynomial algebra and eigenvalues, closed forms of first- and second-order
responses, and the seed's DC motor numbers (DESIGN.md section 4).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _helpers import test_registry

from vcl import Plant, Variable
from vcl.analysis import BANNER_CLOSED, BANNER_OPEN, analyse
from vcl.engine import Simulation

REG = test_registry()
J, B, K, R, L = 0.01, 0.1, 0.01, 1.0, 0.5  # DESIGN.md section 4


def motor(mode: str = "manual", pv: str = "omega", **ctrl: float) -> Simulation:
    sim = Simulation(REG.plant("dc_motor")(), REG.controller("pid")(ctrl))
    sim.set_pairing((("V", pv),))
    sim.set_mode(mode)
    return sim


def roots(values: list[dict[str, float]]) -> np.ndarray:
    return np.sort_complex(np.array([complex(v["re"], v["im"]) for v in values]))


def strict_json(result: dict) -> dict:
    return json.loads(json.dumps(result, allow_nan=False))


def settling_time(t: np.ndarray, y: np.ndarray, final: float, band: float = 0.02) -> float:
    outside = np.nonzero(np.abs(y - final) > band * abs(final))[0]
    return float(t[outside[-1] + 1]) if outside.size else 0.0


# ------------------------------------------------------------------------ DC motor, open loop
def test_dc_motor_open_loop_speed_matches_the_reference_numbers():
    res = strict_json(analyse(motor()))
    assert res["banner"] == BANNER_OPEN and res["closed"] is False
    den = np.polyadd(np.polymul([J, B], [L, R]), [K * K])  # (Js + b)(Ls + R) + K^2
    assert np.allclose(roots(res["poles"]), np.sort_complex(np.roots(den)), atol=1e-9)
    assert np.allclose(np.sort(np.roots(den).real), [-9.9975, -2.0025], atol=1e-4)
    s = res["summary"]
    assert s["stability"] == "stable"
    assert s["dc_gain"] == pytest.approx(K / (B * R + K * K), rel=1e-9)
    assert s["dc_gain"] == pytest.approx(0.0999, abs=1e-4)
    # Settling time from the closed form of an overdamped second-order step response.
    p1, p2 = np.roots(den).real
    t = np.linspace(0, 5, 500_001)
    y = (K / (B * R + K * K)) * (1 + (p2 * np.exp(p1 * t) - p1 * np.exp(p2 * t)) / (p1 - p2))
    ref = settling_time(t, y, y[-1])
    assert ref == pytest.approx(2.07, abs=0.01)
    assert s["settling_time"] == pytest.approx(ref, abs=0.01)
    assert s["overshoot"] == pytest.approx(0.0, abs=1e-6)
    # tf coefficients: K/(J L) over the monic denominator
    assert res["tf"]["den"] == pytest.approx(list(den / den[0]), rel=1e-9)
    assert res["tf"]["num"] == pytest.approx([K / (J * L)], rel=1e-9)
    assert "<math" in res["tf"]["mathml"] and "<mfrac>" in res["tf"]["mathml"]


def test_angle_is_integrating_and_sent_without_infinity():
    res = strict_json(analyse(motor(pv="theta")))
    assert res["summary"]["stability"] == "marginally stable"
    assert res["summary"]["dc_gain"] is None
    assert any(abs(complex(p["re"], p["im"])) < 1e-9 for p in res["poles"])


# ------------------------------------------------------------------------ DC motor, closed loop
def _pid_closed_loop_den(Kc: float, ti: float, td: float, N: float = 10.0) -> np.ndarray:
    """Characteristic polynomial of the ISA PID (filtered D) with the speed loop, by hand."""
    tf_ = td / N
    c_num = Kc * np.polyadd(np.polyadd(np.polymul([ti, 0], [tf_, 1]), [tf_, 1]), [td * ti, 0, 0])
    c_den = np.polymul([ti, 0], [tf_, 1])
    g_num, g_den = [K], np.polyadd(np.polymul([J, B], [L, R]), [K * K])
    return np.polyadd(np.polymul(c_den, g_den), np.polymul(c_num, g_num))


def test_dc_motor_pid_meets_the_closed_loop_specification():
    res = strict_json(analyse(motor("auto", Kc=100, tau_i=0.5, tau_d=0.1)))
    assert res["banner"] == BANNER_CLOSED and res["closed"] is True
    assert np.allclose(roots(res["poles"]),
                       np.sort_complex(np.roots(_pid_closed_loop_den(100, 0.5, 0.1))), rtol=1e-6)
    s = res["summary"]
    assert s["stable"] is True
    assert s["settling_time"] < 2.0
    assert s["overshoot"] < 5.0
    assert abs(s["steady_state_error"]) < 0.01
    y = np.array(res["step"]["y"])
    assert abs(1 - y[-1]) < 0.01  # the step response itself reaches the set point
    m = s["margins"]
    assert m is not None and m["phase_margin"] is not None and m["phase_margin"] > 30


def test_changing_the_gain_changes_the_closed_loop_poles():
    sim = motor("auto", Kc=100, tau_i=0.5, tau_d=0.1)
    first = roots(analyse(sim)["poles"])
    sim.set_controller_params({"Kc": 20})
    second = roots(analyse(sim)["poles"])
    assert np.allclose(second, np.sort_complex(np.roots(_pid_closed_loop_den(20, 0.5, 0.1))),
                       rtol=1e-6)
    assert not np.allclose(first, second)


def test_root_locus_passes_through_the_present_closed_loop_poles():
    res = analyse(motor("auto", Kc=100, tau_i=0.5, tau_d=0.1))
    rl = res["root_locus"]
    k = int(np.argmin(np.abs(np.array(rl["gains"]) - 100)))
    at_present = np.sort_complex([complex(b["re"][k], b["im"][k]) for b in rl["branches"]])
    assert np.allclose(at_present, roots(res["poles"]), rtol=1e-6)


def test_controller_tab_gives_the_pid_transfer_function():
    ctrl = analyse(motor(Kc=100, tau_i=0.5, tau_d=0.1))["controller"]
    assert ctrl["available"]
    tf = ctrl["tf"]
    Kc, ti, td, tf_ = 100, 0.5, 0.1, 0.01
    num = Kc * np.polyadd(np.polyadd(np.polymul([ti, 0], [tf_, 1]), [tf_, 1]), [td * ti, 0, 0])
    den = np.polymul([ti, 0], [tf_, 1])
    assert tf["num"] == pytest.approx(list(num / den[0]), rel=1e-9)
    assert tf["den"] == pytest.approx(list(den / den[0]), abs=1e-12)
    assert np.allclose(roots(tf["zeros"]), np.sort_complex(np.roots(num)), rtol=1e-9)


# ------------------------------------------------------------------------ test plants
from vcl import Controller, Parameter  # noqa: E402


class SecondOrder(Plant):
    """x'' + 2 zeta wn x' + wn^2 x = wn^2 u, without a linear model: CasADi linearises it."""

    name, title, doc = "second_order", "Second order", "A test plant."
    parameters = (Parameter("zeta", "zeta", "", 0.3, 0.0, 5.0),
                  Parameter("wn", "wn", "rad/s", 2.0, 0.1, 100.0))
    states = (Variable("y", "y", "", "#111111", "state"),
              Variable("v", "v", "", "#222222", "state"))
    inputs = (Variable("u", "u", "", "#333333", "mv"),)
    outputs = (Variable("y", "y", "", "#111111", "pv"),)
    pairings = {"u": ("y",)}

    def f(self, t, x, u, d, p):
        return [x[1], p["wn"] ** 2 * (u[0] - x[0]) - 2 * p["zeta"] * p["wn"] * x[1]]


class Pendulum(Plant):
    """Nonlinear: theta'' = -sin(theta) - c theta' + u; linearised where it is."""

    name, title, doc = "pendulum", "Pendulum", "A test plant."
    parameters = (Parameter("c", "c", "", 0.5, 0.0, 5.0),)
    states = (Variable("th", "th", "rad", "#111111", "state"),
              Variable("w", "w", "rad/s", "#222222", "state"))
    inputs = (Variable("u", "u", "", "#333333", "mv"),)
    outputs = (Variable("th", "th", "rad", "#111111", "pv"),)
    pairings = {"u": ("th",)}

    def f(self, t, x, u, d, p):
        import casadi as ca

        return [x[1], -ca.sin(x[0]) - p["c"] * x[1] + u[0]]


class FOPDT(Plant):
    """K e^{-theta s} / (tau s + 1) (the lab's own FOPDT module is written elsewhere)."""

    name, title, doc = "fopdt_test", "FOPDT", "A test plant."
    parameters = (Parameter("K", "K", "", 2.0, 0.01, 100.0),
                  Parameter("tau", "tau", "s", 3.0, 0.01, 100.0),
                  Parameter("theta", "theta", "s", 1.0, 0.0, 100.0))
    states = (Variable("y", "y", "", "#111111", "state"),)
    inputs = (Variable("u", "u", "", "#333333", "mv"),)
    outputs = (Variable("y", "y", "", "#111111", "pv"),)
    pairings = {"u": ("y",)}

    def f(self, t, x, u, d, p):
        return [(p["K"] * u[0] - x[0]) / p["tau"]]

    def dead_time(self, p):
        return p["theta"]


class SampledP(Controller):
    """A discrete proportional controller u(k) = Kc e(k), held between samples."""

    name, title, doc = "sampled_p", "Sampled P", "A test controller."
    sampled = True
    parameters = (Parameter("Kc", "Kc", "", 0.5, -100.0, 100.0),
                  Parameter("Ts", "Ts", "s", 0.5, 0.01, 10.0))

    def sample_time(self, p):
        return p["Ts"]

    def step(self, sig):
        return sig.bias + self.params["Kc"] * (sig.r - sig.y)

    def transfer_function(self, p, dt):
        import control

        return control.tf([p["Kc"]], [1.0], p["Ts"])


def test_second_order_overshoot_and_damping_match_the_formulas():
    zeta, wn = 0.3, 2.0
    sim = Simulation(SecondOrder({"zeta": zeta, "wn": wn}), REG.controller("pid")())
    res = strict_json(analyse(sim))
    assert "linearised" in res["operating_point"]
    for p in res["summary"]["poles"]:
        assert p["damping"] == pytest.approx(zeta, rel=1e-9)
        assert p["wn"] == pytest.approx(wn, rel=1e-9)
        assert p["tau"] == pytest.approx(1 / (zeta * wn), rel=1e-9)
    overshoot = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert res["summary"]["overshoot"] == pytest.approx(overshoot, abs=0.05)
    wd = wn * math.sqrt(1 - zeta**2)
    assert res["summary"]["peak_time"] == pytest.approx(math.pi / wd, rel=0.01)


def test_nonlinear_plant_is_linearised_at_its_operating_point():
    sim = Simulation(Pendulum(), REG.controller("pid")())
    x0 = 1.0
    sim.set_state(np.array([x0, 0.0]))
    res = analyse(sim)
    # A = [[0, 1], [-cos x0, -c]]: poles from its characteristic polynomial.
    ref = np.sort_complex(np.roots([1.0, 0.5, math.cos(x0)]))
    assert np.allclose(roots(res["poles"]), ref, atol=1e-9)
    assert "th = 1" in res["operating_point"]


def test_dead_time_bode_phase_is_exact():
    Kp, tau, theta = 2.0, 3.0, 1.0
    sim = Simulation(FOPDT({"K": Kp, "tau": tau, "theta": theta}), REG.controller("pid")())
    res = strict_json(analyse(sim))
    w = np.array(res["bode"]["omega"])
    ref = np.degrees(-np.arctan(w * tau) - w * theta)
    assert np.allclose(res["bode"]["phase_deg"], ref, atol=1e-6)
    assert np.allclose(res["bode"]["mag_db"], 20 * np.log10(Kp / np.sqrt(1 + (w * tau) ** 2)))
    # The step response is the delayed first-order one.
    t, y = np.array(res["step"]["t"]), np.array(res["step"]["y"])
    exact = np.where(t >= theta, Kp * (1 - np.exp(-(t - theta) / tau)), 0.0)
    assert np.max(np.abs(y - exact)) < 2e-3 * Kp
    assert res["pade_order"] >= 1 and any("Padé" in n for n in res["notes"])
    assert res["tf"]["delay"] == pytest.approx(theta)


def test_dead_time_closed_loop_margins_and_step_against_formulas():
    Kp, tau, theta, Kc = 2.0, 3.0, 1.0, 1.0
    sim = Simulation(FOPDT({"K": Kp, "tau": tau, "theta": theta}),
                     REG.controller("pid")({"Kc": Kc, "integral": 0}))
    sim.set_mode("auto")
    res = strict_json(analyse(sim))
    m = res["summary"]["margins"]
    # P control: |L| = 1 at wc = sqrt((Kc Kp)^2 - 1)/tau; PM = 180 - atan(wc tau) - wc theta.
    wc = math.sqrt((Kc * Kp) ** 2 - 1) / tau
    pm = 180 - math.degrees(math.atan(wc * tau) + wc * theta)
    assert m["gain_crossover"] == pytest.approx(wc, rel=1e-3)
    assert m["phase_margin"] == pytest.approx(pm, abs=0.2)
    # Steady state of a P loop: Kc Kp / (1 + Kc Kp).
    y = np.array(res["step"]["y"])
    assert y[-1] == pytest.approx(Kc * Kp / (1 + Kc * Kp), rel=0.01)
    # Nothing moves before the dead time has passed.
    t = np.array(res["step"]["t"])
    assert np.all(np.abs(y[t < theta * 0.99]) < 1e-12)


def test_sampled_controller_is_analysed_in_discrete_time():
    Kp, tau, Kc, Ts = 2.0, 3.0, 0.5, 0.5
    sim = Simulation(FOPDT({"K": Kp, "tau": tau, "theta": 0.0}), SampledP({"Kc": Kc, "Ts": Ts}))
    sim.set_mode("auto")
    res = strict_json(analyse(sim))
    assert res["discrete"] is True and res["sample_time"] == Ts
    assert any("zero-order hold" in n for n in res["notes"])
    a = math.exp(-Ts / tau)  # ZOH: y(k+1) = a y(k) + Kp (1 - a) u(k), u = Kc (r - y)
    pole = a - Kp * (1 - a) * Kc
    assert roots(res["poles"]) == pytest.approx(np.array([pole]), abs=1e-9)
    assert res["tf"]["variable"] == "z"


# ------------------------------------------------------------------------ MIMO: two tanks
A2 = np.array([[-3.0, 2.0], [4.0, -5.0]])
B2 = np.array([[1.0, 0.0], [0.0, 2.0]])


def tanks(pairing, mode="manual", **ctrl) -> Simulation:
    sim = Simulation(REG.plant("two_tanks")(), REG.controller("pid")(ctrl))
    sim.set_pairing(pairing)
    sim.set_mode(mode)
    return sim


DIAG = (("q1", "h1"), ("q2", "h2"))
CROSS = (("q1", "h2"), ("q2", "h1"))


def test_two_tanks_open_loop_poles_are_the_eigenvalues_of_a():
    res = strict_json(analyse(tanks(DIAG)))
    assert np.allclose(roots(res["poles"]), np.sort_complex(np.linalg.eigvals(A2)), atol=1e-9)
    # g11 = (s + 5) / (s^2 + 8 s + 7): (sI - A)^-1 B, first row and column.
    assert res["tf"]["num"] == pytest.approx([1.0, 5.0])
    assert res["tf"]["den"] == pytest.approx([1.0, 8.0, 7.0])


def _multiloop_pi_eigs(pairing, Kc: float, ti: float) -> np.ndarray:
    """Closed loop of two PI loops written directly in state space: z = [h; integrals]."""
    P = np.zeros((2, 2))  # u = Kc (e + z / ti) with e_j = -h[pv_j]: P[mv, pv] = 1
    for mv, pv in pairing:
        P[int(mv[1]) - 1, int(pv[1]) - 1] = 1.0
    # The integral of the loop driving MV m integrates that loop's error: z' = -P h.
    Acl = np.block([[A2 - Kc * B2 @ P, Kc / ti * B2], [-P, np.zeros((2, 2))]])
    return np.linalg.eigvals(Acl)


@pytest.mark.parametrize("pairing", [DIAG, CROSS], ids=["diagonal", "crossed"])
@pytest.mark.parametrize("Kc,ti", [(2.0, 0.5), (0.5, 2.0), (10.0, 0.2)])
def test_multiloop_stability_matches_a_direct_eigenvalue_computation(pairing, Kc, ti):
    sim = tanks(pairing, "auto", Kc=Kc, tau_i=ti, tau_d=0.0)
    res = strict_json(analyse(sim))
    ref = _multiloop_pi_eigs(pairing, Kc, ti)
    assert np.allclose(roots(res["poles"]), np.sort_complex(ref), rtol=1e-6, atol=1e-9)
    assert res["summary"]["stable"] == bool(np.all(ref.real < 0))
    other = analyse(sim, pv=pairing[1][1])
    assert other["pair"]["pv"] == pairing[1][1]
    assert np.allclose(roots(other["poles"]), roots(res["poles"]))  # same whole system


def test_crossed_pairing_of_the_tanks_is_unstable_with_pi():
    # Negative relative gain (1 - lambda11 = -1.14): integral action in both loops fails.
    res = analyse(tanks(CROSS, "auto", Kc=2.0, tau_i=0.5))
    assert res["summary"]["stability"] == "unstable"


def test_every_result_is_strict_json_and_fast_enough_to_cache():
    sim = motor("auto", Kc=100, tau_i=0.5, tau_d=0.1)
    first = analyse(sim)
    again = analyse(sim)
    assert first["poles"] == again["poles"]
    json.dumps(first, allow_nan=False)
    with pytest.raises(ValueError, match="not a process variable"):
        analyse(sim, pv="nope")


# ------------------------------------------------------------------------ hidden modes
class _HiddenRunaway(Plant):
    """y = x1 with x1' = -x1 + u; x2' = x1 + 0.5 x2 grows, and y never sees it."""

    name = "hidden_runaway"
    title = "Lag with an unobservable runaway state"
    parameters = ()
    states = (Variable("x1", "x1", "", "#1f77b4", "state"),
              Variable("x2", "x2", "", "#ff7f0e", "state"))
    inputs = (Variable("u", "u", "", "#d62728", "mv"),)
    outputs = (Variable("y", "y", "", "#1f77b4", "pv"),)
    pairings = {"u": ("y",)}

    def f(self, t, x, u, d, p):
        return [-x[0] + u[0], x[0] + 0.5 * x[1]]

    def h(self, t, x, u, d, p):
        return [x[0]]


@pytest.mark.parametrize("mode", ["manual", "auto"])
def test_an_unstable_hidden_mode_makes_the_whole_system_unstable(mode):
    Kc, ti = 2.0, 0.5
    sim = Simulation(_HiddenRunaway(), REG.controller("pid")({"Kc": Kc, "tau_i": ti,
                                                              "tau_d": 0.0}))
    sim.set_mode(mode)
    res = strict_json(analyse(sim))
    # The reference: eigenvalues of the full A matrix, written here. Closed loop, z = [x1, x2, xi]
    # with xi' = r - y and u = Kc (e + xi / ti).
    if mode == "auto":
        A = np.array([[-1.0 - Kc, 0.0, Kc / ti], [1.0, 0.5, 0.0], [-1.0, 0.0, 0.0]])
    else:
        A = np.array([[-1.0, 0.0], [1.0, 0.5]])
    eig = np.linalg.eigvals(A)
    runaway = eig[eig.real > 0]
    assert runaway.size == 1 and runaway[0] == pytest.approx(0.5)
    # The displayed pair u -> y (or r -> y) sees every mode but the runaway one ...
    assert np.allclose(roots(res["poles"]), np.sort_complex(eig[eig.real < 0]), atol=1e-9)
    assert roots(res["hidden_poles"]) == pytest.approx(runaway)
    s = res["summary"]
    assert s["shown_stability"] == "stable"
    # ... but the whole system is unstable, and the tab says which mode.
    assert s["stability"] == "unstable" and s["stable"] is False
    assert roots(s["hidden_unstable"]) == pytest.approx(runaway)
    assert s["text"][0].startswith(("The closed loop" if mode == "auto" else "The plant")
                                   + " is unstable: the mode 0.5 grows")
    assert any(n.startswith("unstable: the mode 0.5 not seen") for n in res["notes"])


def test_a_marginal_hidden_mode_leaves_the_verdict_stable():
    # The rotor angle (an integrator) is hidden from the speed: listed, but not a growing mode.
    res = strict_json(analyse(motor("auto", "omega", Kc=10.0, tau_i=0.5)))
    assert roots(res["hidden_poles"]) == pytest.approx([0.0])
    assert res["summary"]["stability"] == "stable" and res["summary"]["hidden_unstable"] == []
    # Said as a pole, not read as a count: "...: s = 0".
    assert any(n.endswith("(left out of the poles): s = 0") for n in res["notes"]), res["notes"]


# ------------------------------------------------------------------------ reviewer's cases
import control  # noqa: E402

from vcl.analysis.summary import step_figures  # noqa: E402


def fopdt(theta: float, mode: str = "manual", **ctrl: float) -> Simulation:
    """The lab's FOPDT (K = 1, tau = 10 s) with a PID (defaults unless given)."""
    sim = Simulation(REG.plant("fopdt")(), REG.controller("pid")(ctrl or None))
    sim.set_plant_params({"theta": theta})
    sim.set_mode(mode)
    return sim


@pytest.mark.parametrize("theta", [1e-4, 1e-3, 0.01])
def test_a_short_dead_time_keeps_the_plant_pole_and_the_step_figures(theta):
    tau = 10.0
    res = strict_json(analyse(fopdt(theta)))
    assert "error" not in res
    # The plant is its pole -1/tau and a dead time: no Padé poles among its poles.
    assert np.allclose(roots(res["poles"]), [-1 / tau], rtol=1e-9)
    assert res["summary"]["text"][0] == f"The plant is stable (1 pole and a dead time of " \
        f"{theta:.4g} s)."
    assert res["hidden_poles"] == []
    s = res["summary"]
    assert s["dominant_time_constant"] == pytest.approx(tau, rel=1e-9)
    t = np.array(res["step"]["t"])
    assert t[-1] > 5 * tau  # the horizon follows the plant, not the Padé poles
    # Delayed first-order step: rise tau ln 9, 2 % settling theta + tau ln 50.
    assert s["rise_time"] == pytest.approx(tau * math.log(9), abs=0.2)
    assert s["settling_time"] == pytest.approx(theta + tau * math.log(50), abs=0.2)


def test_step_figures_of_a_response_that_never_rises_are_none():
    t = np.linspace(0.0, 1.0, 101)
    y = 0.05 * t  # reaches 5 % of the final value 1 only
    figures = step_figures(t, y, 1.0)
    assert all(v is None for v in figures.values())


def test_a_long_dead_time_loop_is_unstable_with_its_poles_shown_and_no_step_figures():
    K, tau, theta, Kc, ti = 1.0, 10.0, 1000.0, 1.0, 1.0  # the FOPDT and PID defaults
    res = strict_json(analyse(fopdt(theta, "auto")))
    # Reference: 1 + C G_pade = 0 with C = Kc (ti s + 1)/(ti s), G = K/(tau s + 1) pade(s).
    pnum, pden = control.pade(theta, 4)
    char = np.polyadd(np.polymul(np.polymul([ti, 0.0], [tau, 1.0]), pden),
                      Kc * K * np.polymul([ti, 1.0], pnum))
    ref = np.roots(char)
    assert np.sum(ref.real > 0) == 4
    s = res["summary"]
    # Each pole is either exact (a root of the quasi-polynomial s (tau s + 1) ti
    # + Kc K (ti s + 1) e^(-theta s), evaluated here) or marked as a Padé pole (one of ref).
    for p in s["poles"]:
        z = complex(p["re"], p["im"])
        if p["approximate"]:
            assert np.min(np.abs(ref - z)) < 1e-6 * max(1.0, abs(z))
        else:
            f = z * (tau * z + 1) * ti + Kc * K * (ti * z + 1) * np.exp(-theta * z)
            assert abs(f) < 1e-8 * max(1.0, abs(z) ** 2 * tau * ti)
    assert not s["poles"][0]["approximate"] and s["poles"][0]["re"] > 0  # the dominant: exact
    assert s["hidden_unstable"] == [] and res["hidden_poles"] == []
    assert s["stability"] == "unstable" and s["shown_stability"] == "unstable"
    assert all(s[k] is None for k in ("rise_time", "settling_time", "overshoot", "peak"))


def test_step_figures_of_a_response_still_moving_at_the_horizon_are_none():
    t = np.linspace(0.0, 10.0, 1001)
    y = 1 - np.exp(-t) + 0.2 * np.exp(0.1 * t) * np.sin(3 * t)  # a growing oscillation
    assert all(v is None for v in step_figures(t, y, 1.0).values())


@pytest.mark.parametrize("theta", [1e-6, 1e-4])
def test_a_tiny_dead_time_in_auto_uses_a_bounded_grid_and_says_so(theta):
    K, tau, Kc, ti = 1.0, 10.0, 1.0, 1.0
    res = strict_json(analyse(fopdt(theta, "auto")))
    assert "error" not in res
    t, y = np.array(res["step"]["t"]), np.array(res["step"]["y"])
    assert len(t) <= 20_001
    assert any("step response with the Padé approximation" in n for n in res["notes"])
    # Reference: the delay-free PI loop K Kc (ti s + 1) / (ti tau s^2 + ti (1 + K Kc) s + K Kc),
    # its step response by scipy; theta is far below the grid's resolution.
    import scipy.signal

    fine = np.linspace(0.0, t[-1], 200_001)  # scipy needs a uniform grid; t need not be one
    _, ref = scipy.signal.step(([K * Kc * ti, K * Kc], [ti * tau, ti * (1 + K * Kc), K * Kc]),
                               T=fine)
    ref = np.interp(t, fine, ref)
    assert np.max(np.abs(y - ref)) < 1e-3


def _sequential_loop_phase_crossings(b1: float, pairing, Kc: float = 1.0, ti: float = 1.0):
    """|L| at the -180° crossings of the first loop's L = c g_eff, by numpy on a fine grid."""
    A, B = A2, np.diag([b1, 2.0])
    w = np.logspace(-4, 9, 100_001)
    s = 1j * w
    G = np.linalg.solve(s[:, None, None] * np.eye(2) - A, np.broadcast_to(B, (w.size, 2, 2)))
    c = Kc * (1 + 1 / (ti * s))
    (m1, p1), (m2, p2) = [(int(m[1]) - 1, int(p[1]) - 1) for m, p in pairing]
    geff = G[:, p1, m1] - G[:, p1, m2] * c * G[:, p2, m1] / (1 + c * G[:, p2, m2])
    L = c * geff
    k = np.nonzero(np.diff(np.sign(np.angle(-L))))[0]
    k = k[np.real(L[k]) < 0]
    scale = np.max(np.abs(c[:, None, None] * G))
    return np.abs(L[k]), scale


@pytest.mark.parametrize("b1", [1.0, 0.0])
def test_crossed_tanks_have_no_round_off_gain_margin(b1):
    mags, scale = _sequential_loop_phase_crossings(b1, CROSS)
    assert not np.any(mags > 1e-9 * scale)  # the reference: no real -180° crossing at all
    sim = Simulation(REG.plant("two_tanks")({"b1": b1}), REG.controller("pid")())
    sim.set_pairing(CROSS)
    sim.set_mode("auto")
    res = strict_json(analyse(sim))
    m = res["summary"]["margins"]
    assert m["gain_margin"] is None and m["gain_margin_db"] is None
    assert m["phase_crossover"] is None
    assert any(line.startswith("Gain margin: infinite") for line in res["summary"]["text"])


def test_a_real_gain_margin_is_kept():
    # P control of the lab's FOPDT (K = 1, tau = 10 s, theta = 2.5 s) with Kc = 2: the phase
    # crossover solves atan(w tau) + w theta = pi, and GM = sqrt(1 + (w tau)^2) / (Kc K).
    import scipy.optimize

    tau, theta, Kc = 10.0, 2.5, 2.0
    w180 = scipy.optimize.brentq(lambda w: math.atan(w * tau) + w * theta - math.pi, 0.1, 10)
    res = strict_json(analyse(fopdt(theta, "auto", Kc=Kc, integral=0.0)))
    m = res["summary"]["margins"]
    assert m["phase_crossover"] == pytest.approx(w180, rel=1e-3)
    assert m["gain_margin"] == pytest.approx(math.sqrt(1 + (w180 * tau) ** 2) / Kc, rel=1e-3)


def _rise_time_reference(num, den, t_end: float) -> float:
    """10-90 % rise time of num/den by scipy's step on a fine grid, crossings interpolated."""
    import scipy.signal

    t = np.linspace(0.0, t_end, 200_001)
    _, y = scipy.signal.step((num, den), T=t)
    final = num[-1] / den[-1]
    t10, t90 = (float(np.interp(f * final, y[: np.argmax(y >= final * f) + 1],
                                t[: np.argmax(y >= final * f) + 1])) for f in (0.1, 0.9))
    return t90 - t10


@pytest.mark.parametrize("Kc,ti", [(1e4, 1.0), (1.0, 1e-4)])
def test_a_fast_closed_loop_rise_time_is_resolved(Kc, ti):
    K, tau = 1.0, 10.0
    # PI loop without dead time: K Kc (ti s + 1) / (ti tau s^2 + ti (1 + K Kc) s + K Kc).
    num = [K * Kc * ti, K * Kc]
    den = [ti * tau, ti * (1 + K * Kc), K * Kc]
    p = np.roots(den)
    ref = _rise_time_reference(num, den, 20.0 / np.max(np.abs(p)))
    res = strict_json(analyse(fopdt(0.0, "auto", Kc=Kc, tau_i=ti)))
    rise = res["summary"]["rise_time"]
    assert rise is not None and rise > 0
    assert rise == pytest.approx(ref, rel=0.02)


def test_a_rise_within_one_sample_is_not_reported_as_zero():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    y = np.array([0.0, 1.0, 1.0, 1.0])
    figures = step_figures(t, y, 1.0)
    # The settling time is interpolated: the line from 0 to 1 enters the 2 % band at 0.98.
    assert figures["rise_time"] is None and figures["settling_time"] == pytest.approx(0.98)
