"""A linear plant's declaration: matrices, names and units (a dataclass), and the seed's B.2.3
models as presets."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Signal", "LinearSpec", "PRESETS"]


@dataclass(frozen=True)
class Signal:
    """Name, label, unit and default display range of one state, input or output."""

    name: str
    label: str = ""
    unit: str = ""
    range: tuple[float, float] = (-1.0, 1.0)
    description: str = ""


@dataclass(frozen=True)
class LinearSpec:
    """``x+ = A x + B u + Bd d`` (Ts > 0) or ``dx/dt = A x + B u + Bd d`` (Ts = 0), and
    ``y = C x + D u + Dp p``. ``Am, Bm, Cm`` are the MPC's model where the seed gives one that
    differs from the plant (B.2.3 cases 3 and 7); None: the plant's own."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray | None = None
    Bd: np.ndarray | None = None
    Dp: np.ndarray | None = None
    Ts: float = 0.0
    title: str = "Linear plant"
    states: tuple[Signal, ...] = ()
    inputs: tuple[Signal, ...] = ()
    outputs: tuple[Signal, ...] = ()
    x0: np.ndarray | None = None
    Am: np.ndarray | None = None
    Bm: np.ndarray | None = None
    Cm: np.ndarray | None = None
    source: str = ""
    time_unit: str = "s"
    notes: tuple[str, ...] = field(default_factory=tuple)
    #: A model in deviation variables that a drawing shows in absolute units: per variable
    #: (state, input, output or disturbance) ``(name, drawn as, offset, scale)``, the absolute
    #: value being ``offset + scale * value`` (the CSTR preset's reactor). Empty: none.
    absolute: tuple[tuple[str, str, float, float], ...] = ()

    def __post_init__(self) -> None:
        A = np.atleast_2d(np.asarray(self.A, dtype=float))
        n = A.shape[0]
        B = np.asarray(self.B, dtype=float).reshape(n, -1)
        C = np.asarray(self.C, dtype=float).reshape(-1, n)
        nu, ny = B.shape[1], C.shape[0]
        D = np.zeros((ny, nu)) if self.D is None else np.asarray(self.D, float).reshape(ny, nu)
        Bd = np.zeros((n, 0)) if self.Bd is None else np.asarray(self.Bd, float).reshape(n, -1)
        Dp = np.zeros((ny, 0)) if self.Dp is None else np.asarray(self.Dp, float).reshape(ny, -1)
        x0 = np.zeros(n) if self.x0 is None else np.asarray(self.x0, float).reshape(n)
        for name, m in (("A", A), ("B", B), ("C", C), ("D", D), ("Bd", Bd), ("Dp", Dp),
                        ("x0", x0)):
            object.__setattr__(self, name, m)
        for name, shape in (("Am", (n, n)), ("Bm", (n, nu)), ("Cm", (ny, n))):
            m = getattr(self, name)
            if m is not None:
                object.__setattr__(self, name, np.asarray(m, dtype=float).reshape(shape))
        if A.shape != (n, n):
            raise ValueError(f"A must be square, not {A.shape[0]} x {A.shape[1]}")
        if not math.isfinite(self.Ts) or self.Ts < 0:
            raise ValueError("Ts must be 0 (continuous) or a positive sample time")
        for group, size, prefix in (("states", n, "x"), ("inputs", nu, "u"),
                                    ("outputs", ny, "y")):
            sigs = getattr(self, group)
            if not sigs:
                sigs = tuple(Signal(f"{prefix}{i + 1}") for i in range(size))
            if len(sigs) != size:
                raise ValueError(f"{group} names {len(sigs)} signals for {size}")
            object.__setattr__(self, group, sigs)

    @property
    def sizes(self) -> tuple[int, int, int]:
        return self.A.shape[0], self.B.shape[1], self.C.shape[0]

    def model(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The MPC's model matrices (A, B, C)."""
        return (self.A if self.Am is None else self.Am, self.B if self.Bm is None else self.Bm,
                self.C if self.Cm is None else self.Cm)


def _s(name, label, unit="", lo=-1.0, hi=1.0, description=""):
    return Signal(name, label, unit, (lo, hi), description)


_PHI = math.exp(-5 / 75)

#: The published operating point of the reactor (Pannocchia and Rawlings 2003) that preset 2's
#: deviations are taken around, and the units of the seed's matrices there: c, T and Tc as
#: they are (the concentration-temperature block and Tc's effect on T agree with the ZOH of
#: `plants/cstr.py` within 15 % and 1 %), the level in 0.1 m (the level's column of A is a tenth
#: of the reactor's per metre) and the flows in 0.001 m³/min, hundredths of the nominal
#: 0.1 m³/min (with that level unit, F's effect on the level; the disturbance (4-101) is the
#: inlet flow in the same unit: its effect on the level is -F's). tests/test_linear_plant.py
#: checks these scales against the ZOH of the nonlinear reactor.
CSTR_POINT = {"c": 0.878, "T": 324.5, "h": 0.659, "Tc": 300.0, "F": 0.1, "F0": 0.1}
CSTR_SCALE = {"c": 1.0, "T": 1.0, "h": 0.1, "Tc": 1.0, "F": 1e-3, "F0": 1e-3}
CSTR_ABSOLUTE = (
    *((v, v, CSTR_POINT[v], CSTR_SCALE[v]) for v in ("c", "T", "h", "Tc", "F")),
    *((f"y{v}", v, CSTR_POINT[v], CSTR_SCALE[v]) for v in ("c", "T", "h")),
    ("d", "dF0", 0.0, CSTR_SCALE["F0"]),
)

#: The models of the seed's MPCLoadPlant.m (B.2.3), by its case number.
PRESETS: dict[int, LinearSpec] = {
    1: LinearSpec(
        A=[[-3, 2], [4, -5]], B=[[1, 0], [0, 2]], C=np.eye(2), Bd=0.7 * np.ones(2),
        Dp=0.7 * np.ones(2), title="Two interconnected tanks (continuous)",
        states=(_s("h1", "h1", "", -1, 1, "Level of tank 1"),
                _s("h2", "h2", "", -1, 1, "Level of tank 2")),
        inputs=(_s("q1", "q1", "", -2, 2, "Inflow to tank 1"),
                _s("q2", "q2", "", -2, 2, "Inflow to tank 2")),
        outputs=(_s("y1", "y1", "", -1, 1, "Measured level of tank 1"),
                 _s("y2", "y2", "", -1, 1, "Measured level of tank 2")),
        source="Coughanowr, Process Systems Analysis and Control, p. 459; B.2.3 case 1"),
    2: LinearSpec(
        A=[[0.2511, -3.368e-3, -7.056e-4], [11.06, 0.3296, -2.545], [0, 0, 1]],
        B=[[-5.426e-3, 1.530e-5], [1.297, 0.1218], [0, -6.592e-2]], C=np.eye(3),
        Bd=[-1.762e-5, 7.784e-2, 6.592e-2], Ts=1.0, time_unit="min",
        title="CSTR, discrete (Ts = 1 min)",
        states=(_s("c", "c", "", -0.1, 0.1, "Concentration (deviation)"),
                _s("T", "T", "", -5, 5, "Temperature (deviation)"),
                _s("h", "h", "", -0.3, 0.3, "Level (deviation)")),
        inputs=(_s("Tc", "Tc", "", -10, 10, "Coolant temperature (deviation)"),
                _s("F", "F", "", -5, 5, "Outlet flow (deviation)")),
        outputs=(_s("yc", "y_c", "", -0.1, 0.1, "Measured concentration"),
                 _s("yT", "y_T", "", -5, 5, "Measured temperature"),
                 _s("yh", "y_h", "", -0.3, 0.3, "Measured level")),
        source="Pannocchia and Rawlings (2003), (4-97)-(4-101); B.2.3 case 2",
        notes=("The disturbance d = 1 is the step (4-101) of Figure 4-2.",),
        absolute=CSTR_ABSOLUTE),
    3: LinearSpec(
        A=_PHI * np.eye(2), B=_PHI * np.array([[0.878, -0.88], [1.1, -1.096]]), C=np.eye(2),
        Bm=_PHI * np.array([[0.878, -0.864], [1.082, -1.096]]), Bd=np.ones(2), Ts=1.0,
        title="Ill-conditioned distillation (Ts = 1)",
        inputs=(_s("L", "L", "", -1, 1, "Reflux"), _s("V", "V", "", -1, 1, "Boil-up")),
        outputs=(_s("yD", "y_D", "", -1, 1, "Top composition"),
                 _s("xB", "x_B", "", -1, 1, "Bottom composition")),
        source="Rawlings; B.2.3 case 3 (Cm = eye(2): the printed eye(3) is misprint 4)",
        notes=("The MPC's model Bm differs from the plant's B, as in the seed.",)),
    5: LinearSpec(
        A=[[4 / 3, -2 / 3], [1, 0]], B=[[1], [0]], C=[[-2 / 3, 1]], Bd=np.ones(2),
        Dp=np.ones(1), Ts=1.0, title="Rawlings plant A (Ts = 1)",
        source="Rawlings (1993) plant A; B.2.3 case 5",
        notes=("Bd and Dp are not given in B.2.3: ones.",)),
    6: LinearSpec(
        A=np.diag([0.5, 0.6, 0.5, 0.6]), B=[[0.5, 0], [0, 0.4], [0.25, 0], [0, 0.6]],
        C=[[1, 1, 0, 0], [0, 0, 1, 1]], Bd=np.ones(4), Dp=np.ones(2), Ts=1.0,
        title="Rawlings plant C (Ts = 1)",
        source="Rawlings (1993) plant C, (4-106)-(4-108); B.2.3 case 6",
        notes=("Bd and Dp are not given in B.2.3: ones.",)),
    7: LinearSpec(
        A=[[1, 0, 0, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0, 0, 0],
           [0, 0, 0.799, -0.00172, -0.406, 0.000867, -0.0457, -0.0158],
           [0, 0, 0, 0.645, 0.444, 0.535, 0.159, 0.139],
           [0, 0, 0, 0, 0.120, 0.00229, -0.128, -0.0431],
           [0, 0, 0, 0, 0, 0.0362, 0.0127, -0.296],
           [0, 0, 0, 0, 0, 0, 0.00386, 0.00220],
           [0, 0, 0, 0, 0, 0, 0, 0.000372]],
        B=np.array([[-7.5, 7.5, 0, 7.5, -7.5], [-7.5, 7.5, -7.5, 0, 0],
                    [0.0713, -0.0729, 0, 0, 0.374], [-0.00697, -0.0757, 0, 0, 0.179],
                    [0.0131, -0.0148, 0, 0, 0.00567], [-0.0350, 0.0392, 0, 0, 0.00265],
                    [0.00323, -0.00373, 0, 0, -0.00633],
                    [-0.00170, 0.00201, 0, 0, 0.00435]]) / 0.75,
        Bm=[[-7.5, 7.5, 0, 7.5, -7.5], [-7.5, 7.5, -7.5, 0, 0],
            [0.0713, -0.0729, 0, 0, 0.374], [-0.00697, -0.0757, 0, 0, 0.179],
            [0.0131, -0.0148, 0, 0, 0.00567], [-0.0350, 0.0392, 0, 0, 0.00265],
            [0.00323, -0.00373, 0, 0, -0.00633], [-0.00170, 0.00201, 0, 0, 0.00435]],
        C=[[0, 0, 1.86, -0.396, 0.318, -0.00136, 0.00139, 0.000702],
           [0, 0, 2.28, 0.354, -0.0741, -0.00396, -0.00102, -0.000229],
           [0, 1, 0.00102, -0.000119, -0.000498, 0, -0.000203, -0.000131],
           [-1, 0, -0.00119, -0.000106, 0.000460, 0, 0.000139, -0.000170]],
        Bd=np.ones(8), Ts=1.0, title="Large distillation, 8 states (Ts = 1)",
        source="Muske and Badgwell; B.2.3 case 7 (the 8-state version; the plant's B is the "
               "model's / 0.75)",
        notes=("The plant's B is the MPC model's divided by 0.75, as in the seed.",)),
}
