"""A proportional controller whose build takes 3 s on the DC motor, as an MPC's does while it
makes its QP solver (for the test that a build never runs on the server's event loop). Each
such build appends a line to the file ``VCL_TEST_BUILD_LOG`` names, so a test counts them."""

import os
import time

import numpy as np

from vcl import Controller, Parameter, register_controller

BUILD_SECONDS = 3.0


@register_controller
class SlowBuild(Controller):
    name = "slow_build"
    title = "Slow-building P"
    doc = "$$u = \\bar u + K_c e$$, built in 3 s on the DC motor."
    parameters = (Parameter("Kc", "Kc", "", 1.0, -1e3, 1e3, "Gain"),)

    def build(self, plant):
        if getattr(plant, "name", "") == "dc_motor":  # the contract checker's probes are quick
            time.sleep(BUILD_SECONDS)
            if os.environ.get("VCL_TEST_BUILD_LOG"):
                with open(os.environ["VCL_TEST_BUILD_LOG"], "a", encoding="utf-8") as f:
                    f.write("built\n")

    def output(self, xc, sig, p, dt):
        return [sig.bias[j] + p["Kc"] * (sig.r[j] - sig.y[j]) for j in range(self.n_loops)]

    def initial_state(self, sig, p, dt):
        return np.zeros(0), np.asarray(sig.u) - p["Kc"] * (sig.r - sig.y)
