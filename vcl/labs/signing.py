"""Signed exports (issue 10): the server signs each export with an HMAC of its secret, and
``vcl verify EXPORT`` tells an instructor whether a handed-in file came unmodified from it.

The secret is 32 random bytes made on the first start and kept in the user's configuration
folder (``$XDG_CONFIG_HOME/vcl/secret``, else ``~/.config/vcl/secret``; ``VCL_SECRET_FILE``
elsewhere), readable by its owner only, never in the repository. The signature is the last line
of the export and covers every byte before it: a changed sample, header line or lab hash breaks
it.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import re
import secrets
from dataclasses import dataclass
from pathlib import Path

__all__ = ["secret_path", "load_secret", "sign", "verify", "Verdict", "SIGNATURE_PREFIX"]

SIGNATURE_PREFIX = "# signature: hmac-sha256 "
_SIG = re.compile(r"\n# signature: hmac-sha256 ([0-9a-f]{64})\n?\Z")


def secret_path() -> Path:
    """Where the server's secret lives (``VCL_SECRET_FILE`` overrides it)."""
    override = os.environ.get("VCL_SECRET_FILE")
    if override:
        return Path(override)
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "vcl" / "secret"


def load_secret(path: Path | None = None, create: bool = True) -> bytes:
    """The secret, made (owner-only) when it does not exist yet and ``create`` is true."""
    path = path or secret_path()
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        if not create:
            raise
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(secrets.token_hex(32).encode())
        data = path.read_bytes()
    return data.strip()


def _mac(body: str, secret: bytes) -> str:
    return hmac.new(secret, body.encode("utf-8"), hashlib.sha256).hexdigest()


def sign(text: str, secret: bytes) -> str:
    """``text`` with its signature line appended."""
    body = text if text.endswith("\n") else text + "\n"
    return f"{body}{SIGNATURE_PREFIX}{_mac(body, secret)}\n"


@dataclass(frozen=True)
class Verdict:
    """What `verify` found: ``ok``, and the lab lines of the export."""

    ok: bool
    reason: str
    lab: str | None = None
    lab_sha256: str | None = None
    student: str | None = None


def _header(body: str, key: str) -> str | None:
    m = re.search(rf"^# {re.escape(key)}: (.*)$", body, re.M)
    return m.group(1) if m else None


def verify(text: str, secret: bytes) -> Verdict:
    """Whether ``text`` is an export signed with ``secret`` and unmodified since."""
    m = _SIG.search(text)
    if m is None:
        return Verdict(False, "the file has no signature line (it was not exported by a VCL "
                       "server, or its last line was removed)")
    body = text[:m.start() + 1]
    lab, sha, student = (_header(body, k) for k in ("lab", "lab file sha256", "student"))
    if not hmac.compare_digest(m.group(1), _mac(body, secret)):
        return Verdict(False, "the signature does not match: the file was changed after its "
                       "export, or it comes from another server", lab, sha, student)
    return Verdict(True, "unmodified since its export by this server", lab, sha, student)
