"""The application factory."""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI

from .. import __version__, native
from ..registry import Registry, default_registry
from ..sessions import SessionManager
from ..settings import Settings, get_settings
from . import api, pages, websocket
from .assets import Assets
from .catalog import build_catalog
from .limits import HeaderLimit
from .paths import asset_folder
from .plugin_watch import PluginWatcher
from .security import SecurityHeaders

__all__ = ["create_app"]

log = logging.getLogger("vcl.web")


def create_app(settings: Settings | None = None, registry: Registry | None = None) -> FastAPI:
    """The VCL web application.

    Parameters
    ----------
    settings
        Server settings; read from the environment (``VCL_*``) when omitted.
    registry
        The modules to offer; discovered (built-ins, entry points, ``settings.plugins``) when
        omitted.
    """
    settings = settings or get_settings()
    registry = registry or default_registry(settings.plugins)
    for problem in registry.problems:
        log.warning("module skipped: %s: %s", problem.origin, problem.message)
    manager = SessionManager(registry, settings)
    native.configure(settings.native_code, settings.cache_dir)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        manager.workers.start()  # the analysis process imports while the first page loads
        loop = asyncio.get_running_loop()
        if manager.keeper is not None:
            try:
                await manager.keeper.store.ping()
            except Exception as exc:  # noqa: BLE001 - say which setting, then run without it
                log.error("Redis at %s cannot be reached (%s): sessions are not checkpointed "
                          "until it can", settings.redis, exc)
            manager.keeper.start()
        # Not in the compile worker: its thread runs at a lower priority (NICE), and on a machine
        # whose cores are busy with other work (a test run's browsers and servers) a warm-up of
        # some CPU seconds at a tenth of a core kept the server from answering for minutes.
        # Nobody is served before start-up ends, so the normal-priority pool waits for nothing.
        began = time.perf_counter()
        try:
            await loop.run_in_executor(manager.workers.threads, manager.warm_defaults)
        except Exception as exc:  # noqa: BLE001 - a module that fails here fails in a session too
            log.warning("warming the default structure failed: %r", exc)
        log.info("default structure compiled in %.1f s", time.perf_counter() - began)
        watching = None
        if settings.plugins:
            # A module saved while the server runs: checked again, last good version kept.
            watching = loop.create_task(PluginWatcher(app, list(settings.plugins)).run(),
                                        name="vcl-plugin-watch")
        if manager.labs is not None:
            # Read the labs once now: a malformed file is in the log at start, not at first use.
            for entry in await loop.run_in_executor(manager.workers.threads,
                                                    manager.labs.entries):
                if entry.lab is not None:
                    log.info("lab %r served at /lab/%s/", entry.lab.title, entry.name)
        yield
        if watching is not None:
            watching.cancel()
        await manager.close()

    app = FastAPI(title="VCL", version=__version__, lifespan=lifespan,
                  docs_url="/api/docs", redoc_url=None, openapi_url="/api/openapi.json")
    app.state.settings = settings
    app.state.registry = registry
    app.state.manager = manager
    app.state.catalog = build_catalog(registry, settings)
    app.include_router(pages.router)
    app.include_router(api.router)
    app.include_router(websocket.router)
    # check_dir=False: a checkout without the page yet still serves the API and the websocket.
    app.mount("/static", Assets(directory=asset_folder("static"), check_dir=False),
              name="static")
    app.add_middleware(SecurityHeaders)
    app.add_middleware(HeaderLimit, max_bytes=settings.max_header_bytes)
    return app
