"""A sampled proportional controller whose samples take ``delay`` seconds of wall time, as a
large MPC's QP would (for the tests that a slow sample never stops another session).

It sleeps rather than computes: like a CasADi solve, a sleep releases the interpreter lock, so
the test measures where the sample runs, not how the machine shares one core.
"""

import time

import numpy as np

from vcl import Controller, Parameter, register_controller


@register_controller
class SlowSampled(Controller):
    name = "slow_sampled"
    title = "Slow sampled P"
    doc = ("$$u(k) = \\bar u + u_0 + K_c e(k)$$ ($u_0$ makes the take-over bumpless), each "
           "sample taking **delay** seconds to compute.")
    sampled = True
    parameters = (Parameter("Kc", "Kc", "", 1.0, -1e3, 1e3, "Gain"),
                  Parameter("Ts", "Ts", "s", 0.1, 0.001, 10.0, "Sample time"),
                  Parameter("delay", "delay", "s", 0.0, 0.0, 10.0, "Wall time of one sample"))

    def sample_time(self, p):
        return p["Ts"]

    offset = None  # the manual reset that makes the take-over bumpless

    def reset(self, sig):
        self.offset = np.asarray(sig.u) - sig.bias - self.params["Kc"] * (sig.r - sig.y)

    def step(self, sig):
        time.sleep(self.params["delay"])
        offset = 0.0 if self.offset is None else self.offset
        return sig.bias + offset + self.params["Kc"] * (sig.r - sig.y)
