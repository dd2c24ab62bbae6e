"""At 390x844 (a phone) the page is no wider than the screen (issue 11): the title bar wraps
(its lab title, lock notice, loop badge and Presentation button go onto further lines), so
only the drawing, inside its own scroll box, scrolls sideways."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.e2e

#: Every element whose box reaches past the viewport's right edge, outside the animation's own
#: scroll box (which is within the viewport and scrolls its drawing).
_PAST_EDGE = """(w) => [...document.querySelectorAll('body *')].filter((n) => {
  if (n.closest('#animation-root') || !n.getClientRects().length) return false;
  const r = n.getBoundingClientRect();
  return r.right > w + 0.5 && getComputedStyle(n).visibility !== 'hidden';
}).map((n) => n.id ? `#${n.id}` : `${n.tagName.toLowerCase()}.${n.getAttribute('class')}`
  + ` in #${n.closest('[id]')?.id}`)"""


@pytest.mark.parametrize("plant", ["dc_motor", "two_tanks"])
def test_the_page_fits_a_phone_but_for_the_drawings_scroll_box(lab_page, plant):
    page, rec = lab_page
    page.set_viewport_size({"width": 390, "height": 844})
    if plant != "dc_motor":
        page.get_by_role("combobox", name="Plant", exact=True).select_option(plant)
        page.wait_for_function(f"() => window.VCL.app.state.plant === '{plant}'")
        page.wait_for_selector(f"#animation-root[data-plant='{plant}'][data-ready=true]")
    width = page.evaluate("() => document.documentElement.scrollWidth")
    assert width <= 390, (width, page.evaluate(_PAST_EDGE, 390))
    # The chart follows the new width once its (debounced) resize has run.
    try:
        page.wait_for_function(f"() => ({_PAST_EDGE})(390).length === 0", timeout=10000)
    except Exception:  # noqa: BLE001 - the assertion below names what stuck out
        pass
    assert page.evaluate(_PAST_EDGE, 390) == []
    root = page.locator("#animation-root").bounding_box()
    assert root and root["x"] >= 0 and root["x"] + root["width"] <= 390, root
    # The title bar wrapped: the Presentation button is on screen, in full.
    present = page.get_by_role("button", name="Presentation mode", exact=True)
    box = present.bounding_box()
    assert box and box["x"] >= 0 and box["x"] + box["width"] <= 390, box
    page.screenshot(path=f"/tmp/vcl_e2e_phone_{plant}.png", full_page=True)
    assert not rec.errors, rec.errors
