"""The ``--plugins`` folders watched while the server runs (issue 10), as lab files are.

Once a second the watcher compares each module's files (a ``*.py``, or every ``*.py`` of a
package folder) with what it saw. A changed or new module is imported and checked in a worker
thread (`vcl.authoring`: the contract checks, problems by file, line and name); back on the
event loop the classes that pass replace their earlier versions in the registry, so sessions
started afterwards get them, and the catalog is rebuilt (in a thread). A class that fails keeps
its last good version in service and its problem is listed in the catalog and logged until a
later save fixes it. Sessions already running keep the classes they were made with.
"""

from __future__ import annotations

import asyncio
import logging
from pathlib import Path
from typing import Any

from ..authoring import Finding, check_module, module_files
from ..registry import LoadProblem, Registry

__all__ = ["PluginWatcher", "WATCH_INTERVAL"]

log = logging.getLogger("vcl.web")

#: Seconds between two looks at the folders.
WATCH_INTERVAL = 1.0


def _stamp(module: Path) -> tuple:
    files = [module] if module.is_file() else sorted(module.rglob("*.py"))
    out = []
    for f in files:
        try:
            st = f.stat()
        except OSError:
            continue
        out.append((str(f), st.st_mtime_ns, st.st_size))
    return tuple(out)


class PluginWatcher:
    """Watches ``folders`` and keeps ``app.state.registry`` and ``app.state.catalog`` current."""

    def __init__(self, app: Any, folders: list[Path], interval: float = WATCH_INTERVAL) -> None:
        self.app = app
        self.folders = [Path(f) for f in folders]
        self.interval = interval
        self.seen = self._look()

    def _look(self) -> dict[Path, tuple]:
        return {m: _stamp(m) for folder in self.folders for m in module_files(folder)}

    async def run(self) -> None:
        loop = asyncio.get_running_loop()
        threads = self.app.state.manager.workers.threads
        while True:
            await asyncio.sleep(self.interval)
            now = await loop.run_in_executor(threads, self._look)
            changed = [m for m, s in now.items() if self.seen.get(m) != s]
            self.seen = now
            for module in changed:
                try:
                    found = await loop.run_in_executor(threads, check_module, module)
                except Exception:  # a bug here must not stop the watching
                    log.exception("checking %s again failed", module)
                    continue
                self._adopt(module, *found)
            if changed:
                from .catalog import build_catalog

                registry, settings = self.app.state.registry, self.app.state.settings
                self.app.state.catalog = await loop.run_in_executor(
                    threads, build_catalog, registry, settings)

    def _adopt(self, module: Path, classes: list[type], findings: list[Finding]) -> None:
        """Put the classes that passed in service; keep the last good version of the rest."""
        registry: Registry = self.app.state.registry
        origin = str(module)
        problems = [p for p in registry.problems if p.origin != origin]
        for cls in classes:
            kind = cls._vcl_kind  # type: ignore[attr-defined]
            table: dict = registry.plants if kind == "plant" else registry.controllers
            first = registry.origins.get((kind, cls.name))
            if first is not None and first != origin:
                problems.append(LoadProblem(origin, f"{kind} {cls.name!r} is already "
                                            f"registered from {first}; this one is skipped"))
                continue
            table[cls.name] = cls
            registry.origins[(kind, cls.name)] = origin
            log.info("%s %r reloaded from %s: sessions started now get this version", kind,
                     cls.name, module)
        for f in findings:
            problems.append(LoadProblem(origin, f"{f}; the last good version stays in service"
                                        if self._had(module) else str(f)))
            log.warning("module %s: %s", module, f)
        registry.problems = problems

    def _had(self, module: Path) -> bool:
        registry: Registry = self.app.state.registry
        return str(module) in registry.origins.values()
