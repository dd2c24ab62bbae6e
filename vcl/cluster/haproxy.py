"""The HAProxy configuration of a class's lab, and HAProxy itself.

VCL does not balance connections itself: HAProxy (an engine a university's IT already runs)
routes each browser to one worker by a cookie, checks the workers' health, and sends the
students of a dead worker to another, where their sessions come back from Redis.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path

from jinja2 import Environment, FileSystemLoader, StrictUndefined

__all__ = ["render_config", "find_haproxy", "start_haproxy", "templates_folder"]


def templates_folder() -> Path:
    """``templates/`` beside ``vcl/`` in a checkout, ``vcl/templates`` when installed."""
    here = Path(__file__).resolve().parent.parent
    repo = here.parent / "templates"
    return repo if (here.parent / "pyproject.toml").exists() and repo.is_dir() \
        else here / "templates"


def render_config(bind: str, servers: Sequence[str], maxconn: int = 4096,
                  foreground: bool = True) -> str:
    """``haproxy.cfg`` for a frontend on ``bind`` (``HOST:PORT``) and the workers at
    ``servers`` (``HOST:PORT`` each, named w1, w2... in the cookie)."""
    if not servers:
        raise ValueError("at least one server (HOST:PORT) is needed")
    for address in (bind, *servers):
        host, sep, port = address.rpartition(":")
        if not sep or not port.isdigit():
            raise ValueError(f"{address!r}: expected HOST:PORT")
    env = Environment(loader=FileSystemLoader(templates_folder()), undefined=StrictUndefined,
                      keep_trailing_newline=True)
    return env.get_template("haproxy.cfg").render(
        bind=bind, servers=[(f"w{i}", s) for i, s in enumerate(servers, 1)], maxconn=maxconn,
        foreground=foreground)


def find_haproxy() -> str | None:
    """The haproxy binary (Debian puts it in /usr/sbin), or None."""
    found = shutil.which("haproxy")
    if found is None and Path("/usr/sbin/haproxy").exists():
        found = "/usr/sbin/haproxy"
    return found


def start_haproxy(config: str, folder: Path) -> subprocess.Popen:
    """Check ``config`` and run HAProxy on it in the foreground (a child of this process).

    Raises RuntimeError with HAProxy's own words when the configuration is refused.
    """
    binary = find_haproxy()
    if binary is None:
        raise RuntimeError("haproxy is not installed (Debian: apt-get install haproxy)")
    path = folder / "haproxy.cfg"
    path.write_text(config, encoding="utf-8")
    check = subprocess.run([binary, "-c", "-q", "-f", str(path)], capture_output=True,
                           text=True)
    if check.returncode != 0:
        raise RuntimeError(f"haproxy refused the configuration: {check.stderr.strip()}")
    return subprocess.Popen([binary, "-db", "-f", str(path)], stdout=subprocess.DEVNULL)
