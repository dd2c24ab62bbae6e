"""Discovery of plant and controller modules (after Gymnasium's registry and xarray's plugins).

Three sources, all on one path so the built-ins are found exactly as a third party's would be:

1. the built-in folders ``plants/`` and ``controllers/``;
2. installed packages, through the entry-point groups ``vcl.plants`` and ``vcl.controllers``
   (an entry point names a module, or a ``module:Class``);
3. an instructor's own folders, ``vcl serve --plugins DIR``.

A module that fails to import, or whose class breaks the contract (`vcl.checks`), becomes a
`LoadProblem`: logged, listed by ``vcl list``, and skipped. The server always starts.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib
import importlib.util
import logging
import sys
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from types import ModuleType
from typing import Literal, TypeVar

from .controller import Controller
from .plant import Plant

__all__ = [
    "Registry",
    "LoadProblem",
    "UnknownModule",
    "register_plant",
    "register_controller",
    "builtin_folders",
    "default_registry",
    "read_asset",
    "register_file_loader",
    "FILE_LOADERS",
]

log = logging.getLogger("vcl.registry")
Kind = Literal["plant", "controller"]
GROUPS: dict[Kind, str] = {"plant": "vcl.plants", "controller": "vcl.controllers"}

P = TypeVar("P", bound=type[Plant])
C = TypeVar("C", bound=type[Controller])


def register_plant(cls: P) -> P:
    """Mark a `Plant` subclass for registration when its module is loaded."""
    if not (isinstance(cls, type) and issubclass(cls, Plant)):
        raise TypeError("@register_plant decorates a subclass of vcl.Plant")
    cls._vcl_kind = "plant"  # type: ignore[attr-defined]
    return cls


def register_controller(cls: C) -> C:
    """Mark a `Controller` subclass for registration when its module is loaded."""
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise TypeError("@register_controller decorates a subclass of vcl.Controller")
    cls._vcl_kind = "controller"  # type: ignore[attr-defined]
    return cls


#: Loaders of plants given as data in an instructor's folder, by the glob of their files: a
#: module registers one when it is imported (the linear plant's ``*.toml`` matrices), and every
#: ``--plugins`` folder is then read for those files too (`register_file_loader`).
FILE_LOADERS: dict[str, Callable[[Registry, Path], None]] = {}


def register_file_loader(pattern: str, loader: Callable[[Registry, Path], None]) -> None:
    """Have ``loader(registry, folder)`` read the files matching ``pattern`` (``"*.toml"``) of
    every plugin folder; it registers what it finds with `Registry.add` and records a
    malformed file in `Registry.problems`, never raising."""
    FILE_LOADERS[pattern] = loader


def import_path(path: Path, modname: str) -> ModuleType:
    """Import the ``*.py`` file or package folder ``path`` afresh as ``modname``.

    Whatever it raises (``SystemExit`` too: a plugin's ``sys.exit()`` must not stop a server)
    is raised again after ``modname`` and its submodules are taken out of ``sys.modules``.
    """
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
    except (Exception, SystemExit):
        for name in [n for n in sys.modules if n == modname or n.startswith(modname + ".")]:
            sys.modules.pop(name, None)
        raise
    return module


def read_asset(module_file: str, suffix: str) -> str | None:
    """Text of the file beside a module with another suffix (``dc_motor.js``), or None."""
    path = Path(module_file).with_suffix(suffix)
    return path.read_text(encoding="utf-8") if path.exists() else None


class UnknownModule(KeyError):
    """No registered module of that kind has that name."""

    def __init__(self, kind: str, name: str, known: Iterable[str]) -> None:
        known = sorted(known)
        close = difflib.get_close_matches(name, known, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        self.message = f"unknown {kind} {name!r} (known: {', '.join(known) or 'none'}){hint}"
        super().__init__(self.message)

    def __str__(self) -> str:
        return self.message


@dataclass(frozen=True)
class LoadProblem:
    """A module that was skipped, and why."""

    origin: str
    message: str


@dataclass
class Registry:
    """The plants and controllers known to one server (or one test)."""

    plants: dict[str, type[Plant]] = field(default_factory=dict)
    controllers: dict[str, type[Controller]] = field(default_factory=dict)
    origins: dict[tuple[str, str], str] = field(default_factory=dict)
    problems: list[LoadProblem] = field(default_factory=list)

    # -- lookup ----------------------------------------------------------------------------
    def plant(self, name: str) -> type[Plant]:
        try:
            return self.plants[name]
        except KeyError:
            raise UnknownModule("plant", name, self.plants) from None

    def controller(self, name: str) -> type[Controller]:
        try:
            return self.controllers[name]
        except KeyError:
            raise UnknownModule("controller", name, self.controllers) from None

    # -- loading ---------------------------------------------------------------------------
    def add(self, cls: type, origin: str) -> None:
        """Register one class after checking its contract; problems are recorded, not raised."""
        from .checks import ContractError, check_controller, check_plant

        kind: Kind = cls._vcl_kind  # type: ignore[attr-defined]
        table: dict = self.plants if kind == "plant" else self.controllers
        try:
            (check_plant if kind == "plant" else check_controller)(cls)
        except ContractError as exc:
            self._problem(origin, f"{kind} {getattr(cls, 'name', cls.__name__)!r}: {exc}")
            return
        except Exception as exc:  # a broken module must never take the server down
            self._problem(origin, f"{kind} {cls.__name__}: check failed: {exc!r}")
            return
        if cls.name in table and table[cls.name] is not cls:
            first = self.origins[(kind, cls.name)]
            self._problem(origin, f"{kind} {cls.name!r} is already registered from {first}; "
                          "this one is skipped")
            return
        table[cls.name] = cls
        self.origins[(kind, cls.name)] = origin

    def load_module(self, module: ModuleType, origin: str) -> int:
        found = [
            obj
            for obj in vars(module).values()
            if isinstance(obj, type)
            and getattr(obj, "_vcl_kind", None)
            and obj.__module__ == module.__name__
        ]
        for cls in found:
            self.add(cls, origin)
        return len(found)

    def load_file(self, path: Path, modname: str | None = None) -> None:
        """Import one module, a ``*.py`` file or a package folder, and register its classes.

        ``modname`` is a built-in's importable name (imported once per process); an
        instructor's module gets a name of its own (``vcl_modules_<hash>.<stem>``), so two
        folders may hold modules of the same name, and is imported afresh on each discovery.
        """
        origin = str(path)
        builtin = modname is not None
        if modname is None:
            digest = hashlib.sha1(str(path.parent.resolve()).encode()).hexdigest()[:8]
            modname = f"vcl_modules_{digest}.{path.stem}"
        try:
            # A built-in is importable (vcl.controllers.pi2), once per process.
            module = importlib.import_module(modname) if builtin else import_path(path, modname)
        except (Exception, SystemExit):  # a plugin's sys.exit() must not stop the server either
            last = traceback.format_exc().strip().splitlines()[-1]
            self._problem(origin, f"failed to import: {last}")
            return
        if not self.load_module(module, origin):
            log.debug("%s registers nothing", origin)

    def load_folder(self, folder: Path | str, package: str | None = None) -> None:
        """Load every module in ``folder``: each ``*.py`` and each package folder (one with an
        ``__init__.py``); names starting with ``_`` are helpers, skipped.

        ``package`` is the importable package the folder is (``vcl.controllers`` for the
        built-ins), so a built-in has one name whether the registry or a test imports it.
        """
        folder = Path(folder)
        if not folder.is_dir():
            self._problem(str(folder), "plugin folder not found")
            return
        modules = [p for p in folder.glob("*.py")]
        modules += [p for p in folder.iterdir() if (p / "__init__.py").is_file()]
        for path in sorted(modules, key=lambda p: p.stem):
            if not path.name.startswith("_"):
                self.load_file(path, f"{package}.{path.stem}" if package else None)
        if package is None:  # an instructor's folder: plants given as data files too
            for pattern, loader in FILE_LOADERS.items():
                if any(folder.glob(pattern)):
                    try:
                        loader(self, folder)
                    except Exception as exc:  # a loader's bug must not stop the server
                        self._problem(str(folder), f"reading {pattern} failed: {exc!r}")

    def load_entry_points(self) -> None:
        for kind, group in GROUPS.items():
            for ep in entry_points(group=group):
                origin = f"entry point {ep.name} = {ep.value}"
                try:
                    obj = ep.load()
                except Exception as exc:
                    self._problem(origin, f"failed to import: {exc!r}")
                    continue
                if isinstance(obj, ModuleType):
                    self.load_module(obj, origin)
                elif getattr(obj, "_vcl_kind", None) == kind:
                    self.add(obj, origin)
                else:
                    self._problem(origin, f"does not name a registered {kind} or a module")

    def _problem(self, origin: str, message: str) -> None:
        log.warning("skipped %s: %s", origin, message)
        self.problems.append(LoadProblem(origin, message))

    @classmethod
    def discover(cls, plugins: Iterable[Path | str] = (), entry_points: bool = True) -> Registry:
        """Built-ins, then entry points, then the given plugin folders."""
        reg = cls()
        for folder in builtin_folders():
            reg.load_folder(folder, f"vcl.{folder.name}")
        if entry_points:
            reg.load_entry_points()
        for folder in plugins:
            reg.load_folder(folder)
        return reg


def builtin_folders() -> list[Path]:
    """``plants/`` and ``controllers/`` beside ``vcl/`` in a checkout, inside it when installed."""
    here = Path(__file__).resolve().parent
    out = []
    for name in ("plants", "controllers"):
        repo = here.parent / name
        out.append(repo if repo.is_dir() and (here.parent / "pyproject.toml").exists()
                   else here / name)
    return out


_DEFAULT: dict[tuple[str, ...], Registry] = {}


def default_registry(plugins: Iterable[Path | str] = ()) -> Registry:
    """The process-wide registry for these plugin folders, discovered once."""
    key = tuple(str(Path(p).resolve()) for p in plugins)
    if key not in _DEFAULT:
        _DEFAULT[key] = Registry.discover(plugins)
    return _DEFAULT[key]
