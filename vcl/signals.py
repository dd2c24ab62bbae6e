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
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from typing import Literal

import numpy as np

__all__ = ["Signal", "SignalKind", "parse_signal", "evaluate", "KINDS"]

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
        return evaluate([self], t[None])[0]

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
        t = np.asarray(t, dtype=float)
        return evaluate([self], t[None], left=True)[0]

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


def evaluate(signals: Sequence[Signal], t: np.ndarray, left: bool = False) -> np.ndarray:
    """``signals[b]`` at the times ``t[b]``, shape (B, ...) -> (B, ...); with ``left``, their left
    limits (`Signal.left`).

    The signals of one kind are computed in one expression over all their rows (the engine
    evaluates every signal of every session of a batch each period), element for element the
    arithmetic a signal alone does, since a signal alone is a batch of one: the same bits.
    Most signals of a running class hold still (a constant, a step long past: `Signal.held`)
    and are one number a row.
    """
    out = np.empty(t.shape)
    rows = t.reshape(len(signals), -1)
    since = rows.min(axis=1) if rows.shape[1] and not left else None
    # A signal that never jumps is its own left limit.
    kinds: dict[tuple[str, bool], list[int]] = {}
    held_rows, held = [], []
    for b, sig in enumerate(signals):
        v = sig.held(float(since[b])) if since is not None else None
        if v is None:
            kinds.setdefault((sig.kind, left and not sig.continuous), []).append(b)
        else:
            held_rows.append(b)
            held.append(v)
    if held_rows:
        out[held_rows] = np.reshape(held, (-1,) + (1,) * (t.ndim - 1))
    for (kind, lim), idx in kinds.items():
        group = [signals[b] for b in idx]
        out[idx] = _values(kind, group, t[idx] if len(idx) < len(signals) else t, lim)
    return out


def _values(kind: str, group: list[Signal], t: np.ndarray, left: bool) -> np.ndarray:
    """Signals of one ``kind``, a row of ``t`` each (see the module docstring's shapes)."""
    def field(name: str) -> np.ndarray:
        return np.reshape([getattr(g, name) for g in group], (-1,) + (1,) * (t.ndim - 1))

    o, a = field("offset"), field("amplitude")
    if kind == "constant":
        return np.broadcast_to(o, t.shape)
    start = field("start")
    s = t - start
    # Times are whole multiples of dt / 2 computed in floating point (0.1 * 3 is
    # 0.30000000000000004, 0.7 / 2 * 2 may fall short): a tolerance far below any step keeps a
    # step "at 0.5" acting at 0.5, not at the next RK stage. Just before it (the left limit),
    # the signal has not started.
    tol = 1e-9 * np.maximum(1.0, np.abs(start))
    on = s > tol if left else s >= -tol
    if kind == "step":
        shape = np.ones_like(t)
    elif kind == "ramp":
        shape = s
    elif kind == "sine":
        shape = np.sin(2.0 * np.pi * s / field("period"))
    else:
        phase = np.mod(s / field("period"), 1.0)
        duty = field("duty")
        if left:
            phase = np.where(phase < 1e-9, 1.0, phase)  # just before a period starts
            high = phase <= duty
        else:
            high = phase < duty
        if kind == "square":
            shape = np.where(high, 1.0, -1.0)
        elif kind == "pulse":
            shape = np.where(high, 1.0, 0.0)
        else:  # sawtooth
            shape = phase
    # An overflow (a ramp of 1e308/s) gives inf, which the engine reports by the signal's
    # name; numpy's warning would only repeat it in the server log.
    with np.errstate(over="ignore", invalid="ignore"):
        return np.where(on, o + a * shape, o)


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
