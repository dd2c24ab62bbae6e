"""The lecture's QR code (issue 10): the instructor's page shows the join address as a QR code
made by the server offline (segno); decoded from a screenshot of the page by an independent
reader (zxing-cpp), it is the address a student opens, and that address follows the lecture."""

from __future__ import annotations

import io

import pytest

from tests.conftest import start_server
from tests.e2e._page import wait_until

zxingcpp = pytest.importorskip("zxingcpp")
Image = pytest.importorskip("PIL.Image")

TOKEN = "instructor-token-for-qr-tests"


@pytest.mark.parametrize("width, height", [(1280, 720), (390, 844)])
def test_the_join_code_comes_with_a_qr_code_of_its_address(browser, width, height):
    with start_server(env={"VCL_INSTRUCTOR_TOKEN": TOKEN}) as url:
        context = browser.new_context(viewport={"width": width, "height": height})
        try:
            page = context.new_page()
            requests: list[str] = []
            page.on("request", lambda r: requests.append(r.url))
            page.goto(f"{url}/?instructor={TOKEN}")
            page.wait_for_function("() => window.VCL?.app?.state", timeout=30000)
            page.get_by_role("button", name="Broadcast to the class").click()
            status = page.locator("#broadcast-status")
            wait_until(lambda: "join code" in status.inner_text(), 10, "the join code")
            code = status.get_attribute("data-code")
            address = f"{url}/lecture/{code}/"
            qr = page.get_by_role("img", name=f"QR code of the lecture's address, {address}")
            wait_until(lambda: qr.is_visible() and page.evaluate(
                "() => document.getElementById('broadcast-qr').naturalWidth") > 0, 10,
                "the QR code drawn")
            box = qr.bounding_box()
            assert box["x"] >= 0 and box["x"] + box["width"] <= width
            # Clear of the status bar fixed at the bottom of the window.
            qr.evaluate("(e) => e.scrollIntoView({block: 'center'})")
            shot = Image.open(io.BytesIO(qr.screenshot()))
            (found,) = zxingcpp.read_barcodes(shot)
            assert found.text == address
            assert all(r.startswith(url) for r in requests)  # nothing from the internet
            student = context.new_page()
            student.goto(found.text)
            student.wait_for_function("() => window.VCL?.app?.state", timeout=30000)
            assert student.locator("#follow-banner").is_visible()
        finally:
            context.close()
