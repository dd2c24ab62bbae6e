"""The commented example lab that ``vcl lab new`` writes (it is loaded by the tests)."""

from __future__ import annotations

__all__ = ["EXAMPLE"]

EXAMPLE = '''\
# A VCL lab file: data only (TOML), never code. Serve a folder of them with
#     vcl serve --labs FOLDER
# and each file is a lab at http://HOST:PORT/lab/<file name>/ (the start page lists them).
# Edit the file while the server runs: sessions started afterwards get the new version.
# Every key is described in docs/instructors.md.

title = "Tune the PI² on a plant with dead time"
summary = "Close the loop and tune the PI² so that a set-point step settles without overshoot."

# What the students read beside the lab (Markdown, $math$ allowed).
experiment = """
## Homework: tune the PI²

The plant is a first-order process with dead time, $G(s) = K e^{-\\\\theta s}/(\\\\tau s + 1)$.
Its gain is yours alone: every student gets another one.

1. Press **Run** and watch the response to the set-point step at $t = 1$ s.
2. Tune $K_c$ and the integral times so that the checks below the chart are all met.
3. Export the run and hand the file in.
"""

# The per-student draws come from the session ("session") or from the name the student
# types on the start page ("name": the same name always gets the same values).
seed = "name"

mode = { value = "auto", locked = true }   # the loop stays closed
speed = 5.0                                # a start value (free)
# tracking = { value = false, locked = true } # closing the loop keeps the set point typed in Manual
# Keys of the top level come before the first [table]: TOML puts later keys in that table.

[plant]
name = "fopdt"
locked = true            # the plant cannot be swapped; its parameters follow their own rules

[plant.params]
K = { random = "uniform", min = 0.8, max = 1.6, locked = true }  # drawn per student, fixed
tau = { value = 10.0, locked = true }                             # fixed for everyone
theta = { value = 2.0, locked = true }

[controller]
name = "pi2"
locked = true

[controller.params]
Kc = { value = 1.0, min = 0.05, max = 20.0 }    # bounded: the students tune within this range
u_min = { value = -1000000.0, locked = true }
u_max = { value = 1000000.0, locked = true }
# Parameters not listed are free within the controller's own ranges.

[signals."setpoint:y"]                            # the scenario: a unit step at t = 1 s
kind = "step"
amplitude = 1.0
start = 1.0
locked = true

[hide]
tabs = ["analysis"]          # no step response or Bode plot to copy the answer from
panels = []                  # animation, plant_params, controller_params, generator, export
plots = []                   # chart traces by variable name, e.g. ["e"]
analysis = []                # step, pz, bode, nyquist, nichols, rlocus

# Specifications on the response to the step at t = 1 s, checked live on the Simulation tab.
[[checks]]
metric = "overshoot"         # per cent of the step
max = 5.0
after = 1.0

[[checks]]
metric = "settling_time"     # seconds after the step to stay within the band (2 %)
max = 60.0
after = 1.0

[[checks]]
metric = "offset"            # per cent of the step, at the end of the run
max = 1.0
after = 1.0
'''
