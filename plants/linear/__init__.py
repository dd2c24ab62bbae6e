"""Linear plants from matrices: the seed's B.2.3 models as presets, and an instructor's own
from a TOML file (`plants/linear/toml_spec.py`).

A plant with ``Ts > 0`` is discrete: the engine applies ``x(k+1) = A x(k) + B u(k) + Bd d(k)``
exactly at its sample instants (`update`), no RK; ``Ts = 0`` is continuous, integrated by RK4.
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import control
import numpy as np

from vcl import Parameter, Plant, Variable, register_plant
from vcl.registry import read_asset, register_file_loader

from .spec import PRESETS, LinearSpec

__all__ = ["Linear", "plant_class"]

COLOURS = ("#1f77b4", "#2ca02c", "#9467bd", "#17becf", "#bcbd22", "#e377c2", "#7f7f7f",
           "#8c564b")
MV_COLOURS = ("#d62728", "#ff7f0e", "#8c564b", "#e377c2", "#7f7f7f")
CASES = tuple(PRESETS)

DOC = r"""
## Linear plant

$$x(k+1) = A\,x(k) + B\,u(k) + B_d\,d(k), \qquad y(k) = C\,x(k) + D\,u(k) + D_p\,p(k)$$

for a discrete plant (sample time $T_s > 0$, applied exactly at the sample instants), or
$\dot x = A x + B u + B_d d$ for a continuous one ($T_s = 0$, integrated by RK4). $d$ is a state
disturbance and $p$ an output disturbance (4-1), (4-2); neither is measured, so an MPC must
estimate them or be offset-free without them.

**preset** chooses one of the seed's models (MPCLoadPlant.m, B.2.3):

| preset | model | B.2.3 case | $T_s$ |
|---|---|---|---|
| 1 | two interconnected tanks | 1 | continuous |
| 2 | CSTR of Pannocchia and Rawlings (4-97)-(4-101) | 2 | 1 min |
| 3 | ill-conditioned distillation ($C_m = I_2$: the printed eye(3) is a misprint) | 3 | 1 |
| 4 | Rawlings plant A | 5 | 1 |
| 5 | Rawlings plant C (4-106)-(4-108) | 6 | 1 |
| 6 | large distillation, 8 states | 7 | 1 |

Preset 2 is drawn as the reactor in absolute units (the published operating point plus the
deviations, the level in 0.1 m and the flows in 0.001 m³/min, as the seed's matrices have
them); the others as gauges. In presets 3 and 7 the MPC's model differs from the plant, as in
the seed. **gain** multiplies
the plant's $B$ while a discrete plant's MPC model keeps the nominal one: 1.2 is the 20 %
input-gain mismatch of the replication (`vcl replicate mpc`).

An instructor adds a model with a TOML file in a `--plugins` folder (see docs/mpc.md):

