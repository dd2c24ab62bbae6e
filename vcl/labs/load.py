"""Read a lab file: TOML, then `LabFile`; every problem named by file, line and key.

tomllib gives no positions for keys, so `locate` finds the line of a key path by reading the
file's table headers and key lines (enough for what a lab file holds: tables, arrays of tables,
dotted keys and inline tables).
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

from .model import LabFile

__all__ = ["LabProblem", "LabError", "parse_lab", "locate", "key_of"]


@dataclass(frozen=True)
class LabProblem:
    """One thing wrong with a lab file."""

    file: str
    line: int | None
    key: str
    message: str

    def __str__(self) -> str:
        where = self.file + (f", line {self.line}" if self.line else "")
        return f"{where}, {self.key}: {self.message}" if self.key else f"{where}: {self.message}"


class LabError(ValueError):
    """A lab file that cannot be served; ``problems`` lists each one."""

    def __init__(self, problems: Sequence[LabProblem]) -> None:
        self.problems = list(problems)
        super().__init__("; ".join(str(p) for p in self.problems))


_HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^\s*((?:[A-Za-z0-9_-]+|\"[^\"]*\"|'[^']*')"
                  r"(?:\s*\.\s*(?:[A-Za-z0-9_-]+|\"[^\"]*\"|'[^']*'))*)\s*=")


def _parts(dotted: str) -> list[str]:
    out = []
    for m in re.finditer(r"\"([^\"]*)\"|'([^']*)'|([A-Za-z0-9_-]+)", dotted):
        out.append(next(g for g in m.groups() if g is not None))
    return out


def locate(text: str, loc: Sequence[str | int]) -> int | None:
    """The 1-based line where the key path ``loc`` (or its longest prefix) is written."""
    want = [str(p) for p in loc]
    best, best_len = None, 0
    table: list[str] = []
    arrays: dict[tuple[str, ...], int] = {}
    in_multiline = False
    for number, line in enumerate(text.splitlines(), start=1):
        if in_multiline:
            if line.count('"""') % 2 == 1 or line.count("'''") % 2 == 1:
                in_multiline = False
            continue
        head = _HEADER.match(line)
        if head and not _KEY.match(line):
            table = _parts(head.group(2))
            if head.group(1) == "[[":
                key = tuple(table)
                arrays[key] = arrays.get(key, -1) + 1
                table = [*table, str(arrays[key])]
            path = table
        else:
            key = _KEY.match(line)
            if not key:
                continue
            path = [*table, *_parts(key.group(1))]
            rest = line[key.end():]
            if rest.count('"""') % 2 == 1 or rest.count("'''") % 2 == 1:
                in_multiline = True
        n = 0
        while n < min(len(path), len(want)) and path[n] == want[n]:
            n += 1
        if n == len(path) and n > best_len:
            best, best_len = number, n
    return best


def key_of(loc: Sequence[str | int]) -> str:
    out = ""
    for p in loc:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def parse_lab(text: str, file: str | Path) -> LabFile:
    """Validate the text of a lab file; `LabError` names each problem by file, line and key."""
    name = str(file)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"\(at line (\d+), column \d+\)", str(exc))
        msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(exc))
        raise LabError([LabProblem(name, int(m.group(1)) if m else None, "",
                                   f"not valid TOML: {msg}")]) from None
    try:
        return LabFile.model_validate(data)
    except ValidationError as exc:
        problems = []
        for err in exc.errors():
            # Pydantic names the member of a tagged value ("function-before[...]"): drop it.
            loc = [p for p in err["loc"] if not (isinstance(p, str) and "[" in p)]
            msg = err["msg"].removeprefix("Value error, ")
            if err["type"] == "extra_forbidden":
                msg = "unknown key (misspelt?)"
            problems.append(LabProblem(name, locate(text, loc), key_of(loc), msg))
        raise LabError(problems) from None
