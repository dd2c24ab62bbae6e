"""A stateless proportional controller u = bias + Kc e (for the controller-swap test)."""

import numpy as np

from vcl import Controller, Parameter, register_controller


@register_controller
class Proportional(Controller):
    name = "p_only"
    title = "P only"
    doc = "$$u = \\bar u + K_c e$$"
    parameters = (Parameter("Kc", "Kc", "", 1.0, -1e3, 1e3, "Gain"),)

    def output(self, xc, sig, p, dt):
        return [sig.bias[j] + p["Kc"] * (sig.r[j] - sig.y[j]) for j in range(self.n_loops)]

    def initial_state(self, sig, p, dt):
        # No state to absorb the jump: move the bias (manual reset).
        return np.zeros(0), np.asarray(sig.u) - p["Kc"] * (sig.r - sig.y)
