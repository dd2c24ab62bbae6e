"""The nonlinear CSTR of Pannocchia and Rawlings (AIChE J. 49(2), 2003; Rawlings, Mayne and Diehl,
Example 1.11): the reactor of the seed's MPC study (section 4.5, B.2.3 case 2).

Time is in minutes here: the engine's time unit is whatever the plant's equations use, and a
reactor that settles in tens of minutes is simulated at 1 ms of that, so the page is run faster
than real time (the Simulation tab's speed) to watch it.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from vcl import Parameter, Plant, Variable, read_asset, register_plant

DOC = r"""
## Continuous stirred-tank reactor (CSTR)

An exothermic, irreversible first-order reaction A → B in a cylindrical tank of radius $r$,
cooled by a jacket at the coolant temperature $T_c$ (Pannocchia and Rawlings, *AIChE J.* 49(2),
2003; Rawlings, Mayne and Diehl, *Model Predictive Control*, Example 1.11). Feed enters at the
flow $F_0 + \Delta F_0$ (the disturbance $\Delta F_0$ is a change of the inlet flow), the
temperature $T_0$ and the concentration $c_0$; the outlet flow $F$ leaves through a valve.
**Time is in minutes** (`time_unit = "min"`): at speed 1 the page runs one minute of the reactor
a second, and its axes, readings and speed menu say min.

### Model

$$\dot c = \frac{F_0 (c_0 - c)}{\pi r^2 h} - k_0\, e^{-E/(R T)}\, c$$

$$\dot T = \frac{F_0 (T_0 - T)}{\pi r^2 h} - \frac{\Delta H}{\rho C_p} k_0\, e^{-E/(R T)}\, c
           + \frac{2 U}{r \rho C_p} (T_c - T)$$

$$\dot h = \frac{F_0 - F}{\pi r^2}$$

with $F_0$ standing for $F_0 + \Delta F_0$. States: concentration $c$ (kmol/m³), temperature
$T$ (K), level $h$ (m); inputs: coolant temperature $T_c$ (K) and outlet flow $F$ (m³/min).

### Parameters (published)

$F_0 = 0.1$ m³/min, $T_0 = 350$ K, $c_0 = 1$ kmol/m³, $r = 0.219$ m,
$k_0 = 7.2\times10^{10}$ /min, $E/R = 8750$ K, $U = 54.94$ kJ/(min m² K),
$\rho = 1000$ kg/m³, $C_p = 0.239$ kJ/(kg K), $\Delta H = -5\times10^4$ kJ/kmol. Every one of
them can be changed while the reactor runs.

### Steady state

At $T_c = 300$ K and $F = 0.1$ m³/min the published steady state is $c = 0.878$ kmol/m³,
$T = 324.5$ K, $h = 0.659$ m; the reactor starts there. The level is an **integrator**: it
holds only while $F = F_0$, so a change of the inlet flow makes it rise or fall until a
controller moves the outlet valve. That is the disturbance of the seed's Figure 4-2.

### Actuator limits

The jacket's coolant is water, liquid from $273.15$ to $373.15$ K: the coolant temperature
applied is limited to that range. The outlet valve goes from shut, $F = 0$, to fully open,
$F = 0.25$ m³/min (sized for 2.5 times the nominal flow). In Manual and Auto alike an input
beyond them saturates there (the Simulation tab says so); a controller's own bounds can only
narrow them. With the inlet flow raised above $0.25$ m³/min no valve position holds the level,
and the tank fills.

### Model predictive control

