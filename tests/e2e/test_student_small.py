"""The small things of issue 11: the V value clear of the MV port, the two-tank set-point labels
clear of the other tank's wall, the padlock as an SVG, "y" not "y (y)", the lock and tune
commands' messages, and the README's word on students on other machines."""

from __future__ import annotations

import subprocess
import sys
import urllib.request
from pathlib import Path

import pytest

from tests.e2e._page import button, type_value

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
GOOD = ROOT / "tests" / "plugins" / "good"

_OVERLAP = """([a, b]) => { const r = a.getBoundingClientRect(), s = b.getBoundingClientRect();
  return !(r.right <= s.left || s.right <= r.left || r.bottom <= s.top || s.bottom <= r.top); }"""


def _overlap(page, a: str, b: str) -> bool:
    return page.evaluate(
        f"([a, b]) => ({_OVERLAP})([document.querySelector(a), document.querySelector(b)])",
        [a, b],
    )


def test_the_v_value_stays_clear_of_the_mv_port(lab_page):
    page, rec = lab_page
    page.set_viewport_size({"width": 1280, "height": 720})
    type_value(page, "Bias", "-10.5")
    button(page, "Run").click()
    page.wait_for_function(
        "() => [...document.querySelectorAll('#animation-root text.wire-label')]"
        ".some(t => t.textContent.includes('-10.5'))"
    )
    texts = page.evaluate(
        "() => [...document.querySelectorAll('#animation-root text')].map((t, i) =>"
        " { t.dataset.k = i; return [i, t.textContent, t.getAttribute('class')]; })"
    )
    value = next(i for i, text, _ in texts if "-10.5" in text)
    port = next(i for i, text, cls in texts if text == "MV" and cls == "port")
    assert not _overlap(page, f'text[data-k="{value}"]', f'text[data-k="{port}"]')
    assert not rec.errors, rec.errors


def test_two_tank_set_point_labels_stay_clear_of_the_other_tank(lab_page):
    page, rec = lab_page
    page.get_by_role("combobox", name="Plant", exact=True).select_option("two_tanks")
    page.wait_for_function("() => window.VCL.app.state.plant === 'two_tanks'")
    button(page, "Auto").click()
    page.wait_for_function("() => window.VCL.app.state.mode === 'auto'")
    type_value(page, "Set point h₁", "0.4567")
    button(page, "Run").click()
    page.wait_for_function("() => document.getElementById('tt-sp-label-0').textContent !== ''")
    page.evaluate(
        "() => { const tanks = [...document.querySelectorAll('#animation-root rect')]"
        ".filter(r => r.getAttribute('stroke-width') === '2');"
        " tanks[1].id = 'tank-2-wall'; document.getElementById('tt-sp-label-0')"
        ".parentNode.id = 'tank-1-sp-text'; }"
    )
    assert not _overlap(page, "#tank-1-sp-text", "#tank-2-wall")
    assert not rec.errors, rec.errors


@pytest.mark.parametrize(
    "live_server", [{"plugins": [GOOD], "args": ["--lock", "plant_params=true"]}], indirect=True
)
def test_pv_names_are_not_repeated_and_the_padlock_is_an_svg(lab_page, live_server):
    page, rec = lab_page
    options = page.get_by_role("combobox", name="PV", exact=True).locator("option")
    assert options.all_inner_texts() == ["ω (omega)", "θ (theta)"]
    page.get_by_role("combobox", name="Plant", exact=True).select_option("first_order")
    page.wait_for_function("() => window.VCL.app.state.plant === 'first_order'")
    page.wait_for_function("() => document.querySelector('#pv-u option')?.textContent === 'y'")
    content = page.evaluate(
        "() => getComputedStyle(document.querySelector('.field.locked'), '::after').content"
    )
    assert "lock.svg" in content and "\U0001f512" not in content, content
    with urllib.request.urlopen(live_server + "/static/css/lock.svg") as r:
        assert r.status == 200 and b"<svg" in r.read()
    assert not rec.errors, rec.errors


def _vcl(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "vcl.cli", *args],
        cwd=ROOT,
        text=True,
        capture_output=True,
        timeout=120,
    )


def test_an_unknown_lock_is_named_as_a_lock_with_the_valid_keys():
    out = _vcl("serve", "--lock", "colour=red", "--port", "0")
    assert out.returncode != 0
    assert "--lock colour=red" in out.stderr and "--colour" not in out.stderr, out.stderr
    assert "mode" in out.stderr and "plant_params" in out.stderr


def test_tune_offers_the_belanger_luyben_scheme():
    out = _vcl("tune", "pi2", "--K", "1", "--tau", "10", "--theta", "2.5", "--scheme", "4")
    assert out.returncode == 0, out.stderr
    assert "Belanger-Luyben" in out.stdout and "tau_b2" in out.stdout
    assert "4" in _vcl("tune", "--help").stdout.split("--scheme", 1)[1][:40]


def test_the_readme_says_students_on_other_machines_need_host_0000():
    assert "--host 0.0.0.0" in (ROOT / "README.md").read_text(encoding="utf-8")
