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


def test_what_architecture_md_says_of_the_engine_holds_in_its_kept_run():
    """docs/architecture.md argues from the engine's figures without repeating them: the DM
    conversion the buffer replaced cost more than the arithmetic it wrapped, a mapped call over
    the sessions saves a small part of their calls, the compiled function is a small part of a
    period, and what batched stepping saves is the Python around the call. Each claim against
    the run figures.md quotes."""
    e = json.loads((FIGURES / "engine.json").read_text())["engine"]
    assert e["identical"] and e["mapped_identical"] and e["together_identical"]
    assert e["dm_us"] - e["buffer_us"] > e["buffer_us"]
    assert 0 < 1 - e["mapped_us"] / e["per_session_us"] < 0.2
    assert e["casadi_share"] < 0.5
    # Batching the whole period saves much more than the mapped call alone does.
    assert e["alone_us"] / e["together_us"] > 1.5
    text = (DOCS / "architecture.md").read_text(encoding="utf-8")
    assert "vcl bench --engine" in text and "figures.md#one-period-in-the-engine" in text
    # Native code: "some three times faster", "the same numbers to the last bit" (the user
    # guide, deploy.md and architecture.md).
    assert e["native_identical"] and 2.5 < e["buffer_us"] / e["native_us"] < 4.0
    for doc in ("user-guide.md", "deploy.md"):
        assert "three times faster" in (DOCS / doc).read_text(encoding="utf-8")


def test_what_figures_md_says_of_two_workers_holds_in_its_kept_runs():
    """Two workers keep 400 sessions at real time and 20 frames a second with a frame interval
    p99 of at most 100 ms (issue 13's target); one process keeps 350 at 20 frames a second and
    not 400; two workers' CPU per session-second is the higher."""
    one = json.loads((FIGURES / "capacity-1.json").read_text())
    two = json.loads((FIGURES / "capacity-2.json").read_text())

    def at_20(run: dict, n: int) -> bool:
        return any(p["clients"] == n and p["ok"] and p["fps"] >= 19.95 for p in run["ladder"])

    assert at_20(two, 400)
    gap = next(p for p in two["ladder"] if p["clients"] == 400)["gap_p99_ms"]
    assert gap <= 100
    assert at_20(one, 350) and not at_20(one, 400)
    full = next(p for p in one["ladder"] if p["clients"] == 400)
    text = (DOCS / "figures.md").read_text(encoding="utf-8")
    assert f"p99 {gap:.0f} ms" in text and f"down to {full['fps']:.1f} a second" in text
    assert (two["server_cpu_ms_per_session_second"]
            > one["server_cpu_ms_per_session_second"])
    assert "Two workers meet the target here" in text
