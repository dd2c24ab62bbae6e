"""What a student's browser downloads (issue 11, "light on the network"; issue 13: a lecture
hall loads the page at once). Measured in Chromium from the bytes on the wire."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.e2e


def _load(context, url: str) -> dict[str, tuple[int, int]]:
    """``{url: (status, encoded bytes)}`` of every HTTP response of one page load."""
    page = context.new_page()
    cdp = context.new_cdp_session(page)
    cdp.send("Network.enable")
    status: dict[str, tuple[str, int]] = {}
    size: dict[str, int] = {}
    cdp.on("Network.responseReceived", lambda e: status.__setitem__(
        e["requestId"], (e["response"]["url"], e["response"]["status"])))
    cdp.on("Network.loadingFinished", lambda e: size.__setitem__(e["requestId"],
                                                                  int(e["encodedDataLength"])))
    page.goto(url + "/")
    page.wait_for_function("() => window.VCL && window.VCL.app && window.VCL.app.state")
    page.wait_for_function("() => document.querySelector('#chart .main-svg') !== null")
    page.wait_for_timeout(500)
    page.close()
    return {status[k][0]: (status[k][1], n) for k, n in size.items() if k in status}


def test_the_page_is_light_on_the_network(browser, live_server) -> None:
    context = browser.new_context()
    try:
        first = _load(context, live_server)
        again = _load(context, live_server)  # a reload: the browser revalidates its copies
    finally:
        context.close()
    first_total = sum(n for _, n in first.values())
    again_total = sum(n for _, n in again.values())
    plotly = next(n for u, (_, n) in first.items() if u.endswith("/vendor/plotly.min.js"))
    print(f"first load {first_total / 1e6:.2f} MB in {len(first)} responses (plotly.js "
          f"{plotly / 1e6:.2f} MB); reload {again_total / 1e3:.0f} kB")
    assert plotly < 1.7e6, "plotly.min.js (4.8 MB) is not sent compressed"
    assert first_total < 2.0e6
    assert again_total < 100e3
    # Revalidated, not sent again: headers only (Chromium reports the cached copy's status).
    static = {u: n for u, (_, n) in again.items() if "/static/" in u}
    assert static and max(static.values()) < 1500, static