```toml
title = "Two-state example"
Ts = 0.5
A = [[0.9, 0.1], [0.0, 0.8]]
B = [[0.0], [0.5]]
C = [[1.0, 0.0]]
states = ["x1", "x2"]
inputs = [{ name = "q", unit = "m3/s" }]
outputs = ["level"]
```
"""


class Linear(Plant):
    """A linear plant; `spec` fixes the model of a TOML plant, else the preset chooses."""

    name = "linear"
    title = "Linear plant (seed B.2.3 models)"
    summary = "x(k+1) = A x + B u + Bd d, y = C x + D u + Dp p: the seed's MPC plants."
    doc = DOC
    parameters: ClassVar = (
        Parameter("preset", "preset", "", 2, 1, len(CASES), "Model of B.2.3",
                  live=False, kind="int",
                  choices=tuple(f"{i}: {PRESETS[c].title}, B.2.3 case {c}"
                                for i, c in enumerate(CASES, 1))),
        Parameter("gain", "gain", "", 1.0, 0.1, 5.0, "Factor on the plant's input matrix B "
                  "(the MPC's model of a discrete plant keeps 1)"),
    )
    measurable_state = True  # the seed's "no estimator" rows measure the state
    spec: ClassVar[LinearSpec | None] = None
    time_scale = 60.0
    # The CSTR preset's reactor in absolute units (`LinearSpec.absolute`); the generic
    # gauges for every other model (plants/linear/animation.js).
    animation = read_asset(str(Path(__file__).with_name("animation.py")), ".js")

    @classmethod
    def info(cls, instance: Plant | None = None) -> dict[str, object]:
        """The declaration, with the drawing's absolute units of a model in deviations."""
        out = super().info(instance)
        plant = instance if instance is not None else cls()
        out["absolute"] = [{"name": n, "as": a, "offset": o, "scale": k}
                           for n, a, o, k in plant.current().absolute] or None
        return out

    def current(self) -> LinearSpec:
        if type(self).spec is not None:
            return type(self).spec
        return PRESETS[CASES[int(self.params.get("preset", 2)) - 1]]

    def build(self) -> None:
        s = self.current()
        self._s = s
        self.time_unit = s.time_unit  # the CSTR preset's equations are per minute

        def var(sig, role, colour):
            lo, hi = sig.range
            return Variable(sig.name, sig.label or sig.name, sig.unit, colour, role, (lo, hi),
                            sig.description)

        self.states = tuple(var(v, "state", COLOURS[i % len(COLOURS)])
                            for i, v in enumerate(s.states))
        self.inputs = tuple(var(v, "mv", MV_COLOURS[i % len(MV_COLOURS)])
                            for i, v in enumerate(s.inputs))
        self.outputs = tuple(var(v, "pv", COLOURS[(i + 3) % len(COLOURS)])
                             for i, v in enumerate(s.outputs))
        dist = [Variable(f"d{j + 1}" if s.Bd.shape[1] > 1 else "d",
                         f"d{j + 1}" if s.Bd.shape[1] > 1 else "d", "", "#ff7f0e",
                         "disturbance", (-1.0, 1.0), "State disturbance", measured=False)
                for j in range(s.Bd.shape[1])]
        dist += [Variable(f"p{j + 1}" if s.Dp.shape[1] > 1 else "p",
                          f"p{j + 1}" if s.Dp.shape[1] > 1 else "p", "", "#bcbd22",
                          "disturbance", (-1.0, 1.0), "Output disturbance", measured=False)
                 for j in range(s.Dp.shape[1])]
        self.disturbances = tuple(dist)
        outs = tuple(v.name for v in self.outputs)
        # Each MV may control any output; the default pairs MV j with output j.
        self.pairings = {mv.name: outs[j:] + outs[:j] if j < len(outs) else outs
                         for j, mv in enumerate(self.inputs)}

    # ------------------------------------------------------------------ equations
    def sample_time(self) -> float:
        return float(self.current().Ts)

    def f(self, t, x, u, d, p):
        s = self._s
        n, nu, _ = s.sizes
        if s.Ts > 0:
            return [0] * n  # discrete: the state moves only at the samples (`update`)
        nd = s.Bd.shape[1]
        return [sum(float(s.A[i, j]) * x[j] for j in range(n))
                + p["gain"] * sum(float(s.B[i, j]) * u[j] for j in range(nu))
                + sum(float(s.Bd[i, j]) * d[j] for j in range(nd)) for i in range(n)]

    def h(self, t, x, u, d, p):
        s = self._s
        n, nu, ny = s.sizes
        nd = s.Bd.shape[1]
        return [sum(float(s.C[i, j]) * x[j] for j in range(n))
                + sum(float(s.D[i, j]) * u[j] for j in range(nu))
                + sum(float(s.Dp[i, j]) * d[nd + j] for j in range(s.Dp.shape[1]))
                for i in range(ny)]

    def update(self, t, x, u, d, p) -> np.ndarray:
        """The state at the next sample of a discrete plant."""
        s = self._s
        nd = s.Bd.shape[1]
        return s.A @ x + p["gain"] * (s.B @ u) + s.Bd @ np.asarray(d, dtype=float)[:nd]

    def x0(self):
        return self.current().x0.copy()

    def discrete_model(self):
        """The MPC's model of a discrete plant: ``(A, B, C, D, Bd, p)`` (None: continuous)."""
        s = self.current()
        if s.Ts <= 0:
            return None
        A, B, C = s.model()
        return A, B, C, s.D, np.zeros((A.shape[0], 0)), np.zeros(C.shape[0])

    def linear_model(self, p):
        s = self.current()
        B = np.hstack([p["gain"] * s.B, s.Bd, np.zeros((s.A.shape[0], s.Dp.shape[1]))])
        D = np.hstack([s.D, np.zeros((s.C.shape[0], s.Bd.shape[1])), s.Dp])
        return control.ss(s.A, B, s.C, D, s.Ts if s.Ts > 0 else 0,
                          inputs=[v.name for v in (*self.inputs, *self.disturbances)],
                          outputs=[v.name for v in self.outputs],
                          states=[v.name for v in self.states])


