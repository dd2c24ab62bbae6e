"""JSON API: the catalog of modules and the export of a session's run."""

from __future__ import annotations

import asyncio
from datetime import UTC, datetime
from typing import Any, Literal

from fastapi import APIRouter, HTTPException, Query
from fastapi.responses import Response

from ..export import export_filename
from ..labs.handin import handin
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
    """Whether this worker serves (HAProxy's health check), and its number of sessions."""
    return {"status": "ok", "sessions": len(manager.sessions)}


@router.get("/sessions/{sid}/export")
async def export(
    sid: str,
    manager: ManagerDep,
    format: Literal["csv", "ascii"] = Query("csv", description="csv or ascii (text columns)"),
) -> Response:
    """The session's run as an attachment: CSV, or fixed-width text columns."""
    session = manager.get(sid)
    if session is None:
        raise HTTPException(404, "no such session (it may have expired)")
    now = datetime.now(UTC)
    # Copy on the event loop (between two periods), format in a thread: a long run takes a
    # moment to write and must not hold up the other sessions.
    snap = snapshot(session.sim)
    # The lab's lines, the checks' verdicts and the server's signature (`vcl verify` reads it).
    text = await asyncio.to_thread(handin, snap, format, now, session.lab, session.student,
                                   dict(session.draws), session.seed_from)
    name = export_filename(snap, format, now)
    media = "text/csv" if format == "csv" else "text/plain"
    return Response(text, media_type=f"{media}; charset=utf-8",
                    headers={"Content-Disposition": f'attachment; filename="{name}"'})
