"""Block diagrams of the loop as hand-written SVG, in the spirit of the paper's Fig. 1.

The impedance diagram shows the plant, the observer, the state feedback
``-L``, the force feedback ``c`` and the contact nonlinearity, and marks the
points A (the force, ``w = -F``) and B (the contact output ``Cc x``) between
which the Lur'e transfer function ``G(s)`` is taken. Every label comes from
the case (state names, ``xc``, the force path); text is XML-escaped.
"""

from __future__ import annotations

from xml.sax.saxutils import escape

from lurecert.report import format as fmt
from lurecert.report.data import ReportData

_STYLE = (
    "<style>"
    ".bd-box{fill:#f7f7f7;stroke:#222;stroke-width:1.4}"
    ".bd-nl{fill:#fdecea;stroke:#b2182b;stroke-width:1.6}"
    ".bd-ln{fill:none;stroke:#222;stroke-width:1.4}"
    ".bd-ph{fill:none;stroke:#b2182b;stroke-width:1.4;stroke-dasharray:5 3}"
    ".bd-t{font-family:'DejaVu Sans','Liberation Sans',Arial,sans-serif;font-size:13px;"
    "fill:#111}"
    ".bd-s{font-family:'DejaVu Sans','Liberation Sans',Arial,sans-serif;font-size:11px;"
    "fill:#333}"
    ".bd-p{font-family:'DejaVu Sans','Liberation Sans',Arial,sans-serif;font-size:13px;"
    "font-weight:bold;fill:#b2182b}"
    "</style>"
)


def _text(x: float, y: float, s: str, cls: str = "bd-t", anchor: str = "middle") -> str:
    return (f'<text x="{x:g}" y="{y:g}" class="{cls}" text-anchor="{anchor}">'
            f"{escape(s)}</text>")


def _box(x: float, y: float, w: float, h: float, cls: str = "bd-box") -> str:
    return f'<rect x="{x:g}" y="{y:g}" width="{w:g}" height="{h:g}" rx="4" class="{cls}"/>'


def _line(points: list[tuple[float, float]], *, arrow: bool = True, cls: str = "bd-ln",
          key: str = "bd") -> str:
    pts = " ".join(f"{x:g},{y:g}" for x, y in points)
    end = f' marker-end="url(#{key}-arrow)"' if arrow else ""
    return f'<polyline points="{pts}" class="{cls}"{end}/>'


def _head(key: str, width: int, height: int, title: str) -> str:
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {width} {height}" '
        f'width="{width}" height="{height}" role="img" aria-labelledby="{key}-title">'
        f'<title id="{key}-title">{escape(title)}</title>{_STYLE}'
        f'<defs><marker id="{key}-arrow" viewBox="0 0 10 10" refX="9" refY="5" '
        'markerWidth="7" markerHeight="7" orient="auto-start-reverse">'
        '<path d="M0,0 L10,5 L0,10 z" fill="#222"/></marker></defs>'
    )


def _spring_sketch(x: float, y: float, w: float, h: float) -> str:
    """The characteristic of eq. (12): zero up to the screen, then a spring."""
    x0, y0 = x + 0.45 * w, y + h
    return (f'<polyline points="{x:g},{y0:g} {x0:g},{y0:g} {x + w:g},{y:g}" '
            'fill="none" stroke="#b2182b" stroke-width="1.8"/>'
            f'<line x1="{x:g}" y1="{y0 + 2:g}" x2="{x + w:g}" y2="{y0 + 2:g}" stroke="#999" '
            'stroke-width="0.8"/>')


def _sector_sketch(x: float, y: float, w: float, h: float) -> str:
    """A nonlinearity between the sector lines 0 and k through the origin."""
    cx, cy = x + w / 2, y + h / 2
    curve = " ".join(f"{cx + t * w / 2:g},{cy - (0.6 * t + 0.25 * t ** 3) * h / 2:g}"
                     for t in (-1, -0.6, -0.3, 0, 0.3, 0.6, 1))
    return (f'<line x1="{x:g}" y1="{y + h:g}" x2="{x + w:g}" y2="{y:g}" stroke="#999" '
            'stroke-dasharray="3 2"/>'
            f'<line x1="{x:g}" y1="{cy:g}" x2="{x + w:g}" y2="{cy:g}" stroke="#999" '
            'stroke-dasharray="3 2"/>'
            f'<polyline points="{curve}" fill="none" stroke="#b2182b" stroke-width="1.8"/>')


