r"""Markdown with TeX math to HTML, rendered on the server.

Module documentation (``Plant.doc``, ``Controller.doc``) and the experiments of the Information
tab are Markdown with ``$...$`` (inline) and ``$$...$$`` (display) math. The math becomes MathML,
which browsers render natively, so the page needs no script and nothing from the internet.

The Markdown comes from plugins, experiment files and lab files, so it is rendered as data, never
as markup: raw HTML is escaped (``html=False``), markdown-it refuses ``javascript:`` and other
script links, and the MathML of a formula passes an allowlist (`safe_mathml`), because
latex2mathml copies ``\text{...}``, ``\mbox{...}``, ``\unicode{...}`` verbatim and turns
``\href`` and ``\style`` into attributes. A formula that fails it is shown as its TeX source.
"""

from __future__ import annotations

import html
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from functools import lru_cache
from pathlib import Path
from typing import Any

import latex2mathml.converter
from markdown_it import MarkdownIt
from mdit_py_plugins.dollarmath import dollarmath_plugin

__all__ = [
    "render_markdown",
    "render_math",
    "safe_mathml",
    "render_experiments",
    "experiments_dir",
    "page_context",
]


def render_math(tex: str, options: dict[str, Any]) -> str:
    """MathML for one TeX formula; the escaped source in ``<code>`` when it cannot be converted.

    Parameters
    ----------
    tex
        The formula without its dollar signs.
    options
        ``{"display_mode": bool}`` as given by the dollarmath plugin.
    """
    display = "block" if options.get("display_mode") else "inline"
    try:
        mathml = safe_mathml(latex2mathml.converter.convert(tex.strip(), display=display))
    except Exception:  # noqa: BLE001 - a typo in one formula must not blank the whole page
        mathml = None
    if mathml is None:
        return f'<code class="math-error" title="could not render">{html.escape(tex)}</code>'
    return mathml


_MATHML = "http://www.w3.org/1998/Math/MathML"
# Presentation MathML only: no annotation-xml (it may embed HTML), no maction, no links.
_ELEMENTS = frozenset("""math mrow mi mn mo ms mtext mspace msup msub msubsup mfrac msqrt mroot
    mover munder munderover mtable mtr mtd mlabeledtr mstyle mpadded mphantom menclose mfenced
    mmultiscripts mprescripts none merror semantics annotation""".split())
# Layout attributes; href, style, class, id and every on* handler are dropped.
_ATTRIBUTES = frozenset("""display mathvariant displaystyle scriptlevel stretchy fence separator
    lspace rspace accent accentunder columnalign columnlines columnspacing columnspan rowalign
    rowlines rowspacing rowspan frame framespacing equalrows equalcolumns linethickness minsize
    maxsize movablelimits symmetric largeop form width height depth voffset notation open close
    separators mathsize mathcolor mathbackground encoding align bevelled numalign denomalign
    """.split())
# Lengths, numbers, colour names and #rgb: nothing with a colon, quote or parenthesis (no url()).
_VALUE = re.compile(r"[A-Za-z0-9#.%+\- ]{0,64}")


def safe_mathml(mathml: str) -> str | None:
    """``mathml`` rebuilt from allowed elements and attributes; None when it holds anything else.

    Parsing as XML and writing the tree out again escapes every text: markup that latex2mathml
    copied into an ``<mtext>`` either fails to parse or is an element outside the allowlist.
    """
    try:
        root = ET.fromstring(mathml)
    except ET.ParseError:
        return None
    for el in root.iter():
        if not isinstance(el.tag, str):
            return None  # a comment or processing instruction
        ns, _, local = el.tag.rpartition("}")
        if ns not in ("", "{" + _MATHML) or local not in _ELEMENTS:
            return None
        el.tag = local
        for key in list(el.attrib):
            if key not in _ATTRIBUTES or not _VALUE.fullmatch(el.attrib[key]):
                del el.attrib[key]
    if root.tag != "math":
        return None
    root.set("xmlns", _MATHML)
    return ET.tostring(root, encoding="unicode", short_empty_elements=False)


@lru_cache(maxsize=1)
def _parser() -> MarkdownIt:
    # "commonmark" + tables: parameter tables are common in module docs. html=False so a
    # module's Markdown cannot inject script into the page.
    md = MarkdownIt("commonmark", {"html": False}).enable("table")
    # double_inline: docs write "Speed: $$...$$" inside a paragraph and mean display math.
    dollarmath_plugin(md, double_inline=True, allow_digits=False, renderer=render_math)
    # The plugin wraps such math in a <div>, which is invalid inside <p> (the HTML parser would
    # split the paragraph); a block-displayed <span> keeps the paragraph whole.
    md.add_render_rule("math_inline_double", _render_inline_double)
    return md


def _render_inline_double(self: Any, tokens: Any, idx: int, options: Any, env: Any) -> str:
    body = render_math(tokens[idx].content, {"display_mode": True})
    return f'<span class="math display">{body}</span>'


@lru_cache(maxsize=256)
def render_markdown(text: str) -> str:
    """HTML for Markdown ``text`` with its math as MathML (cached: docs are static)."""
    return _parser().render(text or "")


def _title(text: str, fallback: str) -> str:
    for line in text.splitlines():
        if line.startswith("#"):
            return line.lstrip("#").strip()
    return fallback


def render_experiments(folders: Iterable[Path]) -> list[dict[str, str]]:
    """The experiments (``*.md`` files) of ``folders``, in file-name order.

    Returns
    -------
    list of dict
        ``{"id", "title", "html"}`` per experiment; ``id`` is the file stem (used as anchor).
    """
    files: dict[str, Path] = {}
    for folder in folders:
        if folder.is_dir():
            for path in folder.glob("*.md"):
                files.setdefault(path.name, path)
    out = []
    for name in sorted(files):
        text = files[name].read_text(encoding="utf-8")
        stem = Path(name).stem
        out.append({"id": stem, "title": _title(text, stem), "html": render_markdown(text)})
    return out


def experiments_dir() -> Path:
    """The built-in experiments folder (``templates/experiments``, shipped as vcl/templates)."""
    here = Path(__file__).resolve().parent
    # An installed wheel has vcl/templates; a source checkout has templates/ beside vcl/ (the
    # editable install's import hook is bypassed when the checkout itself is on sys.path).
    for base in (here / "templates", here.parent / "templates"):
        if base.is_dir():
            return base / "experiments"
    return here / "templates" / "experiments"


def page_context(extra_folders: Iterable[Path] = ()) -> dict[str, Any]:
    """Template variables of ``index.html`` that come from files, not from the session.

    The server passes this to the template: ``{"experiments": [...]}``; ``extra_folders`` (an
    instructor's plugin folders) may add experiments of their own.
    """
    return {"experiments": render_experiments([experiments_dir(), *extra_folders])}
