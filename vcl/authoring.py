"""Authoring that checks itself (issue 10): a plant or controller module checked by file, line
and name, as ``vcl check FILE.py`` prints it and ``vcl serve --plugins`` logs it.

`check_path` imports a module (a ``*.py`` file or a package folder) or every module of a
folder as the registry would, runs the contract checker (`vcl.checks`) on each class it
registers, and then, for a plant that keeps it, its own `linear_model` (if any) against finite
differences of ``f`` and ``h``, and 10^5 RK steps at its defaults in Manual: every
problem becomes a `Finding` that names the file, the line (the line of the item the message
names, else of the method, else of the class) and the module's name, with the checker's
sentence.
"""

from __future__ import annotations

import inspect
import re
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .registry import Registry, import_path

__all__ = ["Finding", "check_path", "check_module", "module_files", "watch", "RUN_STEPS"]

#: RK steps a plant is run for at its defaults (the issue: 10^5 with no non-finite value).
RUN_STEPS = 100_000
#: Methods of the contracts a message may name (the line is then that method's).
_METHODS = ("f", "h", "derive", "x0", "u0", "update", "output", "deriv", "initial_state",
            "step", "reset", "build", "sample_time", "dead_time", "linear_model")


@dataclass(frozen=True)
class Finding:
    """One problem of a module: where it is and what is wrong, in a sentence."""

    file: str
    line: int
    name: str  # "plant 'first_order'", or the file's name when nothing was registered
    message: str

    def __str__(self) -> str:
        return f"{_shown(self.file)}:{self.line}: {self.name}: {self.message}"


def _shown(file: str) -> str:
    """``file`` relative to the working folder when it lies in it (as the user typed it)."""
    import os

    try:
        rel = os.path.relpath(file)
    except ValueError:
        return file
    return file if rel.startswith("..") else rel


def module_files(path: Path) -> list[Path]:
    """The modules ``path`` holds: itself (a ``*.py`` file or a package folder), or each
    ``*.py`` and package of a folder (names starting with ``_`` are helpers)."""
    if path.is_file() or (path / "__init__.py").is_file():
        return [path]
    if not path.is_dir():
        return []
    found = [p for p in path.glob("*.py")] + [p for p in path.iterdir()
                                              if (p / "__init__.py").is_file()]
    return sorted((p for p in found if not p.name.startswith("_")), key=lambda p: p.stem)


def _frame_line(tb: traceback.StackSummary | list, path: Path) -> int:
    """The last line of the traceback that lies in ``path`` (a file or a package folder)."""
    root = path.resolve()
    for frame in reversed(tb):
        try:
            f = Path(frame.filename).resolve()
        except (OSError, ValueError):
            continue
        if f == root or root in f.parents:
            return int(frame.lineno or 1)
    return 1


def _locate(cls: type, message: str, exc: BaseException | None) -> tuple[str, int]:
    """File and line of what ``message`` names in ``cls``'s source."""
    try:
        file = inspect.getsourcefile(cls) or "?"
        lines, start = inspect.getsourcelines(cls)
    except (OSError, TypeError):
        return getattr(sys.modules.get(cls.__module__), "__file__", "?") or "?", 1
    if exc is not None and not _is_contract(exc):
        # The module's own code raised: the deepest of its lines on the way.
        line = _frame_line(traceback.extract_tb(exc.__traceback__), Path(file))
        if line > 1:
            return file, line
    # What the message quotes ('blue', 'x'), then the name it starts with ("parameter K:").
    words = re.findall(r"'([^']+)'", message) + re.findall(r"\"([^\"]+)\"", message)
    m = re.match(r"^(?:parameter |derived output |\w+: )?([A-Za-z_]\w*)\b", message)
    words += [m.group(1)] if m else []
    for word in words:
        for i, text in enumerate(lines):
            if f'"{word}"' in text or f"'{word}'" in text:
                return file, start + i
    for word in re.findall(r"[A-Za-z_]\w*", message):
        if word in _METHODS:
            for i, text in enumerate(lines):
                if re.match(rf"\s*def {word}\(", text):
                    return file, start + i
    return file, start


def _is_contract(exc: BaseException) -> bool:
    from .checks import ContractError

    return isinstance(exc, ContractError)


