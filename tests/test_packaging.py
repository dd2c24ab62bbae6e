"""A plain ``pip install .`` must ship every subpackage and every asset the lab serves.

The package list in pyproject.toml is explicit (plants/, controllers/, static/, templates/ are
mapped into the vcl package), so a new subpackage or asset type must be added there; this test
says which one was forgotten. The real install was checked by hand in a fresh venv (README).
"""

from __future__ import annotations

import fnmatch
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]


def test_every_subpackage_of_vcl_is_packaged():
    listed = set(CONFIG["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts)
             for p in (ROOT / "vcl").rglob("__init__.py") if "__pycache__" not in p.parts}
    assert found <= listed, f"add to [tool.setuptools] packages: {sorted(found - listed)}"


def test_every_asset_beside_the_modules_is_package_data():
    dirs = {pkg: ROOT / d for pkg, d in CONFIG["package-dir"].items() if pkg != "vcl"}
    missing = []
    for pkg, folder in dirs.items():
        patterns = CONFIG["package-data"].get(pkg, [])
        for f in folder.rglob("*"):
            if not f.is_file() or "__pycache__" in f.parts or f.suffix == ".pyc":
                continue
            rel = f.relative_to(folder).as_posix()
            # setuptools' "**/" also matches no folder at all (pid.py as pi2/itae.py).
            if not any(fnmatch.fnmatch(rel, pat) or fnmatch.fnmatch(rel, pat.removeprefix("**/"))
                       for pat in patterns):
                missing.append(f"{pkg}: {rel}")
    assert not missing, f"not shipped by a plain install: {missing}"
