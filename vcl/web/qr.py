"""QR codes of lecture addresses, made offline by segno (pure Python, SVG out)."""

from __future__ import annotations

import io

__all__ = ["qr_svg"]


def qr_svg(text: str, title: str = "") -> str:
    """``text`` as a QR code in SVG (error correction M: a projector's glare is forgiven)."""
    import segno

    buf = io.BytesIO()
    segno.make(text, error="m").save(buf, kind="svg", scale=6, border=4, xmldecl=False,
                                     title=title or None, dark="#000", light="#fff")
    return buf.getvalue().decode()
