"""The page builds its controls from the modules as built (issue 7), not from a default
instance: a tank cascade's size and an LQR's weights per CV follow structural changes."""

from __future__ import annotations

import pytest

from tests.e2e._page import spin, type_value, wait_until

pytestmark = pytest.mark.e2e


def _controller_fields(page) -> list[str]:
    return page.evaluate("() => [...document.querySelectorAll('#controller-params label')]"
                         ".map(l => l.textContent.trim())")


def test_a_structural_change_rebuilds_the_page_controls(lab_page):
    page, rec = lab_page
    page.get_by_role("combobox", name="Plant", exact=True).select_option("tank_cascade")
    page.wait_for_function("() => window.VCL.app.state.plant === 'tank_cascade'")
    assert page.get_by_role("combobox", name="PV", exact=True).input_value() == "h3"
    type_value(page, "n", "12")
    page.wait_for_function("() => window.VCL.app.state.plant_info.states.length === 12"
                           " && !window.VCL.app.state.preparing")
    # The loop editor, the generator's targets and the chart now belong to the 12-tank plant.
    wait_until(lambda: page.get_by_role("combobox", name="PV", exact=True)
               .input_value() == "h12", what="the PV of the 12-tank cascade is h12")
    assert spin(page, "n").input_value() == "12"

    page.get_by_role("combobox", name="Plant", exact=True).select_option("two_tanks")
    page.wait_for_function("() => window.VCL.app.state.plant === 'two_tanks'")
    page.get_by_role("combobox", name="Controller", exact=True).select_option("lqr")
    page.wait_for_function("() => window.VCL.app.state.controller === 'lqr'")
    fields = wait_until(lambda: (f := _controller_fields(page)) and "q_h1" in " ".join(f) and f,
                        what="the LQR's weights per CV are shown")
    text = " ".join(fields)
    for name in ("q_h1", "q_h2", "r_q1", "r_q2"):
        assert name in text, fields
    assert not [e for e in rec.errors if "favicon" not in e], rec.errors
