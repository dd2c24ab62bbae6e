"""Every benchmark figure docs/ quotes is the figure a kept run measured (issue 13).

A figures block of a Markdown file (``<!-- figures NAME -->``) must be what
`vcl.bench_docs.render` makes of ``docs/figures/NAME.json``, the JSON `vcl bench --json` wrote;
`vcl bench --docs` rewrites the blocks after a new run is kept.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from vcl.bench_docs import blocks, render, update_docs

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs"
FIGURES = DOCS / "figures"


def _quoted() -> list[tuple[Path, str, str]]:
    return [(path, name, body) for path in sorted(DOCS.glob("*.md"))
            for name, body in blocks(path.read_text(encoding="utf-8"))]


def test_every_kept_run_is_quoted_and_every_quote_has_its_run():
    kept = {p.stem for p in FIGURES.glob("*.json")}
    quoted = {name for _, name, _ in _quoted()}
    assert kept, "no benchmark run is kept in docs/figures"
    assert quoted == kept, f"quoted, not kept: {quoted - kept}; kept, not quoted: {kept - quoted}"


@pytest.mark.parametrize("path, name, body", _quoted(), ids=lambda v: getattr(v, "name", v))
def test_a_figures_block_is_what_its_run_measured(path, name, body):
    assert body == render(name, FIGURES), (
        f"{path.name}: the figures {name} differ from docs/figures/{name}.json; run "
        "`vcl bench --docs` after keeping a new run")


def test_a_changed_run_is_found_and_rewritten(tmp_path):
    # The check can fail: one figure of a kept run changed, the doc no longer matches it.
    docs, figures = tmp_path / "docs", tmp_path / "docs" / "figures"
    shutil.copytree(DOCS, docs, ignore=shutil.ignore_patterns("replications"))
    path, name, body = _quoted()[0]
    data = json.loads((figures / f"{name}.json").read_text(encoding="utf-8"))
    data["machine"]["commit"] = "0000000"
    (figures / f"{name}.json").write_text(json.dumps(data), encoding="utf-8")
    assert render(name, figures) != body
    assert docs / path.name in update_docs(docs, figures)
    assert dict(blocks((docs / path.name).read_text(encoding="utf-8")))[name] == render(
        name, figures)
