"""docs/protocol.md names the same messages and fields as the models (vcl.protocol inbound,
vcl.messages outbound), so that the document cannot drift from what the server says."""

from __future__ import annotations

import re
import typing
from pathlib import Path

from vcl import protocol
from vcl.messages import OUTBOUND

DOC = (Path(__file__).resolve().parent.parent / "docs" / "protocol.md").read_text("utf-8")


def _section(title: str) -> str:
    start = DOC.index(f"## {title}")
    end = DOC.find("\n## ", start + 1)
    return DOC[start:end if end > 0 else None]


def _inbound_models() -> dict[str, type]:
    union = typing.get_args(protocol.Inbound)[0]
    return {typing.get_args(m.model_fields["type"].annotation)[0]: m
            for m in typing.get_args(union)}


def test_every_inbound_message_and_field_is_in_the_table():
    rows = {}
    for line in _section("Inbound").splitlines():
        m = re.match(r"\| `(\w+)` \|(.*)", line)
        if m:
            rows[m.group(1)] = m.group(2)
    models = _inbound_models()
    assert set(rows) == set(models), set(rows) ^ set(models)
    for name, model in models.items():
        for field in model.model_fields:
            if field != "type":
                assert f"`{field}`" in rows[name], f"{name}.{field} is not documented"


def test_every_outbound_message_and_field_is_documented():
    text = _section("Outbound")
    sections: dict[str, str] = {}
    parts = re.split(r"\n### ", text)
    for part in parts[1:]:
        head, _, body = part.partition("\n")
        for name in re.findall(r"`(\w+)`", head):
            sections[name] = body
    assert set(sections) == set(OUTBOUND), set(sections) ^ set(OUTBOUND)
    for name, model in OUTBOUND.items():
        body = sections[name]
        for field in model.model_fields:
            if field != "type":
                assert f'"{field}"' in body or f"`{field}`" in body, \
                    f"{name}.{field} is not documented"
