"""Armature-controlled DC motor (seed 2.3; parameters of DESIGN.md section 4)."""

from __future__ import annotations

import control

from vcl import Parameter, Plant, Variable, read_asset, register_plant

DOC = r"""
## DC motor

An armature-controlled DC motor: the voltage $V$ across the armature drives a current $i$ through
the resistance $R$ and inductance $L$; the current produces the torque $K i$ on a rotor of inertia
$J$ with viscous friction $b$; the turning rotor induces the back-EMF $K\omega$. A load torque
$T_L$ acts as the disturbance.

### Equations

$$J\,\dot\omega = K i - b\,\omega - T_L, \qquad L\,\frac{di}{dt} = V - R i - K\omega,
\qquad \dot\theta = \omega$$

### Transfer functions

Speed: $$\frac{\Omega(s)}{V(s)} = \frac{K}{(J s + b)(L s + R) + K^2}$$

Angle: $$\frac{\Theta(s)}{V(s)} = \frac{K}{s\,\big((J s + b)(L s + R) + K^2\big)}$$

With the defaults ($J = 0.01$, $b = 0.1$, $K = 0.01$, $R = 1$, $L = 0.5$) the speed transfer
function is $0.01/(0.005 s^2 + 0.06 s + 0.1001)$: poles at $-2.0025$ and $-9.9975$, a DC gain of
about $0.0999$ rad/s per volt and a 2 % settling time of about 2.07 s. The angle has an extra pole
at the origin: it is an integrating process, so in Manual a constant voltage makes it grow
without bound.

### State space

With $x = (\theta, \omega, i)$, inputs $(V, T_L)$:

$$\dot x = \begin{pmatrix} 0 & 1 & 0 \\ 0 & -b/J & K/J \\ 0 & -K/L & -R/L \end{pmatrix} x
+ \begin{pmatrix} 0 & 0 \\ 0 & -1/J \\ 1/L & 0 \end{pmatrix}
\begin{pmatrix} V \\ T_L \end{pmatrix}, \qquad
y = \begin{pmatrix} 1 & 0 & 0 \\ 0 & 1 & 0 \end{pmatrix} x$$

### Actuator limits

The armature is fed from a 24 V supply through an H-bridge: the voltage applied is limited to
$-24 \ldots 24$ V, in Manual and Auto alike. A bias or a controller output beyond that saturates
there (the Simulation tab says so); a controller's own **u_min**, **u_max** can only narrow it.
At the default parameters 24 V holds the speed at about 2.4 rad/s.

### Pairing

The voltage is the only manipulated variable; either the speed $\omega$ or the angle $\theta$ can
be the process variable.
"""


@register_plant
class DCMotor(Plant):
    name = "dc_motor"
    title = "DC motor"
    summary = "Armature voltage drives a rotor with inertia and friction; angle or speed as PV."
    parameters = (
        Parameter("J", "J", "kg·m²", 0.01, 1e-4, 1.0, "Rotor moment of inertia", log=True),
        Parameter("b", "b", "N·m·s", 0.1, 0.0, 10.0, "Viscous friction coefficient"),
        Parameter("K", "K", "N·m/A", 0.01, 1e-4, 1.0, "Torque and back-EMF constant (Kt = Ke)",
                  log=True),
        Parameter("R", "R", "Ω", 1.0, 0.01, 100.0, "Armature resistance", log=True),
        Parameter("L", "L", "H", 0.5, 1e-3, 10.0, "Armature inductance", log=True),
    )
    states = (
        Variable("theta", "θ", "rad", "#1f77b4", "state", (-20.0, 20.0), "Rotor angle"),
        Variable("omega", "ω", "rad/s", "#2ca02c", "state", (-2.0, 2.0), "Rotor speed"),
        Variable("i", "i", "A", "#9467bd", "state", (-20.0, 20.0), "Armature current"),
    )
    # A 24 V supply through an H-bridge: the voltage the motor can get is -24 ... +24 V.
    inputs = (Variable("V", "V", "V", "#d62728", "mv", (-24.0, 24.0), "Armature voltage",
                       limits=(-24.0, 24.0)),)
    outputs = (
        Variable("theta", "θ", "rad", "#1f77b4", "pv", (-20.0, 20.0), "Rotor angle"),
        Variable("omega", "ω", "rad/s", "#2ca02c", "pv", (-2.0, 2.0), "Rotor speed"),
    )
    disturbances = (
        Variable("TL", "T_L", "N·m", "#ff7f0e", "disturbance", (-1.0, 1.0), "Load torque"),
    )
    pairings = {"V": ("omega", "theta")}

    doc = DOC
    # The drawing code lives beside this module (dc_motor.js) so it can be linted as JavaScript.
    animation = read_asset(__file__, ".js")
    time_scale = 10.0  # poles near -2 and -10 1/s by default: a speed step settles in about 2 s

    def f(self, t, x, u, d, p):
        omega, i = x[1], x[2]  # x[0] is the angle: it drives nothing
        V, TL = u[0], d[0]
        return [
            omega,
            (p["K"] * i - p["b"] * omega - TL) / p["J"],
            (V - p["R"] * i - p["K"] * omega) / p["L"],
        ]

    def linear_model(self, p):
        J, b, K, R, L = (p[k] for k in ("J", "b", "K", "R", "L"))
        A = [[0, 1, 0], [0, -b / J, K / J], [0, -K / L, -R / L]]
        B = [[0, 0], [0, -1 / J], [1 / L, 0]]
        C = [[1, 0, 0], [0, 1, 0]]
        return control.ss(A, B, C, 0, inputs=["V", "TL"], outputs=["theta", "omega"],
                          states=["theta", "omega", "i"])
