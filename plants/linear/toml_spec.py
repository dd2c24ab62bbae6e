"""An instructor's linear plant from a TOML file, validated by pydantic.

Keys: ``A``, ``B``, ``C`` (arrays of rows) and optionally ``D``, ``Bd``, ``p`` (the output
disturbance's direction, one entry per output, or rows), ``Ts`` (0 or absent: continuous),
``title``, ``states``, ``inputs``, ``outputs`` (names, or tables with ``name``, ``unit``,
``label``, ``range``, ``description``), ``x0`` and ``time_unit`` ("s" or "min": the unit of
``Ts`` and of the plant's time). Anything else is an error, as are wrong shapes
and non-finite entries; every error names the file, the line and the key.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .spec import LinearSpec, Signal

__all__ = ["LinearFileError", "load_spec", "plant_name"]

_IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_RESERVED = {"t", "r", "e"}


class LinearFileError(ValueError):
    """A TOML plant file that cannot be used: ``file:line: key: message``."""

    def __init__(self, path: Path, line: int | None, key: str, message: str) -> None:
        where = f"{path}:{line}" if line else str(path)
        super().__init__(f"{where}: {key}: {message}" if key else f"{where}: {message}")
        self.path, self.line, self.key, self.message = path, line, key, message


class SignalEntry(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    name: str
    unit: str = ""
    label: str = ""
    range: tuple[float, float] = (-1.0, 1.0)
    description: str = ""

    @field_validator("name")
    @classmethod
    def _identifier(cls, v: str) -> str:
        if not _IDENT.match(v) or v in _RESERVED or v.startswith(("r_", "e_")):
            raise ValueError(f"{v!r} is not a usable name (an identifier; t, r, e and names "
                             "starting with r_ or e_ are reserved)")
        return v


Matrix = list[list[float]]


class LinearFile(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    A: Matrix
    B: Matrix
    C: Matrix
    D: Matrix | None = None
    Bd: Matrix | list[float] | None = None
    p: Matrix | list[float] | None = None
    Ts: float = Field(0.0, ge=0.0)
    title: str | None = None
    states: list[str | SignalEntry] | None = None
    inputs: list[str | SignalEntry] | None = None
    outputs: list[str | SignalEntry] | None = None
    x0: list[float] | None = None
    time_unit: Literal["s", "min"] = "s"

    @model_validator(mode="after")
    def _shapes(self) -> LinearFile:
        def shape(key: str, m) -> tuple[int, int]:
            rows = {len(r) for r in m}
            if not m or len(rows) != 1 or 0 in rows:
                raise _KeyError(key, "must be a non-empty array of rows of equal length")
            return len(m), rows.pop()

        n, n2 = shape("A", self.A)
        if n != n2:
            raise _KeyError("A", f"must be square, not {n} x {n2}")
        nb, nu = shape("B", self.B)
        if nb != n:
            raise _KeyError("B", f"has {nb} rows; A has {n}")
        ny, nc = shape("C", self.C)
        if nc != n:
            raise _KeyError("C", f"has {nc} columns; A has {n}")
        if self.D is not None and shape("D", self.D) != (ny, nu):
            raise _KeyError("D", f"must be {ny} x {nu} (outputs x inputs)")
        for key, size in (("Bd", n), ("p", ny)):
            m = getattr(self, key)
            if m is not None:
                if m and not isinstance(m[0], list):
                    if len(m) != size:
                        raise _KeyError(key, f"must have {size} entries")
                elif shape(key, m)[0] != size:
                    raise _KeyError(key, f"must have {size} rows")
        if self.x0 is not None and len(self.x0) != n:
            raise _KeyError("x0", f"must have {n} entries, one per state")
        for key, size in (("states", n), ("inputs", nu), ("outputs", ny)):
            names = getattr(self, key)
            if names is not None:
                if len(names) != size:
                    raise _KeyError(key, f"names {len(names)} signals for {size}")
                plain = [e if isinstance(e, str) else e.name for e in names]
                for name in plain:
                    try:
                        SignalEntry._identifier(name)
                    except ValueError as exc:
                        raise _KeyError(key, str(exc)) from None
                if len(set(plain)) != len(plain):
                    raise _KeyError(key, "names a signal twice")
        return self


class _KeyError(ValueError):
    def __init__(self, key: str, message: str) -> None:
        super().__init__(message)
        self.key = key


def _line_of(text: str, key: str) -> int | None:
    m = re.search(rf"^\s*{re.escape(key)}\s*=", text, re.MULTILINE)
    return text.count("\n", 0, m.start()) + 1 if m else None


def plant_name(path: Path) -> str:
    """The registry name of a TOML plant: its file's stem, made an identifier."""
    stem = re.sub(r"\W", "_", path.stem)
    return stem if _IDENT.match(stem) else f"linear_{stem}"


def _signals(entries, prefix: str, size: int) -> tuple[Signal, ...]:
    if entries is None:
        return tuple(Signal(f"{prefix}{i + 1}") for i in range(size))
    out = []
    for e in entries:
        if isinstance(e, str):
            out.append(Signal(e, e))
        else:
            out.append(Signal(e.name, e.label or e.name, e.unit, tuple(e.range), e.description))
    return tuple(out)


def load_spec(path: Path | str) -> LinearSpec:
    """The `LinearSpec` of a TOML file; raises `LinearFileError` naming file, line and key."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise LinearFileError(path, None, "", f"cannot be read ({exc.strerror})") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        raise LinearFileError(path, int(m.group(1)) if m else None, "",
                              f"not valid TOML ({exc})") from None
    try:
        f = LinearFile.model_validate(raw)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = [str(p) for p in err["loc"]]
        key = loc[0] if loc else ""
        cause = err.get("ctx", {}).get("error")
        if isinstance(cause, _KeyError):
            key, message = cause.key, str(cause)
        elif err["type"] == "extra_forbidden":
            message = ("unknown key (known: A, B, C, D, Bd, p, Ts, title, states, inputs, "
                       "outputs, x0, time_unit)")
        else:
            message = f"{err['msg']}" + (f" (at {'.'.join(loc[1:])})" if len(loc) > 1 else "")
        raise LinearFileError(path, _line_of(text, key) if key else None, key,
                              message) from None
    n, nu, ny = len(f.A), len(f.B[0]), len(f.C)

    def column(m, rows):
        if m is None:
            return None
        a = np.asarray(m, dtype=float)
        return a.reshape(rows, -1)

    return LinearSpec(
        A=f.A, B=f.B, C=f.C, D=f.D, Bd=column(f.Bd, n), Dp=column(f.p, ny), Ts=f.Ts,
        title=f.title or path.stem, states=_signals(f.states, "x", n),
        inputs=_signals(f.inputs, "u", nu), outputs=_signals(f.outputs, "y", ny),
        x0=f.x0, source=str(path), time_unit=f.time_unit)
