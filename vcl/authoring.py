"""Authoring that checks itself (issue 10): a plant or controller module checked by file, line
and name, as ``vcl check FILE.py`` prints it and ``vcl serve --plugins`` logs it.

`check_path` imports a module (a ``*.py`` file or a package folder) or every module of a
folder as the registry would, runs the contract checker (`vcl.checks`) on each class it
registers, and then, for a plant that keeps it, 10^5 RK steps at its defaults in Manual: every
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

from .registry import Registry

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
    import importlib.util

    digest = hashlib.sha1(str(path.parent.resolve()).encode()).hexdigest()[:8]
    modname = f"vcl_check_{digest}.{path.stem}"
    package = path.is_dir()
    try:
        spec = importlib.util.spec_from_file_location(
            modname, path / "__init__.py" if package else path,
            submodule_search_locations=[str(path)] if package else None)
        if spec is None or spec.loader is None:
            raise ImportError("not a Python module")
        module = importlib.util.module_from_spec(spec)
        sys.modules[modname] = module
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:
        for name in [n for n in sys.modules if n == modname or n.startswith(modname + ".")]:
            sys.modules.pop(name, None)
        what = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        if isinstance(exc, SyntaxError):
            what = f"a syntax error: {exc.msg}"
        return _import_finding(path, f"the module cannot be imported ({what})")
    if not reg.load_module(module, str(path)):
        return Finding(str(path), 1, path.name, "registers no plant or controller (decorate a "
                       "class with @register_plant or @register_controller)")
    return None


def _run_plant(cls: type, steps: int) -> str | None:
    """Run the plant at its defaults in Manual for ``steps`` RK steps; the failure, or None."""
    import importlib

    from .engine import Diverged, Simulation

    try:
        pid = importlib.import_module("vcl.controllers.pid").PID  # in Manual it only holds
        sim = Simulation(cls(), pid())
        sim.advance(steps)
    except Diverged as exc:
        return f"{steps:,} RK steps at the defaults in Manual do not stay finite: {exc}"
    except Exception as exc:  # noqa: BLE001 - the module's failure, in a sentence
        return f"running it at the defaults in Manual failed: {exc}"
    return None


def check_path(path: Path | str, run_steps: int = RUN_STEPS) -> tuple[list[str], list[Finding]]:
    """Check every module ``path`` holds; (the modules that passed, the findings).

    A module passes when it imports, registers at least one class and every class keeps the
    contract (and a plant stays finite over ``run_steps`` RK steps; 0 skips the run).
    """
    path = Path(path)
    files = module_files(path)
    if not files:
        return [], [Finding(str(path), 1, path.name, "no such file or folder, or no module "
                            "(*.py or a package) in it")]
    passed: list[str] = []
    findings: list[Finding] = []
    for file in files:
        classes, found = check_module(file)
        findings += found
        for cls in classes:
            if run_steps and cls._vcl_kind == "plant":  # type: ignore[attr-defined]
                failed = _run_plant(cls, run_steps)
                if failed:
                    where, line = _locate(cls, "f", None)
                    findings.append(Finding(where, line, _label(cls), failed))
                    continue
            passed.append(_label(cls))
    return passed, findings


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
          rounds: int | None = None) -> None:
    """Call ``report()`` whenever a module file under ``paths`` changes (its size or time)."""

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
    n = 0
    while rounds is None or n < rounds:
        time.sleep(interval)
        now = stamp()
        if now != last:
            last = now
            report()  # type: ignore[operator]
            n += 1
