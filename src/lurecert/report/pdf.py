"""The PDF reporter: A4, typeset with the ``typst`` package (no system libraries).

The typst template (``templates/report.typ``) reads the report view as JSON
through ``sys.inputs``, so strings from the case file are data, never typst
markup. Figures are embedded as SVG (vector). Only typst's embedded fonts are
used, so the PDF does not depend on the fonts of the machine.
"""

from __future__ import annotations

import datetime as _dt
import json
from importlib.resources import files

import typst

from lurecert.report.data import ReportData
from lurecert.report.diagram import block_diagram
from lurecert.report.figures import SvgFigure, report_figures
from lurecert.report.view import report_view

_TEMPLATES = files("lurecert.report") / "templates"


def typst_source() -> str:
    """The typst template text."""
    return (_TEMPLATES / "report.typ").read_text(encoding="utf-8")


def render_pdf(data: ReportData, figures: tuple[SvgFigure, ...] | None = None) -> bytes:
    """Typeset the report as a PDF.

    Parameters
    ----------
    data : ReportData
    figures : tuple of SvgFigure, optional
        Already rendered figures (default: render them from ``data``).

    Returns
    -------
    bytes
        The PDF document.

    Raises
    ------
    RuntimeError
        If typst fails; the message carries typst's diagnostics.
    """
    figs = report_figures(data) if figures is None else figures
    view = report_view(data, figs)
    view["figures"]["diagram"] = {
        "caption": "Block diagram of the loop; the criteria use G(s) from A to B.",
        "svg": block_diagram(data, key="pdfbd"),
    }
    created = data.provenance.created.astimezone(_dt.UTC)
    try:
        pdf = bytes(typst.compile(
            typst_source().encode("utf-8"),
            format="pdf",
            sys_inputs={"data": json.dumps(view, ensure_ascii=False, allow_nan=False)},
            ignore_system_fonts=True,
            timestamp=int(created.timestamp()),
        ))
    except Exception as exc:  # typst raises its own error types with diagnostics
        raise RuntimeError(f"typst: {' '.join(str(exc).split())}") from exc
    return quiet_mark_info(pdf)


#: typst writes ``/MarkInfo << /Marked true /Suspects false >>``: valid PDF, but
#: poppler's ``pdfinfo`` (up to at least 22.x) then prints "Syntax Error: Suspects object
#: is wrong type (boolean)", since it takes only ``true`` for a boolean there.
_SUSPECTS = b"/Suspects false"


def quiet_mark_info(pdf: bytes) -> bytes:
    """Blank ``/Suspects false`` (the default value) in place, so poppler reads the PDF
    without a syntax error; same length, so every cross-reference offset stays valid."""
    return pdf.replace(_SUSPECTS, b" " * len(_SUSPECTS))