register_plant(Linear)


def _tex(m: np.ndarray) -> str:
    rows = [" & ".join(f"{v:.4g}" for v in row) for row in np.atleast_2d(m)]
    return r"\begin{pmatrix}" + r" \\ ".join(rows) + r"\end{pmatrix}"


def matrices_doc(spec: LinearSpec) -> str:
    """The model's matrices and poles as Markdown with TeX (the Plant tab)."""
    kind = (f"discrete, $T_s = {spec.Ts:g}$" if spec.Ts > 0 else "continuous")
    parts = [f"$$A = {_tex(spec.A)}, \\quad B = {_tex(spec.B)}, \\quad C = {_tex(spec.C)}$$"]
    if np.any(spec.D):
        parts.append(f"$$D = {_tex(spec.D)}$$")
    if spec.Bd.size:
        parts.append(f"$$B_d = {_tex(spec.Bd)}$$")
    poles = ", ".join(f"{z.real:.4g}" + (f" {'+' if z.imag > 0 else '-'} {abs(z.imag):.4g}j"
                                          if abs(z.imag) > 1e-12 else "")
                      for z in np.linalg.eigvals(spec.A))
    var = "z" if spec.Ts > 0 else "s"
    return (f"### The model ({kind})\n\n" + "\n\n".join(parts)
            + f"\n\nPoles (eigenvalues of $A$, in ${var}$): {poles}.\n")


def plant_class(spec: LinearSpec, name: str, origin: str = "") -> type[Linear]:
    """A plant class of its own for ``spec`` (an instructor's TOML file)."""
    doc = (f"## {spec.title}\n\nA linear plant from `{origin or name}`.\n\n"
           + matrices_doc(spec) + "\n" + DOC.split("**preset**")[0])
    return type(f"Linear_{name}", (Linear,), {
        "name": name, "title": spec.title, "summary": f"Linear plant from {origin or name}.",
        "doc": doc, "spec": spec,
        "parameters": (Linear.parameters[1],),
        "__module__": __name__ + ".toml",
    })


def load_toml_folder(registry, folder) -> None:
    """Register a plant for every ``*.toml`` in ``folder`` (for `vcl.registry.Registry`'s
    plugin folders); a malformed file is recorded as a load problem naming its file, line and
    key, like a broken module, and skipped."""
    from pathlib import Path

    from vcl.registry import LoadProblem

    from .toml_spec import LinearFileError, load_spec, plant_name

    for path in sorted(Path(folder).glob("*.toml")):
        if path.name.startswith("_"):
            continue
        try:
            spec = load_spec(path)
        except LinearFileError as exc:
            registry.problems.append(LoadProblem(str(path), str(exc)))
            continue
        registry.add(plant_class(spec, plant_name(path), str(path)), str(path))


def _presets_doc() -> str:
    out = ["", "### The presets' models", ""]
    for i, c in enumerate(CASES, 1):
        spec = PRESETS[c]
        out.append(f"**{i}: {spec.title}** ({spec.source}).")
        out.append("")
        if spec.A.shape[0] <= 4:
            out.append(matrices_doc(spec).split("\n", 2)[2])
        else:
            out.append(f"{spec.A.shape[0]} states, {spec.B.shape[1]} inputs, "
                       f"{spec.C.shape[0]} outputs (the Analysis tab shows its poles).")
        out.extend(f"{n}" for n in spec.notes)
        out.append("")
    return "\n".join(out)


Linear.doc = DOC + _presets_doc()
# An instructor's folder (`vcl serve --plugins DIR`) may hold linear plants as TOML files.
register_file_loader("*.toml", load_toml_folder)
