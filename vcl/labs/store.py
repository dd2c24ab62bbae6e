"""The labs of a folder (``vcl serve --labs DIR``), read again when a file changes.

A lookup stats the file (cheap) and reloads it when its size or time changed, so an edit applies
to the sessions started after it, without a restart; sessions already running keep the lab they
started with. A file that fails keeps its last good version in service (a typo in the middle of
a class must not lock students out) and its problems are listed on the start page and logged.
"""

from __future__ import annotations

import hashlib
import logging
import re
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..registry import Registry
from .lab import Lab, resolve
from .load import LabError, LabProblem, parse_lab

__all__ = ["LabStore", "LabEntry", "load_lab"]

log = logging.getLogger("vcl.labs")

_NAME = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")


def _render(text: str) -> str:
    if not text:
        return ""
    try:
        from ..docs_render import render_markdown
    except ImportError:  # the page then shows the experiment as plain text
        import html

        return f"<pre>{html.escape(text)}</pre>"
    return render_markdown(text)


def load_lab(path: Path, registry: Registry, name: str | None = None) -> Lab:
    """Read, validate and resolve one lab file; `LabError` names every problem."""
    try:
        raw = path.read_bytes()
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise LabError([LabProblem(str(path), None, "", f"cannot be read: {exc}")]) from None
    f = parse_lab(text, path)
    return resolve(name or path.stem, f, registry, text=text, source=str(path),
                   sha256=hashlib.sha256(raw).hexdigest(), html=_render(f.experiment))


@dataclass
class LabEntry:
    """One file of the folder: its lab in service (None: never loaded) and its problems."""

    name: str
    path: Path
    stamp: tuple[int, int] = (-1, -1)
    lab: Lab | None = None
    problems: list[LabProblem] = field(default_factory=list)


class LabStore:
    """Every ``*.toml`` of a folder, each served at ``/lab/<stem>/``.

    Parameters
    ----------
    folder
        The labs' folder.
    registry
        The modules the labs are checked against.
    """

    def __init__(self, folder: Path, registry: Registry,
                 loader: Callable[[Path, Registry, str], Lab] = load_lab) -> None:
        self.folder = Path(folder)
        self.registry = registry
        self._load = loader
        self._entries: dict[str, LabEntry] = {}
        self._lock = threading.Lock()  # lookups come from worker threads

    def _scan(self) -> None:
        files = {p.stem: p for p in sorted(self.folder.glob("*.toml")) if _NAME.match(p.stem)}
        for name in list(self._entries):
            if name not in files:
                del self._entries[name]
        for name, path in files.items():
            entry = self._entries.setdefault(name, LabEntry(name, path))
            self._refresh(entry)

    def _refresh(self, entry: LabEntry) -> None:
        try:
            st = entry.path.stat()
        except OSError:
            return
        stamp = (st.st_mtime_ns, st.st_size)
        if stamp == entry.stamp:
            return
        entry.stamp = stamp
        try:
            entry.lab = self._load(entry.path, self.registry, entry.name)
            entry.problems = []
            log.info("lab %s loaded from %s", entry.name, entry.path)
        except LabError as exc:
            entry.problems = exc.problems
            kept = " (its last good version stays in service)" if entry.lab else ""
            for p in exc.problems:
                log.warning("lab %s%s: %s", entry.name, kept, p)

    def entries(self) -> list[LabEntry]:
        """Every lab file, read again where it changed (the start page)."""
        with self._lock:
            self._scan()
            return list(self._entries.values())

    def get(self, name: str) -> Lab | None:
        """The lab ``name`` as its file says now (its last good version), or None."""
        with self._lock:
            entry = self._entries.get(name)
            if entry is None:
                self._scan()
                entry = self._entries.get(name)
            elif entry.path.exists():
                self._refresh(entry)
            else:
                self._scan()
                entry = self._entries.get(name)
            return entry.lab if entry is not None else None