The seed controls $c$ and $h$ (the temperature is left uncontrolled, a zero weight) with a
discrete linear model at $T_s = 1$ min. On this nonlinear reactor the MPC linearises at the
present operating point and discretises by zero-order hold at its own sample time, so the
model is only right near that point: the mismatch is real, which is what an offset-free method
must cope with.
"""


@register_plant
class CSTR(Plant):
    name = "cstr"
    title = "CSTR (Pannocchia and Rawlings)"
    summary = "Nonlinear exothermic reactor: concentration, temperature and level; time in min."
    doc = DOC
    parameters = (
        Parameter("F0", "F0", "m³/min", 0.1, 0.01, 1.0, "Nominal inlet flow"),
        Parameter("T0", "T0", "K", 350.0, 250.0, 450.0, "Inlet temperature"),
        Parameter("c0", "c0", "kmol/m³", 1.0, 0.1, 10.0, "Inlet concentration"),
        Parameter("r", "r", "m", 0.219, 0.05, 2.0, "Tank radius"),
        Parameter("k0", "k0", "1/min", 7.2e10, 1e8, 1e13, "Pre-exponential factor", log=True),
        Parameter("EoR", "E/R", "K", 8750.0, 5000.0, 12000.0, "Activation temperature"),
        Parameter("U", "U", "kJ/(min·m²·K)", 54.94, 1.0, 500.0, "Heat-transfer coefficient"),
        Parameter("rho", "ρ", "kg/m³", 1000.0, 500.0, 2000.0, "Density"),
        Parameter("Cp", "Cp", "kJ/(kg·K)", 0.239, 0.05, 5.0, "Heat capacity"),
        Parameter("dH", "ΔH", "kJ/kmol", -5e4, -2e5, 0.0, "Heat of reaction (negative: heat "
                  "released)"),
    )
    states = (
        Variable("c", "c", "kmol/m³", "#1f77b4", "state", (0.7, 1.0), "Concentration of A"),
        Variable("T", "T", "K", "#d62728", "state", (310.0, 340.0), "Reactor temperature"),
        Variable("h", "h", "m", "#2ca02c", "state", (0.4, 0.9), "Level"),
    )
    # The jacket's coolant is water: liquid from 273.15 K to 373.15 K at atmospheric pressure.
    # The outlet valve goes from shut to fully open; it is sized for 2.5 times the nominal flow.
    inputs = (
        Variable("Tc", "Tc", "K", "#9467bd", "mv", (280.0, 320.0), "Coolant temperature",
                 limits=(273.15, 373.15)),
        Variable("F", "F", "m³/min", "#8c564b", "mv", (0.05, 0.15), "Outlet flow",
                 limits=(0.0, 0.25)),
    )
    outputs = (
        Variable("c", "c", "kmol/m³", "#1f77b4", "pv", (0.7, 1.0), "Concentration of A"),
        Variable("T", "T", "K", "#d62728", "pv", (310.0, 340.0), "Reactor temperature"),
        Variable("h", "h", "m", "#2ca02c", "pv", (0.4, 0.9), "Level"),
    )
    disturbances = (
        Variable("dF0", "ΔF0", "m³/min", "#ff7f0e", "disturbance", (-0.02, 0.02),
                 "Change of the inlet flow", measured=False),
    )
    pairings = {"Tc": ("c", "T"), "F": ("h",)}
    measurable_state = True  # concentration, temperature and level are all measured
    time_scale = 60.0  # minutes: a set-point step of the MPC settles in about 20 min
    time_unit = "min"  # the published equations are per minute
    # The reactor's drawing (level, temperature colour, jacket, valve) lives beside it.
    animation = read_asset(__file__, ".js")

    #: The published steady state and the inputs that hold it.
    STEADY = (0.878, 324.5, 0.659)
    U_STEADY = (300.0, 0.1)

    def f(self, t, x, u, d, p):
        c, T, h = x[0], x[1], ca.fmax(x[2], 1e-3)  # an empty tank would divide by zero
        Tc, F = u[0], u[1]
        F0 = p["F0"] + d[0]
        area = math.pi * p["r"] ** 2
        rate = p["k0"] * ca.exp(-p["EoR"] / T) * c
        return [
            F0 * (p["c0"] - c) / (area * h) - rate,
            F0 * (p["T0"] - T) / (area * h) - p["dH"] / (p["rho"] * p["Cp"]) * rate
            + 2 * p["U"] / (p["r"] * p["rho"] * p["Cp"]) * (Tc - T),
            (F0 - F) / area,
        ]

    def x0(self):
        """The steady state at Tc = 300 K for the present parameters, at the published level
        (the published c, T are its values to 3 and 4 digits at the defaults)."""
        return self.steady_state(self.U_STEADY[0], self.STEADY[2])

    def u0(self):
        return np.array([self.U_STEADY[0], self.params["F0"]])

    def steady_state(self, Tc: float, h: float) -> np.ndarray:
        """``(c, T, h)`` with dc/dt = dT/dt = 0 at coolant temperature ``Tc`` and level ``h``
        (Newton from the published point; the level is an integrator, any h holds)."""
        p = self.params
        area = math.pi * p["r"] ** 2
        q = p["F0"] / (area * h)
        a = -p["dH"] / (p["rho"] * p["Cp"])
        b = 2 * p["U"] / (p["r"] * p["rho"] * p["Cp"])
        c, T = self.STEADY[0], self.STEADY[1]
        for _ in range(50):
            k = p["k0"] * math.exp(-p["EoR"] / T)
            dk = k * p["EoR"] / T**2
            g = np.array([q * (p["c0"] - c) - k * c,
                          q * (p["T0"] - T) + a * k * c + b * (Tc - T)])
            J = np.array([[-q - k, -dk * c], [a * k, -q + a * dk * c - b]])
            step = np.linalg.solve(J, -g)
            c, T = c + step[0], T + step[1]
            if abs(step[0]) < 1e-13 and abs(step[1]) < 1e-10:
                break
        return np.array([c, T, h])
