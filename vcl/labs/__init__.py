"""Labs: an instructor's TOML file naming what students start with and may change (issue 10).

* `model`: the file's keys as pydantic models (data only);
* `load`: TOML to `LabFile`, every problem named by file, line and key;
* `lab`: a lab resolved against the registry; `Rules`, the one definition the server enforces
  and the page shows; the free lab and the ``--lock`` lab;
* `store`: the labs of a folder, read again when a file changes;
* `example`: the commented lab ``vcl lab new`` writes.

docs/instructors.md is the instructor's guide.
"""

from .lab import (
    FREE,
    Lab,
    LabLocked,
    Limit,
    Rules,
    export_lines,
    free_lab,
    lab_from_locks,
    resolve,
)
from .load import LabError, LabProblem, locate, parse_lab
from .model import LabFile
from .store import LabEntry, LabStore, load_lab

__all__ = [
    "FREE", "Lab", "LabLocked", "Limit", "Rules", "export_lines", "free_lab", "lab_from_locks",
    "resolve",
    "LabError", "LabProblem", "locate", "parse_lab", "LabFile", "LabEntry", "LabStore",
    "load_lab",
]
