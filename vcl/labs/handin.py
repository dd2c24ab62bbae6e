"""The export a student hands in: the run with its lab, draws, checks' verdicts and signature."""

from __future__ import annotations

from datetime import datetime
from functools import lru_cache
from pathlib import Path

from ..engine import Simulation
from ..export import to_ascii, to_csv
from ..recording import LabRef
from .checks import check_run
from .lab import Lab, export_lines
from .signing import load_secret, secret_path, sign

__all__ = ["handin", "server_secret"]


@lru_cache(maxsize=4)
def _secret(path: Path) -> bytes:
    return load_secret(path)


def server_secret() -> bytes:
    """The server's secret (made on first use, then read once per process)."""
    return _secret(secret_path())


def handin(sim: Simulation, fmt: str, now: datetime, lab: Lab, student: str | None,
           draws: dict[str, float], seed_from: str) -> str:
    """The signed export of a session's run (a snapshot: this runs in a worker thread).

    Its header names the lab, its file's hash, the student and the draws, then one line per
    check with its verdict on the run as exported, and the run file (which names the lab too);
    the last line is the HMAC signature.
    """
    lines = export_lines(lab, student, draws, seed_from)
    if lab.file.checks:
        for r in check_run(sim, lab.file.checks):
            lines.append(f"check: {r.label}: {r.status} ({r.text})")
    ref = LabRef(name=lab.name, title=lab.title, sha256=lab.sha256 or None, student=student,
                 draws=dict(draws))
    text = (to_csv if fmt == "csv" else to_ascii)(sim, now, lab=lines, run_lab=ref)
    return sign(text, server_secret())
