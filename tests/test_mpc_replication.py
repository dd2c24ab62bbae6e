"""docs/replications/mpc claims only what a fresh classification shows (`vcl replicate mpc`)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from vcl.controllers.mpc.core import Variant
from vcl.controllers.mpc.replicate import CASES, Loop, _run_law, classify, expected

REPORT = Path(__file__).resolve().parent.parent / "docs" / "replications" / "mpc"


@pytest.fixture(scope="module")
def verdicts():
    return json.loads((REPORT / "verdicts.json").read_text())


@pytest.mark.slow
@pytest.mark.parametrize("row", [1, 13, 14, 19, 23, 25, 26, 34, 39, 46])
@pytest.mark.parametrize("plant", ["cstr", "plant_c"])
def test_committed_verdicts_match_a_simulation_of_the_law(verdicts, row, plant):
    """The committed rows against a classification that steps the law sample by sample (not
    the loop matrices the report was written with)."""
    case = CASES[plant]()
    for model in ("exact", "mismatch"):
        got = classify(case, Variant.of_row(row), model == "mismatch", fast=False)
        saved = next(v for v in verdicts
                     if v["row"] == row and v["plant"] == plant and v["model"] == model)
        assert (got.tracking, got.disturbances) == (saved["tracking"], saved["disturbances"])
        assert (saved["table_tracking"], saved["table_disturbances"]) == \
            expected(Variant.of_row(row))


def test_loop_matrices_equal_the_law_sample_by_sample():
    case = CASES["plant_c"]()
    law = case.law(Variant.of_row(29))
    Bp = 1.2 * case.B
    r = lambda k: np.array([1.0, -0.5]) * (k >= 20) + 0.01 * max(k - 300, 0)  # noqa: E731
    fast = Loop(case, law, Bp).run(r, d=1.0, p=1.0)
    slow = _run_law(case, law, Bp, r, d=1.0, p=1.0)
    assert np.max(np.abs(fast - slow)) < 1e-9


def test_report_counts_and_differences(verdicts):
    text = (REPORT / "README.md").read_text()
    for plant in ("cstr", "plant_c"):
        for model in ("exact", "mismatch"):
            n = sum(v["agrees"] for v in verdicts if v["plant"] == plant and v["model"] == model)
            assert f"{plant} {model} {n}/48" in text
    table = [line for line in text.splitlines() if re.match(r"^\| \d+ \|", line)]
    assert len(table) == 48
    bold = sum(line.count("**") // 2 for line in table)
    assert bold == sum(not v["agrees"] for v in verdicts)
    explained = text.split("## The differences, explained")[1]
    for v in verdicts:
        if not v["agrees"]:
            assert f"{v['row']} ({v['plant']}, {v['model']}:" in explained


TINY = """title = "One lag"
Ts = 1.0
A = [[0.8]]
B = [[0.5]]
C = [[1.0]]
"""


def test_cli_json_on_a_plant_file(tmp_path):
    path = tmp_path / "lag.toml"
    path.write_text(TINY)
    res = subprocess.run([sys.executable, "-m", "vcl.cli", "replicate", "mpc", "--plant",
                          str(path), "--json", "--no-progress", "--workers", "1", "--out",
                          str(tmp_path / "out")], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    rows = [json.loads(line) for line in res.stdout.splitlines()]
    assert len(rows) == 96 and {r["plant"] for r in rows} == {"lag"}
    assert set(rows[0]) >= {"row", "method", "state", "output", "estimator", "model",
                            "tracking", "disturbances", "stable"}
    one = next(r for r in rows if r["row"] == 1 and r["model"] == "mismatch")
    assert (one["tracking"], one["disturbances"]) == ("step", "both")
    assert (tmp_path / "out" / "README.md").is_file()


def test_cli_names_a_broken_plant_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(TINY.replace("B = [[0.5]]", "B = [[0.5], [1.0]]"))
    res = subprocess.run([sys.executable, "-m", "vcl.cli", "replicate", "mpc", "--plant",
                          str(path), "--no-progress"], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 2 and f"{path}:4: B:" in res.stderr
