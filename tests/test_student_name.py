"""The free lab's name field (issue 10): `set_name` over a real websocket puts the student's
name into the export and the run file; empty makes the session anonymous again."""

from __future__ import annotations

import json
import urllib.request


def _get(url: str) -> str:
    with urllib.request.urlopen(url, timeout=30) as r:
        return r.read().decode()


def test_the_name_typed_goes_into_the_export_and_the_run_file(live_server, lab):
    c = lab(live_server)
    assert c.welcome["lab"]["free"] is True and c.welcome["lab"]["student"] is None
    c.request({"type": "set_name", "name": "  Ann   Lee "})
    base = f"{live_server}/api/sessions/{c.session}/export"
    assert "# student: Ann Lee\n" in _get(base + "?format=csv")
    assert json.loads(_get(base + "?format=run"))["lab"]["student"] == "Ann Lee"
    c.close()
    again = lab(live_server, c.session)  # the name stays with the session (a reload)
    assert again.welcome["lab"]["student"] == "Ann Lee"
    again.request({"type": "set_name", "name": ""})
    assert "# student:" not in _get(base + "?format=csv")
    too_long = again.request({"type": "set_name", "name": "x" * 65}, kind="error")
    assert too_long["field"] == "set_name.name" and "64" in too_long["message"]
