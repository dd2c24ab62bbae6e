"""The MPC's weights and bounds in the page (issue 8): two tables, one row per CV and per MV,
each cell a number box named by its column and row headers as the table shows them, usable
from the keyboard, readable at 1280 x 720 and usable at 390 x 844."""

from __future__ import annotations

import os

import pytest

from tests.e2e._page import spin

pytestmark = pytest.mark.e2e

SHOTS = os.environ.get("VCL_SHOTS")  # a folder: save screenshots there (for a look by eye)


def _mpc_on_the_reactor(page) -> None:
    page.get_by_role("combobox", name="Plant", exact=True).select_option("cstr")
    page.wait_for_function("() => window.VCL.app.state.plant === 'cstr'")
    page.get_by_role("combobox", name="Controller", exact=True).select_option("mpc")
    page.wait_for_function("() => window.VCL.app.state.controller === 'mpc'"
                           " && !window.VCL.app.state.preparing", timeout=60000)
    page.wait_for_selector("table.param-grid")


def _tables(page) -> list[dict]:
    """Each parameter table as drawn: caption, column headers, row headers, and per cell the
    box's accessible name (as Chromium computes it from aria-labelledby) and its parameter."""
    return page.evaluate("""() => [...document.querySelectorAll('table.param-grid')].map(t => ({
        caption: t.caption.textContent,
        cols: [...t.tHead.rows[0].cells].map(c => c.textContent),
        rows: [...t.tBodies[0].rows].map(r => r.cells[0].textContent),
        across: [...t.tBodies[0].rows[0].cells].length - 1,
        cells: [...t.querySelectorAll('td.cell')].map(td => ({
            param: td.dataset.param,
            name: td.querySelector('input').getAttribute('aria-labelledby').split(' ')
                .map(id => document.getElementById(id).textContent).join(' ')})),
    }))""")


def test_weights_and_bounds_are_tables_named_as_shown(lab_page):
    page, rec = lab_page
    page.set_viewport_size({"width": 1280, "height": 720})
    _mpc_on_the_reactor(page)
    tables = _tables(page)
    assert [t["caption"] for t in tables] == ["Per CV: weights and soft bounds",
                                              "Per MV: weight and hard bounds"]
    cv, mv = tables
    # Five kinds for two CVs: a row per kind, the CVs (with their units) across.
    assert cv["cols"] == ["", "c kmol/m³", "h m"]
    assert cv["rows"] == ["Q", "S", "W", "ymin", "ymax"]
    assert mv["cols"] == ["", "Tc K", "F m³/min"]
    assert mv["rows"] == ["R", "umin", "umax", "Δumax"]
    labels = {p["name"]: p["label"] for p in page.evaluate(
        "() => window.VCL.app.state.controller_info.parameters")}
    for cell in cv["cells"] + mv["cells"]:
        assert cell["name"] == labels[cell["param"]]  # the declared label is the name
        # ... and the accessibility tree agrees: the box is found by that name.
        assert spin(page, cell["name"]).count() == 1
    # None of them is a loose field any more.
    assert page.locator("#controller-params > .field[data-param^='Q_']").count() == 0
    # Readable at 1280 x 720: the tables fit the panel, no sideways scrolling.
    wraps = page.evaluate("() => [...document.querySelectorAll('.param-table-wrap')]"
                          ".map(w => [w.scrollWidth, w.clientWidth])")
    assert all(s <= c + 1 for s, c in wraps), wraps
    if SHOTS:
        page.locator(".param-table-wrap").first.scroll_into_view_if_needed()
        page.screenshot(path=f"{SHOTS}/mpc-tables-1280.png")
    assert not rec.errors, rec.errors


def test_a_cell_is_edited_from_the_keyboard_and_its_errors_stay_in_it(lab_page):
    page, rec = lab_page
    _mpc_on_the_reactor(page)
    q = spin(page, "Q c")
    q.focus()
    page.keyboard.press("Control+A")
    page.keyboard.type("4.5")
    page.keyboard.press("Enter")
    page.wait_for_function("() => window.VCL.app.state.controller_params.Q_c === 4.5")
    # Tab goes along the row, as the table reads: Q h next.
    page.keyboard.press("Tab")
    assert page.evaluate("() => document.activeElement.id") == "p-controller-Q_h"
    # A value out of range: refused by the server, said in the cell, the value in force kept.
    box = spin(page, "umax Tc")
    box.fill("5e6")
    box.press("Enter")
    err = page.locator("#p-controller-umax_Tc-error")
    err.wait_for(state="visible")
    assert "out of range" in err.inner_text()
    assert box.get_attribute("aria-invalid") == "true"
    assert page.evaluate("() => window.VCL.app.state.controller_params.umax_Tc") == 1e6
    box.fill("305")
    box.press("Enter")
    page.wait_for_function("() => window.VCL.app.state.controller_params.umax_Tc === 305")
    assert not rec.errors, rec.errors


def test_the_tables_are_usable_on_a_phone(lab_page):
    page, rec = lab_page
    page.set_viewport_size({"width": 390, "height": 844})
    _mpc_on_the_reactor(page)
    # The tables lie within the screen's width (the page itself is wider than 390 px, from the
    # title bar and the drawing, which this test does not judge), whole: nothing to scroll.
    for wrap in page.evaluate("() => [...document.querySelectorAll('.param-table-wrap')].map("
                              "w => { const r = w.getBoundingClientRect();"
                              " return [r.left, r.right, w.scrollWidth - w.clientWidth]; })"):
        assert wrap[0] >= 0 and wrap[1] <= 390 and wrap[2] <= 1, wrap
    box = spin(page, "Δumax F")  # the last cell of the last table
    box.focus()
    inside = page.evaluate("""() => {
        const b = document.activeElement.getBoundingClientRect();
        return b.left >= 0 && b.right <= window.innerWidth && b.width > 60; }""")
    assert inside  # focus brought it into view, whole
    box.fill("0.01")
    box.press("Enter")
    page.wait_for_function("() => window.VCL.app.state.controller_params.dumax_F === 0.01")
    if SHOTS:
        page.screenshot(path=f"{SHOTS}/mpc-tables-390.png")
    assert not rec.errors, rec.errors
