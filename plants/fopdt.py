"""First-order plus dead time (FOPDT) plant, K e^(-theta s)/(tau s + 1) (seed 3.2, (3-5))."""

from __future__ import annotations

import control

from vcl import Parameter, Plant, Variable, read_asset, register_plant

DOC = r"""
## First order plus dead time (FOPDT)

The most used model of process control (seed chapter 3, equation (3-5)): a gain $K$, a lag with
time constant $\tau$ and a pure delay (dead time) $\theta$, as when material takes $\theta$ seconds
to travel along a pipe before it reaches a well-mixed tank.

$$G_p(s) = \frac{Y(s)}{U(s)} = \frac{K}{\tau s + 1}\,e^{-\theta s}$$

### Equation

$$\tau\,\frac{dy}{dt} = -y + K\,\big(u(t - \theta) + d(t)\big)$$

The disturbance $d$ enters at the plant's input after the pipe, so it is not delayed.

### Step response

After a step of height $\Delta u$ at $t = 0$ from rest:

$$y(t) = 0 \;\; (t < \theta), \qquad
y(t) = K\,\Delta u\,\Big(1 - e^{-(t-\theta)/\tau}\Big) \;\; (t \ge \theta)$$

**Reading K, tau and theta from a step test** (Manual mode, a step in the MV):

- $\theta$ is the time between the step and the first movement of $y$;
- $K = \Delta y_\infty / \Delta u$, the final change of the output over the change of the input;
- $\tau$ is the time from the end of the dead time until $y$ has covered 63.2 % of its final
  change ($1 - e^{-1}$); it is also where the tangent at the start of the rise meets the final
  value.

### State space (without the delay)

$$\dot y = -\frac{1}{\tau}\,y + \begin{pmatrix}\frac{K}{\tau} & \frac{K}{\tau}\end{pmatrix}
\begin{pmatrix} u(t-\theta) \\ d \end{pmatrix}$$

### Dead time in the simulation

The delay is exact: the lab keeps the history of the controller's output and interpolates it at
every RK4 stage time $t - \theta$. The parameter $\theta$ can be changed while running; the output
never jumps (the lag is in between), and $\theta = 0$ removes the delay. The Analysis tab uses the
exact delay (phase $-\omega\theta$) in Bode, Nyquist and Nichols, and a Padé approximation for
poles and zeros.

### Why it matters here

A PI controller follows a ramp set point of slope $a$ with the steady error
$a\,\tau_I/(K K_c)$; a PI² controller (chapter 3) follows it with none. The PI² controller's
"Tune from FOPDT" action reads $K$, $\tau$ and $\theta$ from this plant.

### No actuator limits

The FOPDT stands for any self-regulating process in deviation variables, so it declares no
actuator limits: $u$ is applied whatever its value (chapter 3's ramps run for thousands of
seconds). To study a real valve, set the controller's **u_min** and **u_max** (0 and 100 for a
0-100 % valve in absolute terms).
"""


@register_plant
class FOPDT(Plant):
    name = "fopdt"
    title = "First order plus dead time"
    summary = "Gain, lag and a pure delay: K e^(-theta s)/(tau s + 1); the plant of chapter 3."
    parameters = (
        Parameter("K", "K", "", 1.0, -100.0, 100.0, "Steady-state gain (PV units per MV unit)"),
        Parameter("tau", "tau", "s", 10.0, 1e-3, 1e4, "Time constant of the lag", log=True),
        Parameter("theta", "theta", "s", 2.5, 0.0, 1e3, "Dead time (transport delay)"),
    )
    states = (Variable("y", "y", "", "#1f77b4", "state", (-2.0, 12.0), "Output"),)
    inputs = (Variable("u", "u", "", "#d62728", "mv", (-2.0, 12.0), "Input (valve opening)"),)
    outputs = (Variable("y", "y", "", "#1f77b4", "pv", (-2.0, 12.0), "Output"),)
    disturbances = (
        Variable("d", "d", "", "#ff7f0e", "disturbance", (-1.0, 1.0),
                 "Input disturbance (not delayed)"),
    )
    pairings = {"u": ("y",)}

    doc = DOC
    # Material moving along a pipe for theta seconds, drawn from the recorded u history.
    animation = read_asset(__file__, ".js")
    time_scale = 120.0  # tau = 10 s, theta = 2.5 s: a step settles in about 50 s

    def f(self, t, x, u, d, p):
        # u is already the input delayed by theta (the engine's history, see dead_time).
        return [(p["K"] * (u[0] + d[0]) - x[0]) / p["tau"]]

    def dead_time(self, p):
        return float(p["theta"])

    def linear_model(self, p):
        K, tau = p["K"], p["tau"]
        return control.ss([[-1.0 / tau]], [[K / tau, K / tau]], [[1.0]], [[0.0, 0.0]],
                          inputs=["u", "d"], outputs=["y"], states=["y"])
