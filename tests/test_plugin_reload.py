"""A --plugins module saved while the real server runs (issue 10): a good edit is in service for
the sessions started after it, a broken one is reported by file, line and name while the last
good version stays in service, and a fix clears the problem."""

from __future__ import annotations

import json
import time
import urllib.request
from pathlib import Path

from tests.conftest import LabClient, start_server

GOOD = (Path(__file__).parent / "plugins" / "good" / "first_order.py").read_text()


def _catalog(url: str) -> dict:
    with urllib.request.urlopen(url + "/api/catalog", timeout=30) as r:
        return json.loads(r.read())


def _until(url: str, pred, what: str, timeout: float = 60.0) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        cat = _catalog(url)
        if pred(cat):
            return cat
        time.sleep(0.3)
    raise AssertionError(f"{what} never held: {cat['problems']}")


def _title(cat: dict) -> str | None:
    return next((p["title"] for p in cat["plants"] if p["name"] == "first_order"), None)


def test_a_saved_module_is_reloaded_and_a_broken_save_keeps_the_last_good(tmp_path):
    module = tmp_path / "lag.py"
    module.write_text(GOOD)
    with start_server(plugins=[tmp_path]) as url:
        assert _title(_catalog(url)) == "First-order lag"
        module.write_text(GOOD.replace('title = "First-order lag"', 'title = "Lag, edited"'))
        _until(url, lambda c: _title(c) == "Lag, edited", "the edited title")
        c = LabClient(url)
        try:
            state = c.request({"type": "set_plant", "name": "first_order"})
            assert state["plant_title"] == "Lag, edited"  # a session started after the edit
        finally:
            c.close()

        broken = GOOD.replace('"#1f77b4", "state"', '"navy", "state"')
        module.write_text(broken)
        line = next(i for i, t in enumerate(broken.splitlines(), 1) if "navy" in t)
        cat = _until(url, lambda c: c["problems"], "a problem listed")
        (problem,) = cat["problems"]
        assert problem["origin"] == str(module)
        assert f"lag.py:{line}: plant 'first_order': y: colour 'navy' is not #rrggbb; the last " \
            "good version stays in service" in problem["message"]
        assert _title(cat) == "Lag, edited"  # still in service

        module.write_text("from vcl import Plant\n\nclass A(Plant)\n")
        _until(url, lambda c: any("lag.py:3: lag.py: the module cannot be imported (a syntax "
                                  "error" in p["message"] for p in c["problems"]),
               "the syntax error's line")
        module.write_text(GOOD)
        cat = _until(url, lambda c: not c["problems"], "the fix clearing the problem")
        assert _title(cat) == "First-order lag"
