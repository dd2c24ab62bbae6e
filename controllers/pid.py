"""PID controller in the ISA (standard) form with a realisable derivative and anti-windup."""

from __future__ import annotations

import casadi as ca
import numpy as np

from vcl import Controller, Parameter, Signals, register_controller
from vcl.model import require_ordered

DOC = r"""
## PID controller

The standard (ISA) form acting on the error $e = r - y$:

$$u = \bar u + K_c\left(e + \frac{1}{\tau_I}\int_0^t e\,dt
+ \tau_D \frac{d e_f}{dt}\right), \qquad
\tau_f \frac{d e_f}{dt} = e - e_f, \quad \tau_f = \tau_D / N$$

- $K_c$ (**Kc**) is the controller gain; a negative gain makes a reverse-acting controller.
- $\tau_I$ (**tau_i**) is the integral time; the integral action can be switched off (**I**).
- $\tau_D$ (**tau_d**) is the derivative time; the derivative action can be switched off (**D**).
  The derivative is filtered with the time constant $\tau_f = \tau_D/N$ so that it is realisable;
  $\tau_f$ is never below two RK steps, which keeps the fixed-step integration stable.
- $\bar u$ is the **bias**: the controller output in Manual, and the value the output starts from
  when the loop is closed.

Transfer function from $e$ to $u$ (both actions on):

$$C(s) = K_c\left(1 + \frac{1}{\tau_I s} + \frac{\tau_D s}{\tau_f s + 1}\right)$$

The parallel gains of textbooks are $K_p = K_c$, $K_i = K_c/\tau_I$, $K_d = K_c\tau_D$.

**Output limits and anti-windup.** The output is clipped to [u_min, u_max] within the plant's
actuator limits (the DC motor's ±24 V supply: the engine saturates the applied MV there in any
case). While it is clipped and the error would drive it further out, the integral stops
(conditional integration), so the controller recovers as soon as the error changes sign instead
of first unwinding a large integral.

**Bumpless transfer.** When the loop is closed (Manual to Auto), or another controller takes
over, the integral is set so that the output equals the MV being applied at that instant; without
integral action the bias is moved instead (manual reset). When the loop is opened (Auto to
Manual), the bias takes the last controller output.
"""


@register_controller
class PID(Controller):
    name = "pid"
    title = "PID"
    summary = "Proportional-integral-derivative control, ISA form, with filter and anti-windup."
    n_states = 2  # integral of e, filtered error e_f
    gain_parameter = "Kc"
    parameters = (
        Parameter("Kc", "Kc", "", 1.0, -1e4, 1e4, "Controller gain (MV units per PV unit)"),
        Parameter("tau_i", "tau_i", "s", 1.0, 1e-4, 1e4, "Integral time", log=True),
        Parameter("tau_d", "tau_d", "s", 0.0, 0.0, 1e3, "Derivative time"),
        Parameter("integral", "I", "", 1.0, 0.0, 1.0, "Integral action on (1) or off (0)",
                  kind="bool"),
        Parameter("derivative", "D", "", 1.0, 0.0, 1.0, "Derivative action on (1) or off (0)",
                  kind="bool"),
        Parameter("N", "N", "", 10.0, 1.0, 1000.0, "Derivative filter: tau_f = tau_d / N"),
        Parameter("u_min", "u_min", "", -1e6, -1e6, 1e6, "Lower output limit"),
        Parameter("u_max", "u_max", "", 1e6, -1e6, 1e6, "Upper output limit"),
    )
    doc = DOC

    # -- the control law, shared by simulation (symbolic) and analysis (numeric) ---------------
    @staticmethod
    def _tau_f(p, dt):
        return ca.fmax(p["tau_d"] / p["N"], 2 * dt)

    def _raw(self, xc, sig, p, dt):
        """Unclipped output, the error and d(e_f)/dt for every loop."""
        r, y, bias = sig.r, sig.y, sig.bias
        out, errors, defs = [], [], []
        for j in range(self.n_loops):
            integ, ef = xc[2 * j], xc[2 * j + 1]
            e = r[j] - y[j]
            def_dt = (e - ef) / self._tau_f(p, dt)
            u = bias[j] + p["Kc"] * (
                e + p["integral"] * integ / p["tau_i"] + p["derivative"] * p["tau_d"] * def_dt
            )
            out.append(u)
            errors.append(e)
            defs.append(def_dt)
        return out, errors, defs

    @classmethod
    def check_params(cls, params):
        require_ordered(params, "u_min", "u_max")

    def output(self, xc, sig, p, dt):
        raw, _, _ = self._raw(xc, sig, p, dt)
        out = []
        for j, u in enumerate(raw):
            lo, hi = self.output_limits(p, j)
            out.append(ca.fmin(ca.fmax(u, lo), hi))
        return out

    def deriv(self, xc, sig, p, dt):
        raw, errors, defs = self._raw(xc, sig, p, dt)
        out = []
        for j, (u, e, def_dt) in enumerate(zip(raw, errors, defs, strict=True)):
            # Conditional integration: hold the integral while clipped (by u_min/u_max or the
            # actuator's own limits) and pushed further out.
            lo, hi = self.output_limits(p, j)
            winding = ca.logic_or(
                ca.logic_and(u > hi, p["Kc"] * e > 0),
                ca.logic_and(u < lo, p["Kc"] * e < 0),
            )
            out += [ca.if_else(winding, 0, e) * p["integral"], def_dt]
        return out

    def initial_state(self, sig: Signals, p, dt):
        e = sig.r - sig.y
        integ = np.zeros(self.n_loops)
        bias = np.array(sig.bias, dtype=float)
        for j in range(self.n_loops):
            u = float(np.clip(sig.u[j], *self.output_limits(p, j)))
            if p["integral"] and p["Kc"] != 0:
                integ[j] = p["tau_i"] * ((u - bias[j]) / p["Kc"] - e[j])
            else:
                bias[j] = u - p["Kc"] * e[j]  # manual reset
        # e_f = e: the derivative starts at zero, so closing the loop gives no derivative kick.
        xc = np.column_stack([integ, e]).ravel()
        return xc, bias

    def retune(self, old, new, xc, sig, dt):
        """Re-scale the integral so that the output is the same before and after a change of
        the gains, times or filter (at steady state: no kick). Without integral action the
        output moves as the new law says (a P-only gain change is meant to move it)."""
        if not new["integral"] or new["Kc"] == 0:
            return None
        def derivative(p, e, ef):
            return p["derivative"] * p["tau_d"] * (e - ef) / max(p["tau_d"] / p["N"], 2 * dt)

        xc = np.array(xc, dtype=float)
        for j in range(self.n_loops):
            integ, ef = xc[2 * j], xc[2 * j + 1]
            e = float(sig.r[j] - sig.y[j])
            before = old["Kc"] * (e + old["integral"] * integ / old["tau_i"]
                                  + derivative(old, e, ef))
            xc[2 * j] = new["tau_i"] * (before / new["Kc"] - e - derivative(new, e, ef))
        return xc

    def transfer_function(self, p, dt):
        import control  # here, not at the top: `vcl check` and a plain run never need it

        s = control.tf("s")
        tau_f = max(p["tau_d"] / p["N"], 2 * dt)
        C = control.tf([p["Kc"]], [1])
        if p["integral"]:
            C = C + control.tf([p["Kc"]], [p["tau_i"], 0])
        if p["derivative"] and p["tau_d"] > 0:
            C = C + p["Kc"] * p["tau_d"] * s / (tau_f * s + 1)
        return control.minreal(C, verbose=False) if p["integral"] or p["tau_d"] else C