class _Checking(Registry):
    """A registry that keeps the class and the exception of every refusal."""

    def __init__(self) -> None:
        super().__init__()
        self.refused: list[tuple[type, str, BaseException]] = []

    def add(self, cls: type, origin: str) -> None:
        from .checks import check_controller, check_plant

        kind = cls._vcl_kind  # type: ignore[attr-defined]
        try:
            (check_plant if kind == "plant" else check_controller)(cls)
        except Exception as exc:  # noqa: BLE001 - every failure is the module's, and named
            self.refused.append((cls, origin, exc))
            return
        (self.plants if kind == "plant" else self.controllers)[cls.name] = cls
        self.origins[(kind, cls.name)] = origin


def _label(cls: type) -> str:
    kind = getattr(cls, "_vcl_kind", "module")
    return f"{kind} {getattr(cls, 'name', '') or cls.__name__!r}"


def _import_finding(path: Path, message: str) -> Finding:
    """An import that failed: the line from the traceback (a syntax error's own)."""
    exc = sys.exc_info()[1]
    line = 1
    if isinstance(exc, SyntaxError) and exc.lineno:
        line = exc.lineno
    elif exc is not None:
        line = _frame_line(traceback.extract_tb(exc.__traceback__), path)
    file = str(path / "__init__.py") if path.is_dir() else str(path)
    if isinstance(exc, SyntaxError) and exc.filename:
        file = exc.filename
    return Finding(file, line, path.name, message)


def _load(reg: _Checking, path: Path) -> Finding | None:
    """Import ``path`` into ``reg`` (as `Registry.load_file`, keeping the exception)."""
    import hashlib

    digest = hashlib.sha1(str(path.parent.resolve()).encode()).hexdigest()[:8]
    modname = f"vcl_check_{digest}.{path.stem}"
    try:
        module = import_path(path, modname)
    except (Exception, SystemExit) as exc:
        what = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        if isinstance(exc, SyntaxError):
            what = f"a syntax error: {exc.msg}"
        return _import_finding(path, f"the module cannot be imported ({what})")
    if not reg.load_module(module, str(path)):
        return Finding(str(path), 1, path.name, "registers no plant or controller (decorate a "
                       "class with @register_plant or @register_controller)")
    return None


#: Instructions per chunk of the check's run: a chunk of a small step (the first-order lag's 45)
#: is 1000 steps, a larger step's fewer, so that expanding a chunk stays cheap; the engine's own
#: 50-step periods would cross into CasADi 2000 times, its largest cost.
_CHUNK_INSTRUCTIONS = 150_000


