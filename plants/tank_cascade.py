"""A cascade of n equal tanks: a plant whose size is a structural parameter."""

from __future__ import annotations

from dataclasses import replace

from vcl import Parameter, Plant, Variable, register_plant

DOC = r"""
## Tank cascade

$n$ equal tanks drain one into the next. The inflow $q$ fills the first; each tank's outflow,
proportional to its level, fills the next:

$$\tau\,\dot h_1 = K q - h_1, \qquad \tau\,\dot h_i = h_{i-1} - h_i \quad (i = 2 \dots n),$$

so the last level $h_n$ answers a step of $q$ like $K/(\tau s + 1)^n$. With one tank it is a
first-order lag; with many, the same total time $n\tau$ looks more and more like a **dead time**
followed by a short rise (Strejc's method identifies a plant by the $n$ of its step). Try $n$ = 1,
3, 10 and 50 with $n\tau$ held fixed, and compare the step with an FOPDT.

The inflow comes from a pump: it delivers $0 \ldots 5$ m³/s and cannot draw water out of the
first tank, so an inflow asked for beyond that range saturates there, in Manual and Auto alike
(the Simulation tab says so).

The number of tanks is a structural parameter: changing it rebuilds the plant (the page keeps
running meanwhile), its variables follow it, and only the levels of the first and the last tank
and of every tenth are recorded, so a cascade of 200 tanks keeps the record small. The mean
level $\bar h$ of all the tanks (a derived output) is recorded too.
"""

#: Record the levels of the first and last tank and of every tenth (a long cascade stays small).
RECORD_EVERY_TANK = 10


@register_plant
class TankCascade(Plant):
    name = "tank_cascade"
    title = "Tank cascade"
    summary = "n equal tanks in series: from a first-order lag to a dead time as n grows."
    parameters = (
        Parameter("n", "n", "", 3, 1, 500, "Number of tanks", live=False, kind="int"),
        Parameter("K", "K", "m per m³/s", 1.0, -100.0, 100.0, "Gain of the inflow"),
        Parameter("tau", "tau", "s", 1.0, 1e-3, 1e3, "Time constant of one tank", log=True),
    )
    doc = DOC
    # The inflow comes from a pump: it delivers up to 5 m³/s and cannot draw water back.
    inputs = (Variable("q", "q", "m³/s", "#d62728", "mv", (0.0, 2.0), "Inflow to tank 1",
                       limits=(0.0, 5.0)),)
    derived = (Variable("h_mean", "h̄", "m", "#9467bd", "derived", (0.0, 2.0),
                        "Mean level of all the tanks"),)
    time_scale = 20.0

    def build(self) -> None:
        n = int(self.params["n"])
        colours = ("#1f77b4", "#17becf")
        self.states = tuple(
            Variable(f"h{i}", f"h{i}", "m", colours[i % 2], "state", (0.0, 2.0),
                     f"Level of tank {i}",
                     recorded=(i in (1, n) or i % RECORD_EVERY_TANK == 0))
            for i in range(1, n + 1))
        last = self.states[-1]
        self.outputs = (replace(last, role="pv", description="Level of the last tank"),)
        self.pairings = {"q": (last.name,)}

    def derive(self, t, x, u, d, p):
        # The mean level: all the water in the cascade, whatever is recorded tank by tank.
        return [sum(x[i] for i in range(len(self.states))) / len(self.states)]

    def f(self, t, x, u, d, p):
        n = len(self.states)
        dh = [(p["K"] * u[0] - x[0]) / p["tau"]]
        dh += [(x[i - 1] - x[i]) / p["tau"] for i in range(1, n)]
        return dh