def impedance_diagram(data: ReportData, key: str = "bd") -> str:
    """The observer-based impedance loop with the contact force (paper's Fig. 1)."""
    assert data.contact is not None and data.design is not None
    ct = data.contact
    contact_out = ct.output_label or "Cc x"
    W, H = 700, 330
    parts = [_head(key, W, H, "Block diagram of the observer-based impedance loop")]
    # summing junction of u = -L xhat - c F
    sx, sy = 60, 160
    parts.append(f'<circle cx="{sx}" cy="{sy}" r="13" class="bd-box"/>')
    parts.append(_text(sx, sy + 5, "\u03a3"))
    parts.append(_text(sx + 15, sy - 14, "\u2212", "bd-s", "start"))
    parts.append(_text(sx - 16, sy + 27, "\u2212", "bd-s", "end"))
    # plant
    parts.append(_box(215, 130, 170, 60))
    parts.append(_text(300, 153, "robot joint (plant)"))
    parts.append(_text(300, 176, "x\u2032 = A x + B u", "bd-s"))
    parts.append(_line([(sx + 13, sy), (215, sy)], key=key))
    parts.append(_text(140, sy - 6, "u"))
    # contact output block Cc
    parts.append(_box(470, 140, 90, 40))
    parts.append(_text(515, 165, "Cc"))
    parts.append(_line([(385, sy), (470, sy)], key=key))
    parts.append(_text(428, sy - 6, "x"))
    # nonlinearity
    parts.append(_box(450, 28, 210, 70, "bd-nl"))
    parts.append(_spring_sketch(462, 40, 50, 40))
    parts.append(_text(586, 55, "contact force", "bd-s"))
    parts.append(_text(586, 75, f"F = k\u00b7max(0, {fmt.signed_offset('y', ct.location)})",
                       "bd-s"))
    parts.append(_line([(515, 140), (515, 98)], key=key))
    parts.append(_text(523, 124, f"B: y = {contact_out}", "bd-p", "start"))
    # force feedback gain c
    parts.append(_box(150, 43, 60, 40))
    parts.append(_text(180, 68, "c"))
    parts.append(_line([(450, 63), (210, 63)], key=key))
    parts.append(_text(430, 56, "A: F", "bd-p", "end"))
    parts.append(_line([(150, 63), (sx, 63), (sx, sy - 13)], key=key))
    # physical force path, if the case gives one
    if any(float(v) != 0.0 for v in ct.input):
        parts.append(_line([(330, 63), (330, 130)], cls="bd-ph", key=key))
        parts.append(_text(336, 100, "F acts on the joint", "bd-s", "start"))
    # observer
    parts.append(_box(215, 240, 170, 60))
    parts.append(_text(300, 263, "observer"))
    parts.append(_text(300, 286, "x\u0302\u2032 = A x\u0302 + B u + Kf (y\u2098 \u2212 C x\u0302)",
                       "bd-s"))
    parts.append(_line([(355, 190), (355, 240)], key=key))
    parts.append(_text(362, 220, f"y\u2098 = {ct.measured_label}", "bd-s", "start"))
    parts.append(_line([(175, sy), (175, 255), (215, 255)], key=key))
    # state feedback
    parts.append(_box(95, 270, 50, 36))
    parts.append(_text(120, 293, "L"))
    parts.append(_line([(215, 288), (145, 288)], key=key))
    parts.append(_text(185, 282, "x\u0302", "bd-s"))
    parts.append(_line([(95, 288), (sx, 288), (sx, sy + 13)], key=key))
    parts.append(_text(sx - 4, 318, "u = \u2212L x\u0302 \u2212 c F", "bd-s", "start"))
    parts.append("</svg>")
    return "".join(parts)


def lure_diagram(data: ReportData, key: str = "bd") -> str:
    """The plain Lur'e loop ``w = -phi(y)``, ``phi`` in ``[0, k]``."""
    odd = " (odd)" if data.loop.odd else ""
    W, H = 560, 200
    parts = [_head(key, W, H, "Block diagram of the Lur'e loop")]
    sx, sy = 70, 60
    parts.append(f'<circle cx="{sx}" cy="{sy}" r="13" class="bd-box"/>')
    parts.append(_text(sx, sy + 5, "\u03a3"))
    parts.append(_text(sx - 16, sy + 28, "\u2212", "bd-s", "end"))
    parts.append(_line([(10, sy), (sx - 13, sy)], key=key))
    parts.append(_text(22, sy - 8, "0", "bd-s"))
    parts.append(_box(200, 30, 160, 60))
    parts.append(_text(280, 55, "G(s)"))
    parts.append(_text(280, 78, "x\u2032 = A x + B w", "bd-s"))
    parts.append(_line([(sx + 13, sy), (200, sy)], key=key))
    parts.append(_text(140, sy - 8, "A: w"))
    parts.append(_line([(360, sy), (520, sy), (520, 150), (410, 150)], key=key))
    parts.append(_text(440, sy - 8, "B: y = C x + D w"))
    parts.append(_box(250, 120, 160, 60, "bd-nl"))
    parts.append(_sector_sketch(262, 132, 40, 36))
    parts.append(_text(355, 146, "\u03c6(y)" + odd, "bd-s"))
    parts.append(_text(355, 166, "in [0, k]", "bd-s"))
    parts.append(_line([(250, 150), (sx, 150), (sx, sy + 13)], key=key))
    parts.append("</svg>")
    return "".join(parts)


def block_diagram(data: ReportData, key: str = "bd") -> str:
    """The diagram that fits the case's kind."""
    if data.contact is not None and data.design is not None:
        return impedance_diagram(data, key)
    return lure_diagram(data, key)