def _chunk_steps(sim: Any) -> int:
    """Steps per chunk for ``sim``'s check run: a multiple of 50 between 50 and 1000."""
    from .compile import EXPAND_MAX

    size = max(1, int(sim.wiring().program.step.n_instructions()))
    if size > EXPAND_MAX:  # a large step is repeated by mapaccum, never expanded: any length
        return 1000
    return max(50, min(1000, _CHUNK_INSTRUCTIONS // size // 50 * 50))


def _run_plant(cls: type, steps: int) -> tuple[str | None, Any]:
    """Run the plant at its defaults in Manual for ``steps`` RK steps; (the failure or None,
    the simulation, whose last rows an animation is drawn with)."""
    import importlib

    from .engine import Diverged, EngineSettings, Simulation

    sim = None
    try:
        pid = importlib.import_module("vcl.controllers.pid").PID  # in Manual it only holds
        sim = Simulation(cls(), pid())
        if steps:
            # Longer chunks than a session's (one record per chunk): the same compiled step
            # and the same checks, and a chunk that fails is run again step by step to say
            # where, as in a session.
            n = _chunk_steps(sim)
            if n != sim.settings.period_steps:
                sim = Simulation(cls(), pid(), EngineSettings(period_steps=n, record_every=n))
            sim.advance(steps)
    except Diverged as exc:
        return f"{steps:,} RK steps at the defaults in Manual do not stay finite: {exc}", None
    except Exception as exc:  # noqa: BLE001 - the module's failure, in a sentence
        return f"running it at the defaults in Manual failed: {exc}", None
    return None, sim


def _numeric(plant: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray]:
    """``f`` and ``h`` of ``plant`` at its parameters as one numeric CasADi function of
    (x, u, d), and the defaults x0, u0, d = 0."""
    import casadi as ca

    x, u, d = (ca.SX.sym(n, len(g)) for n, g in
               (("x", plant.states), ("u", plant.inputs), ("d", plant.disturbances)))
    p = {k: ca.SX(v) for k, v in plant.params.items()}
    dx = plant.f(0.0, x, u, d, p)
    y = plant.h(0.0, x, u, d, p)
    dx = ca.vertcat(*dx) if isinstance(dx, list | tuple) else dx
    y = ca.vertcat(*y) if isinstance(y, list | tuple) else y
    fn = ca.Function("fh", [x, u, d], [dx, y])
    return (fn, np.asarray(plant.x0(), dtype=float), np.asarray(plant.u0(), dtype=float),
            np.zeros(len(plant.disturbances)))


def at_rest(cls: type) -> str | None:
    """A note when the plant is not at rest at its defaults (dx/dt != 0 at x0, u0, d = 0): not
    a fault (a pendulum may start released), but worth knowing before a student's step."""
    plant = cls()
    if plant.sample_time() > 0:
        return None
    fn, x0, u0, d0 = _numeric(plant)
    dx = np.asarray(fn(x0, u0, d0)[0], dtype=float).ravel()
    scale = max(1.0, float(np.max(np.abs(x0))) if x0.size else 1.0)
    worst = int(np.argmax(np.abs(dx))) if dx.size else 0
    if dx.size and abs(dx[worst]) > 1e-9 * scale:
        return (f"not at rest at its defaults: d{plant.states[worst].name}/dt = "
                f"{dx[worst]:.4g} at x0, u0 (a step response then starts on a drift)")
    return None


def check_linear_model(cls: type, rel: float = 1e-4) -> str | None:
    """Compare the plant's own `linear_model` (if it gives one) with central finite
    differences of ``f`` and ``h`` at the defaults, as frequency responses from [u; d] to y
    (a realisation may use other state coordinates); the failure, or None."""
    plant = cls()
    try:
        lm = plant.linear_model(plant.params)
    except Exception as exc:  # noqa: BLE001 - the module's failure, in a sentence
        return f"linear_model failed: {exc}"
    if lm is None or plant.sample_time() > 0:
        return None
    fn, x0, u0, d0 = _numeric(plant)
    nx, nu = x0.size, u0.size
    z0 = np.concatenate([x0, u0, d0])

    def fh(z: np.ndarray) -> np.ndarray:
        dx, y = fn(z[:nx], z[nx:nx + nu], z[nx + nu:])
        return np.concatenate([np.asarray(dx, dtype=float).ravel(),
                               np.asarray(y, dtype=float).ravel()])

    J = np.empty((nx + len(plant.outputs), z0.size))
    for i in range(z0.size):
        h = 1e-6 * max(1.0, abs(z0[i]))
        e = np.zeros(z0.size)
        e[i] = h
        J[:, i] = (fh(z0 + e) - fh(z0 - e)) / (2 * h)
    A, B, C, D = J[:nx, :nx], J[:nx, nx:], J[nx:, :nx], J[nx:, nx:]
    la, lb, lc, ld = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (lm.A, lm.B, lm.C, lm.D))
    if lb.shape[1] != B.shape[1] or lc.shape[0] != C.shape[0]:
        return (f"linear_model has {lb.shape[1]} inputs and {lc.shape[0]} outputs; the plant "
                f"has {B.shape[1]} inputs (MVs, then disturbances) and {C.shape[0]} outputs")
    def g(s: complex, a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray
          ) -> np.ndarray:
        return c @ np.linalg.solve(s * np.eye(a.shape[0]) - a, b) + d if a.size else d

    for w in (0.0, 0.1, 1.0, 10.0):
        try:
            mine, theirs = g(1j * w, A, B, C, D), g(1j * w, la, lb, lc, ld)
        except np.linalg.LinAlgError:
            continue  # a pole at this frequency (an integrator at 0): the others decide
        err = np.max(np.abs(mine - theirs)) / max(1.0, float(np.max(np.abs(mine))))
        if err > rel:
            return (f"linear_model does not match f and h linearised by finite differences at "
                    f"the defaults: their frequency responses differ by {err:.3g} (relative) at "
                    f"{w:g} rad/s")
    return None


def check_path(path: Path | str, run_steps: int = RUN_STEPS, render: bool = False,
               renderer: Any = None) -> tuple[list[str], list[Finding]]:
    """Check every module ``path`` holds; (the modules that passed, the findings).

    A module passes when it imports, registers at least one class and every class keeps the
    contract (and a plant stays finite over ``run_steps`` RK steps; 0 skips the run).
    ``render``: also draw each plant's animation in headless Chromium
    (`vcl.authoring_render`), with ``renderer`` when given (a running
    `~vcl.authoring_render.Renderer`, reused across checks), else one started here, while
    the modules are imported and run.
    """
    path = Path(path)
    files = module_files(path)
    if not files:
        return [], [Finding(str(path), 1, path.name, "no such file or folder, or no module "
                            "(*.py or a package) in it")]
    own = None
    if render and renderer is None and any(_may_animate(f) for f in files):
        from .authoring_render import Renderer

        own = renderer = Renderer()  # Chromium starts now, beside the checks below
    try:
        passed, findings, drawn = _check_files(files, run_steps)
        if render and drawn:
            from .authoring_render import render_findings

            failed, skipped = render_findings(drawn, renderer)
            findings += failed
            bad = {f.name for f in failed}
            passed = [p for p in passed if p.split(" (note: ")[0] not in bad]
            if skipped:
                animated = {_label(c) for c, _ in drawn if getattr(c, "animation", None)}
                passed = [_with_note(p, skipped) if p.split(" (note: ")[0] in animated else p
                          for p in passed]
    finally:
        if own is not None:
            own.close()
    return passed, findings


def _may_animate(file: Path) -> bool:
    """Whether a module may declare an animation (then Chromium is started early)."""
    texts = [file] if file.is_file() else list(file.rglob("*.py"))
    try:
        return any("animation" in t.read_text(errors="replace") for t in texts)
    except OSError:
        return True


def _with_note(passed: str, note: str) -> str:
    return (f"{passed[:-1]}; {note})" if " (note: " in passed else f"{passed} (note: {note})")


def _check_files(files: list[Path], run_steps: int
                 ) -> tuple[list[str], list[Finding], list[tuple[type, Any]]]:
    """(passed, findings, each plant that passed with its checked simulation)."""
    passed: list[str] = []
    findings: list[Finding] = []
    drawn: list[tuple[type, Any]] = []
    for file in files:
        classes, found = check_module(file)
        findings += found
        for cls in classes:
            note = ""
            if cls._vcl_kind == "plant":  # type: ignore[attr-defined]
                failed = check_linear_model(cls)
                sim = None
                if failed is None:
                    failed, sim = _run_plant(cls, run_steps)
                if failed:
                    where, line = _locate(cls, "linear_model" if failed.startswith(
                        "linear_model") else "f", None)
                    findings.append(Finding(where, line, _label(cls), failed))
                    continue
                rest = at_rest(cls)
                note = f" (note: {rest})" if rest else ""
                drawn.append((cls, sim))
            passed.append(_label(cls) + note)
    return passed, findings, drawn


def check_module(file: Path) -> tuple[list[type], list[Finding]]:
    """Import one module and check its classes: (the classes that keep the contract, the
    findings). What the server runs again when a ``--plugins`` module is saved."""
    reg = _Checking()
    problem = _load(reg, file)
    if problem is not None:
        return [], [problem]
    findings = []
    for cls, _origin, exc in reg.refused:
        message = str(exc) if _is_contract(exc) else f"the check failed: {exc!r}"
        where, line = _locate(cls, message, exc)
        findings.append(Finding(where, line, _label(cls), message))
    return [*reg.plants.values(), *reg.controllers.values()], findings


def watch(paths: list[Path], report: object, interval: float = 0.5,
          rounds: int | None = None, ready: object = None) -> None:
    """Call ``report()`` whenever a module file under ``paths`` changes (its size or time);
    ``ready()`` once the files as they are now are noted (a save after it is seen)."""

    def stamp() -> dict[Path, tuple[float, int]]:
        out = {}
        for p in paths:
            for f in [p] if p.is_file() else list(p.rglob("*.py")) if p.is_dir() else []:
                try:
                    st = f.stat()
                except OSError:
                    continue
                out[f] = (st.st_mtime, st.st_size)
        return out

    last = stamp()
    if ready is not None:
        ready()  # type: ignore[operator]
    n = 0
    while rounds is None or n < rounds:
        time.sleep(interval)
        now = stamp()
        if now != last:
            last = now
            report()  # type: ignore[operator]
            n += 1
