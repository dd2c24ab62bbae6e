"""JSON API: the catalog of modules and the export of a session's run."""

from __future__ import annotations

import asyncio
from datetime import UTC, datetime
from typing import Any, Literal

from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.responses import Response

from ..engine import ConfigError
from ..export import export_filename
from ..labs.handin import handin
from ..labs.replay import NotThisLab
from ..recording import LabRef, RunFileError, load_run, run_file
from ..registry import UnknownModule
from ..sessions import snapshot
from .deps import CatalogDep, ManagerDep

__all__ = ["router"]

router = APIRouter(prefix="/api", tags=["api"])


@router.get("/catalog")
def catalog(catalog: CatalogDep) -> dict[str, Any]:
    """Registered plants and controllers (their declarations and docs) and load problems."""
    return catalog


@router.get("/health")
def health(manager: ManagerDep) -> dict[str, Any]:
    """Whether this worker serves (HAProxy's health check), its number of sessions, and the
    periods its sessions advanced at real time together (batched) and alone."""
    return {"status": "ok", "sessions": len(manager.sessions),
            "periods": dict(manager.batcher.counts)}


#: The largest run file the page may upload for replay (one of the most changes a run file
#: keeps, `vcl.engine.MAX_CHANGES`, is about 0.5 MB; an export carries its samples too).
MAX_RUN_BYTES = 8 * 1024 * 1024


@router.get("/sessions/{sid}/export")
async def export(
    sid: str,
    manager: ManagerDep,
    format: Literal["csv", "ascii", "run"] = Query(
        "csv", description="csv, ascii (text columns) or run (the run file, JSON)"),
) -> Response:
    """The session's run as an attachment: CSV, fixed-width text columns, or its run file."""
    session = manager.get(sid)
    if session is None:
        raise HTTPException(404, "no such session (it may have expired)")
    if session.played is not None:
        # A lab's hand-in carries the student's name and the server's signature: never on a
        # run file played back (it may be another student's run).
        raise HTTPException(409, f"this page plays back the run file {session.played.name}, "
                            "which is not your run to export: its own export is the original's;"
                            " press Clear Chart to go back to your own run")
    now = datetime.now(UTC)
    # Copy on the event loop (between two periods), format in a thread: a long run takes a
    # moment to write and must not hold up the other sessions.
    snap = snapshot(session.sim)
    if format == "run":
        lab = session.lab
        ref = LabRef(name=lab.name, title=lab.title, sha256=lab.sha256 or None,
                     student=session.student, draws=dict(session.draws))
        text = await asyncio.to_thread(lambda: run_file(snap, ref).model_dump_json(indent=1))
        name = export_filename(snap, "csv", now).removesuffix(".csv") + ".run.json"
        return Response(text, media_type="application/json",
                        headers={"Content-Disposition": f'attachment; filename="{name}"'})
    # The lab's lines, the checks' verdicts and the server's signature (`vcl verify` reads it).
    text = await asyncio.to_thread(handin, snap, format, now, session.lab, session.student,
                                   dict(session.draws), session.seed_from)
    name = export_filename(snap, format, now)
    media = "text/csv" if format == "csv" else "text/plain"
    return Response(text, media_type=f"{media}; charset=utf-8",
                    headers={"Content-Disposition": f'attachment; filename="{name}"'})


@router.post("/sessions/{sid}/replay")
async def replay(sid: str, request: Request, manager: ManagerDep,
                 name: str = Query("run file", max_length=200)) -> dict[str, Any]:
    """Play a run file (or an export, which carries one) back in the session, from its start.

    In a lab only a run of that lab which its locks allow, read-only (403 otherwise: see
    `vcl.labs.replay`). Errors are 4xx with the reason in plain words.
    """
    session = manager.get(sid)
    if session is None:
        raise HTTPException(404, "no such session (it may have expired)")
    body = b""
    async for chunk in request.stream():
        body += chunk
        if len(body) > MAX_RUN_BYTES:
            raise HTTPException(413, f"the run file is over {MAX_RUN_BYTES // 2**20} MB")
    try:
        text = body.decode("utf-8")
        run = await asyncio.to_thread(load_run, text, name)
        await session.start_replay(run, name)
    except NotThisLab as exc:
        raise HTTPException(403, f"{name}: {exc}") from None
    except UnicodeDecodeError:
        raise HTTPException(422, f"{name} is not a text file (UTF-8)") from None
    except RunFileError as exc:
        raise HTTPException(422, str(exc)) from None
    except UnknownModule as exc:
        raise HTTPException(422, f"{name}: {exc.message}") from None
    except ConfigError as exc:
        raise HTTPException(422, f"{name}: {exc}") from None
    return {"events": len(run.events), "t_end": run.end_t}
