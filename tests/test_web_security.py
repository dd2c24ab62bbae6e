"""Security of the web layer (issue 13): Markdown rendered as data, the websocket's Origin
check, session ids kept out of the logs, and malformed messages however deep answered."""

from __future__ import annotations

import time
import urllib.request
from html.parser import HTMLParser

import pytest
from conftest import ROOT, LabClient, start_server

from tests._raw_ws import RawSocket
from vcl.docs_render import _ELEMENTS as _MATHML_TAGS
from vcl.docs_render import render_markdown, safe_mathml
from vcl.launch import launch
from vcl.web.security import origin_allowed, redact

HOSTILE_TEX = [
    r"$\text{<img src=x onerror=alert(1)>}$",
    r"$\mbox{<b onmouseover=alert(1)>x</b>}$",
    r"$\unicode{<script>alert(1)</script>}$",
    r"$\href{javascript:alert(1)}{x}$",
    r"$\style{background:url(javascript:alert(1))}{x}$",
    r"$\color{red\" onmouseover=\"alert(1)}{x}$",
    r"$$\text{<iframe src=javascript:alert(1)></iframe>}$$",
    "<script>alert(1)</script>",
    '<img src=x onerror="alert(1)">',
    "[x](javascript:alert(1)) [y](JaVaScRiPt:alert(1)) ![z](javascript:alert(1))",
    "<javascript:alert(1)>",
]


class _Tags(HTMLParser):
    """Every element and attribute of an HTML fragment, as a browser's parser sees them."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, list[tuple[str, str | None]]]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append((tag, attrs))


_HTML_TAGS = {"p", "span", "div", "code", "h1", "em", "strong", "a", "br"}


@pytest.mark.parametrize("text", HOSTILE_TEX)
def test_markdown_is_rendered_as_data(text: str) -> None:
    parser = _Tags()
    parser.feed(render_markdown(text))
    for tag, attrs in parser.tags:
        assert tag in _HTML_TAGS or tag in _MATHML_TAGS, f"<{tag}> from {text!r}"
        for name, value in attrs:
            assert name in ("class", "title", "display", "xmlns", "mathcolor"), (tag, name)
            assert "javascript" not in (value or "").lower(), (tag, name, value)


def test_ordinary_maths_still_renders() -> None:
    html = render_markdown(r"$$G(s) = \frac{K}{\tau s + 1} e^{-\theta s}$$ and $\color{red}{y}$")
    assert "<mfrac>" in html and 'mathcolor="red"' in html and "math-error" not in html


def test_the_mathml_allowlist() -> None:
    assert safe_mathml('<math><mi onclick="x">a</mi></math>') == (
        '<math xmlns="http://www.w3.org/1998/Math/MathML"><mi>a</mi></math>')
    assert safe_mathml("<math><mtext><b>x</b></mtext></math>") is None
    assert safe_mathml('<math><annotation-xml encoding="text/html"/></math>') is None
    assert safe_mathml("<math><mtext><img src=x></mtext></math>") is None  # not even XML
    assert safe_mathml("<svg/>") is None


@pytest.mark.parametrize(("origin", "host", "allowed", "ok"), [
    (None, "127.0.0.1:8000", [], True),  # not a browser
    ("http://127.0.0.1:8000", "127.0.0.1:8000", [], True),
    ("http://lab.school.org", "lab.school.org", [], True),
    ("https://lab.school.org", "lab.school.org:443", [], True),
    ("http://evil.example", "127.0.0.1:8000", [], False),
    ("http://127.0.0.1:9999", "127.0.0.1:8000", [], False),
    ("null", "127.0.0.1:8000", [], False),
    ("http://127.0.0.1:8000.evil.example", "127.0.0.1:8000", [], False),
    ("https://lab.school.org", "10.0.0.5:8000", ["https://lab.school.org"], True),
    ("https://other.org", "10.0.0.5:8000", ["https://lab.school.org"], False),
    ("https://any.org", "10.0.0.5:8000", ["*"], True),
])
def test_origin_allowed(origin, host, allowed, ok) -> None:
    assert origin_allowed(origin, host, allowed) is ok


def test_redact() -> None:
    line = "GET /api/sessions/q3XbF0c1n8k0lZ2m0Q9yH4a7V6c5x8zW/export?format=csv HTTP/1.1"
    assert redact(line) == "GET /api/sessions/…/export?format=csv HTTP/1.1"


@pytest.fixture(scope="module")
def server_with_log():
    """The real server with its output in a file: ``(url, read_log)``."""
    env = {"VCL_ALLOWED_ORIGINS": '["https://lab.school.org"]'}
    with launch(env=env, cwd=ROOT) as server:

        def read_log() -> str:
            time.sleep(0.3)
            return server.output()

        yield server.url, read_log


def test_the_session_id_never_reaches_the_log(server_with_log) -> None:
    url, read_log = server_with_log
    client = LabClient(url)
    try:
        client.request({"type": "run"})
        client.wait("frame")
        with urllib.request.urlopen(f"{url}/api/sessions/{client.session}/export") as r:
            assert r.status == 200
        log = read_log()
        assert "/api/sessions/…/export" in log  # the request was logged, without its id
        assert client.session not in log
        assert client.session[:6] not in log  # not even a prefix: logs say "#1"
    finally:
        client.close()


def test_every_response_carries_the_policy(server_with_log) -> None:
    url, _ = server_with_log
    for path in ("/", "/api/catalog", "/static/js/main.js"):
        with urllib.request.urlopen(url + path) as r:
            csp = r.headers["Content-Security-Policy"]
            assert "script-src 'self'" in csp and "unsafe-eval" not in csp, path
            assert r.headers["X-Content-Type-Options"] == "nosniff"


@pytest.mark.parametrize(("origin", "status"), [
    (None, 101), ("{url}", 101), ("https://lab.school.org", 101),
    ("http://evil.example", 403), ("null", 403),
])
def test_the_websocket_checks_its_origin(server_with_log, origin, status) -> None:
    url, _ = server_with_log
    ws = RawSocket(url, origin=origin.format(url=url) if origin else None)
    assert ws.status == status, ws.response_head
    if status == 101:
        ws.send({"type": "hello"})
        assert ws.recv_json()["type"] == "welcome"
    ws.close()


DEEP = [
    "[" * 8000 + "]" * 8000,
    '{"type": "ping", "x": ' + "[" * 5000 + "]" * 5000 + "}",
    '{"type": "set_params", "target": "plant", "values": ' + '{"a": ' * 2000 + "1"
    + "}" * 2001,
    "[" * 16000,  # unterminated as well
]


def test_deep_or_malformed_json_gets_an_error_not_a_closed_socket() -> None:
    with start_server() as url:
        client = LabClient(url)
        try:
            for raw in DEEP:
                reply = client.request(raw, kind="error")  # type: ignore[arg-type]
                assert reply["field"] in ("message", "type", "values.a"), reply
                assert "JSON" in reply["message"] or "recursion" in reply["message"], reply
            assert client.request({"type": "ping"}, kind="pong")["type"] == "pong"
        finally:
            client.close()
