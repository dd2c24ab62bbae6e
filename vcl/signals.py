"""Signal generators for the set point, the manual MV and the disturbances (seed 2.2.2 item 6).

Each generator is a pure function of time, evaluated vectorised over the RK4 stage times of a whole
period, so a generator costs one numpy expression per period, not a Python call per step.

Shapes, with ``s = t - start`` and ``phase = (s / period) mod 1``, and the value ``offset`` before
``start``:

============ ==============================================================
constant     ``offset`` (amplitude is not used)
step         ``offset + amplitude`` from ``start`` on
ramp         ``offset + amplitude * s`` (amplitude is the slope, units per s)
sine         ``offset + amplitude * sin(2 pi s / period)``
square       ``offset + amplitude`` while ``phase < duty``, else ``offset - amplitude``
pulse        ``offset + amplitude`` while ``phase < duty``, else ``offset``
sawtooth     ``offset + amplitude * phase`` (rises over each period, then drops)
============ ==============================================================
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Literal

import numpy as np

__all__ = ["Signal", "SignalKind", "parse_signal", "KINDS"]

SignalKind = Literal["constant", "step", "ramp", "sine", "square", "pulse", "sawtooth"]
KINDS: tuple[str, ...] = ("constant", "step", "ramp", "sine", "square", "pulse", "sawtooth")

# Short names accepted by the CLI (`--setpoint 'step:value=1,at=0.5'`).
_ALIASES = {"value": "amplitude", "at": "start", "slope": "amplitude", "a": "amplitude"}


@dataclass(frozen=True)
class Signal:
    """A standard test signal. See the module docstring for the shapes."""

    kind: SignalKind = "constant"
    amplitude: float = 0.0
    offset: float = 0.0
    period: float = 1.0
    duty: float = 0.5
    start: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind: unknown signal {self.kind!r} (known: {', '.join(KINDS)})")
        for name in ("amplitude", "offset", "period", "duty", "start"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name}: must be a finite number")
        if self.period <= 0:
            raise ValueError("period: must be positive")
        if not 0.0 <= self.duty <= 1.0:
            raise ValueError("duty: must lie in [0, 1]")

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        # Most signals of a running class are constant, or a step long past: one fill each
        # (the engine evaluates every signal of every session each period).
        if self.kind == "constant":
            return np.full_like(t, self.offset)
        if self.kind == "step" and t.size and t.min() - self.start >= 0.0:
            return np.full_like(t, self.offset + self.amplitude)
        s = t - self.start
        # Times are whole multiples of dt / 2 computed in floating point (0.1 * 3 is
        # 0.30000000000000004, 0.7 / 2 * 2 may fall short): a tolerance far below any step keeps
        # a step "at 0.5" acting at 0.5, not at the next RK stage.
        on = s >= -1e-9 * max(1.0, abs(self.start))
        k, a, o = self.kind, self.amplitude, self.offset
        if k == "step":
            shape = np.ones_like(t)
        elif k == "ramp":
            shape = s
        elif k == "sine":
            shape = np.sin(2.0 * np.pi * s / self.period)
        else:
            phase = np.mod(s / self.period, 1.0)
            if k == "square":
                shape = np.where(phase < self.duty, 1.0, -1.0)
            elif k == "pulse":
                shape = np.where(phase < self.duty, 1.0, 0.0)
            else:  # sawtooth
                shape = phase
        # An overflow (a ramp of 1e308/s) gives inf, which the engine reports by the signal's
        # name; numpy's warning would only repeat it in the server log.
        with np.errstate(over="ignore", invalid="ignore"):
            if on.all():  # started before every instant asked (a running class, nearly always)
                return o + a * shape
            return np.where(on, o + a * shape, o)

    def held(self, since: float) -> float | None:
        """The value from ``since`` on when it no longer changes (a constant, a step already
        taken), the number `__call__` gives at every such instant; else None."""
        if self.kind == "constant":
            return self.offset
        if self.kind == "step" and since - self.start >= 0.0:
            return self.offset + self.amplitude
        return None

    @property
    def continuous(self) -> bool:
        """Whether the signal never jumps (so `left` is the signal itself)."""
        return self.kind in ("constant", "ramp", "sine")

    def left(self, t: np.ndarray | float) -> np.ndarray:
        """The value just before ``t`` (the left limit): differs from ``self(t)`` only where the
        shape jumps at ``t``. An RK step that ends at a jump must see the value before it in
        its last stage, and the next step the value after it in its first."""
        if self.continuous:
            return self(t)
        t = np.asarray(t, dtype=float)
        s = t - self.start
        on = s > 1e-9 * max(1.0, abs(self.start))
        a, o = self.amplitude, self.offset
        if self.kind == "step":
            shape = np.ones_like(t)
        else:
            phase = np.mod(s / self.period, 1.0)
            phase = np.where(phase < 1e-9, 1.0, phase)  # just before a period starts
            if self.kind == "square":
                shape = np.where(phase <= self.duty, 1.0, -1.0)
            elif self.kind == "pulse":
                shape = np.where(phase <= self.duty, 1.0, 0.0)
            else:  # sawtooth
                shape = phase
        with np.errstate(over="ignore", invalid="ignore"):
            return np.where(on, o + a * shape, o)

    def with_(self, **changes: float | str) -> Signal:
        return replace(self, **changes)  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, float | str]:
        return asdict(self)

    def describe(self) -> str:
        """The CLI syntax of this signal, also used in export headers."""
        fields = ",".join(
            f"{k}={v:g}" for k, v in self.to_dict().items() if k != "kind"  # type: ignore[str-format]
        )
        return f"{self.kind}:{fields}"


def parse_signal(text: str) -> Signal:
    """Parse ``kind:key=value,...``, e.g. ``step:value=1,at=0.5`` or ``sine:amplitude=2,period=4``.

    Keys are the `Signal` fields; ``value``/``slope`` stand for amplitude, ``at`` for start and
    ``frequency`` (Hz) sets the period. A bare number is a constant.
    """
    text = text.strip()
    try:
        return Signal(kind="constant", offset=float(text))
    except ValueError:
        pass
    kind, _, rest = text.partition(":")
    kwargs: dict[str, float | str] = {"kind": kind.strip()}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, value = item.partition("=")
        key = _ALIASES.get(key.strip(), key.strip())
        if not eq:
            raise ValueError(f"{item!r}: expected key=value")
        try:
            number = float(value)
        except ValueError:
            raise ValueError(f"{key}: {value!r} is not a number") from None
        if key == "frequency":
            if number <= 0:
                raise ValueError("frequency: must be positive")
            key, number = "period", 1.0 / number
        if key not in {"amplitude", "offset", "period", "duty", "start"}:
            raise ValueError(f"{key}: unknown signal field")
        kwargs[key] = number
    if kwargs["kind"] == "constant" and "amplitude" in kwargs and "offset" not in kwargs:
        kwargs["offset"] = kwargs.pop("amplitude")  # 'constant:value=2' means 2
    return Signal(**kwargs)  # type: ignore[arg-type]
