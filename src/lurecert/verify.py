"""Independent exact re-check of certificate files (``lurecert verify``).

A certificate file is a claim. :func:`verify_certificate` rebuilds every object
of the proof from the file alone and decides it over the rationals (or in validated
interval arithmetic), without the solver and without trusting anything the file says
about itself (``verification.status``, margins, back-off and solver status are ignored):

1. the schema (:func:`validate_certificate`): a malformed document raises
   :class:`~lurecert.errors.VerificationError` naming the field;
2. internal consistency: exact values must round to the stored floats beside them;
3. with a case: the closed loop rebuilt from the case must equal the certificate's
   matrices bit for bit, and the case file's SHA-256 must match;
4. the certificate kind's own conditions, by its verifier in :mod:`lurecert.trusted`,
   found through :mod:`lurecert.registry`.

Any failure of 2-4 gives a failing :class:`VerifyOutcome` whose ``reason`` is
the first condition that failed; nothing raises past a malformed field.

This module and everything it imports are the trusted kernel: no solver, no plotting
(``tests/test_layering.py`` checks it in a fresh interpreter).
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import types
from collections.abc import Mapping
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from lurecert import registry
from lurecert.errors import VerificationError, one_line_message
from lurecert.trusted.schema import (
    KNOWN_VERSIONS,
    CheckFailed,
    ExactSystem,
    Sector,
    VerifyOutcome,
    _rational,
    read_lyapunov,
    read_rational_parameter,
    read_sector,
    read_system,
)
from lurecert.trusted.schema import validate_certificate as _validate

if TYPE_CHECKING:
    from lurecert.case import Case

#: JSON integers longer than this are not converted (Python refuses beyond 4300 digits).
MAX_INT_DIGITS = 1000


def validate_certificate(doc: Any) -> None:
    """Check the kind-independent schema of a certificate document.

    Raises
    ------
    VerificationError
        Naming the first malformed or missing field.
    """
    _validate(doc, kinds=registry.certificate_kinds)
    registry.validate_schema(doc)


def load_certificate(path: str | Path) -> dict[str, Any]:
    """Read a certificate file and validate its schema.

    Parameters
    ----------
    path : str or Path
        A JSON certificate file.

    Returns
    -------
    dict
        The document.

    Raises
    ------
    VerificationError
        If the file cannot be read, is not JSON (NaN and Infinity are not JSON)
        or is malformed; the one-line message names the field.
    """
    p = Path(path)
    try:
        text = _read_text(p)
    except OSError as exc:
        raise VerificationError(f"{p}: cannot read the certificate ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise VerificationError(f"{p}: not UTF-8 text") from None

    def no_constants(name: str) -> float:
        raise VerificationError(f"{p}: {name} is not a valid JSON number")

    try:
        doc = json.loads(text, parse_constant=no_constants, parse_int=_bounded_int)
    except json.JSONDecodeError as exc:
        raise VerificationError(f"{p}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except RecursionError:
        raise VerificationError(f"{p}: JSON nested too deeply") from None
    validate_certificate(doc)
    return doc


#: The largest decompressed size of a ``.json.gz`` / ``.json.xz`` certificate.
MAX_DECOMPRESSED = 256 * 2**20


def _read_text(p: Path) -> str:
    """The file's text; ``.gz`` and ``.xz`` files are decompressed (size-bounded)."""
    import gzip
    import lzma
    import zlib

    if p.suffix not in (".gz", ".xz"):
        return p.read_text(encoding="utf-8")
    raw = p.read_bytes()
    try:
        if p.suffix == ".xz":
            dx: Any = lzma.LZMADecompressor(format=lzma.FORMAT_XZ)
            data = dx.decompress(raw, max_length=MAX_DECOMPRESSED + 1)
            done = dx.eof and not dx.unused_data
        else:
            dz = zlib.decompressobj(wbits=16 + zlib.MAX_WBITS)
            data = dz.decompress(raw, MAX_DECOMPRESSED + 1)
            done = dz.eof and not dz.unused_data
    except (lzma.LZMAError, zlib.error, gzip.BadGzipFile, EOFError):
        raise VerificationError(f"{p}: not a valid {p.suffix[1:]} file") from None
    if len(data) > MAX_DECOMPRESSED:
        raise VerificationError(f"{p}: decompresses to more than {MAX_DECOMPRESSED} bytes")
    if not done:
        raise VerificationError(f"{p}: truncated or trailing data in the {p.suffix[1:]} file")
    return data.decode("utf-8")


class _HugeInt:
    """Stands in for a JSON integer too long to convert; the field reader names it."""

    def __init__(self, digits: int) -> None:
        self.digits = digits

    def __repr__(self) -> str:
        return f"<an integer of {self.digits} digits>"


def _bounded_int(text: str) -> int | _HugeInt:
    if len(text) > MAX_INT_DIGITS:
        return _HugeInt(len(text.lstrip("-")))
    return int(text)


def verify_certificate(doc: Mapping[str, Any], *, case: Case | None = None) -> VerifyOutcome:
    """Re-check a certificate document exactly, from the document alone.

    Parameters
    ----------
    doc : Mapping
        A certificate document (e.g. from :func:`load_certificate`).
    case : Case, optional
        The case the certificate must be about: its closed loop
        (:func:`lurecert.lure.assemble`) must equal the certificate's
        matrices bit for bit, and its SHA-256 must match the certificate's.

    Returns
    -------
    VerifyOutcome
        ``passed`` only when every condition held exactly.

    Raises
    ------
    VerificationError
        If the document is malformed (the message names the field).
    CaseError
        If ``case`` cannot be assembled.
    """
    if case is not None and not hasattr(case, "sha256"):
        raise TypeError(f"case={type(case).__name__} must be a loaded Case")
    validate_certificate(doc)
    criterion = str(doc["criterion"])
    verifier = registry.get_verifier(criterion)
    sector: Sector | None = None
    try:
        if isinstance(doc.get("sector"), Mapping):
            sector = read_sector(doc)
        if case is not None:
            _check_case(doc, case)
    except CheckFailed as exc:
        k = None
        with contextlib.suppress(VerificationError, KeyError, TypeError):
            k = _rational(doc["sector"]["upper_exact"], "sector.upper_exact")
        unit = str(doc.get("sector", {}).get("unit", "")) if isinstance(doc.get("sector"),
                                                                       Mapping) else ""
        return VerifyOutcome(False, criterion, k, unit, str(exc))
    k0 = None if sector is None else sector.k
    unit0 = "" if sector is None else sector.unit
    try:
        out = verifier(doc)
    except CheckFailed as exc:  # a verifier that lets its failure escape still fails
        return VerifyOutcome(False, criterion, k0, unit0, str(exc))
    except (OverflowError, ZeroDivisionError, MemoryError, RecursionError) as exc:
        # Not proven is the sound answer when the exact arithmetic cannot complete.
        why = one_line_message(exc, empty="arithmetic failure")
        return VerifyOutcome(False, criterion, k0, unit0,
                             f"the exact check could not complete ({why}); not verified")
    if out.passed and sector is not None and (out.k != sector.k or out.lower != sector.lower):
        # a verifier must check the claim, not another one
        return VerifyOutcome(False, criterion, sector.k, sector.unit,
                             f"the {criterion} verifier checked another sector than the stored one")
    return out


def _check_case(doc: Mapping[str, Any], case: Case) -> None:
    from lurecert.lure import assemble

    sha = doc["case"].get("sha256")
    if not (isinstance(doc.get("system"), Mapping) and "A" in doc["system"]):
        # kinds without one closed loop (e.g. a box of plants) are tied by the case hash
        _check_sha(sha, case)
        return
    lure = assemble(case).lure
    sysx = read_system(doc)
    for name in ("A", "B", "C", "D"):
        mine = np.ascontiguousarray(getattr(sysx, name), dtype=np.float64)
        theirs = np.ascontiguousarray(getattr(lure, name), dtype=np.float64)
        if mine.shape != theirs.shape:
            raise CheckFailed(f"certificate is for another system ({name} is "
                              f"{mine.shape[0]}x{mine.shape[1]}, the case gives "
                              f"{theirs.shape[0]}x{theirs.shape[1]})")
        if mine.tobytes() != theirs.tobytes():
            i, j = _first_difference(mine, theirs)
            raise CheckFailed(f"certificate is for another system ({name}[{i}][{j}] = "
                              f"{float(mine[i, j])!r}, the case gives {float(theirs[i, j])!r})")
    odd = doc["system"].get("odd", False)
    if bool(odd) != lure.odd:
        # an odd-only multiplier (sign-free Zames-Falb) proves nothing for a non-odd phi
        raise CheckFailed(f"certificate is for another system (odd = {str(bool(odd)).lower()}, "
                          f"the case gives odd = {str(lure.odd).lower()})")
    where = doc.get("sector") if isinstance(doc.get("sector"), Mapping) else doc.get("contact", {})
    unit = str(where.get("unit", "")) if isinstance(where, Mapping) else ""
    if unit != lure.unit:
        raise CheckFailed(f"certificate is for another system (unit {unit!r}, the case "
                          f"gives {lure.unit!r})")
    lower = getattr(case, "lower", 0.0) or 0.0
    sector = doc.get("sector")
    if isinstance(sector, Mapping) and "lower" in sector and float(sector["lower"]) != lower:
        raise CheckFailed(f"certificate is for another sector (lower bound {sector['lower']!r}, "
                          f"the case gives {lower!r})")
    _check_sha(sha, case)


def _check_sha(sha: Any, case: Case) -> None:
    if sha is None:
        raise CheckFailed("the certificate records no case sha256, so it cannot be tied to "
                          "the case file")
    if sha != case.sha256:
        raise CheckFailed(f"case file changed since the certificate was made (sha256 "
                          f"{sha[:12]}... in the certificate, {case.sha256[:12]}... now)")


def _first_difference(a: np.ndarray, b: np.ndarray) -> tuple[int, int]:
    ab, bb = a.view(np.uint64), b.view(np.uint64)
    idx = np.argwhere(ab != bb)
    return int(idx[0][0]), int(idx[0][1])


def format_k(k: Fraction | None, *, digits: int = 10, up: bool = False) -> str:
    """``k`` for display, rounded *down* to ``digits`` significant digits (``inf`` if None).

    Rounding down keeps a displayed upper bound within what was proven; ``up=True``
    rounds up instead (for a sector's lower bound).
    """
    if k is None:
        return "inf"
    if k == 0:
        return "0"
    if k < 0:
        return "-" + format_k(-k, digits=digits, up=not up)
    e = math.floor(math.log10(k.numerator) - math.log10(k.denominator))
    # fix a possible off-by-one in the float logarithms
    while Fraction(10) ** e > k:
        e -= 1
    while Fraction(10) ** (e + 1) <= k:
        e += 1
    shift = digits - 1 - e
    scaled = k * Fraction(10) ** shift
    m = scaled.numerator // scaled.denominator
    if up and m * scaled.denominator != scaled.numerator:
        m += 1
    if shift <= 0:
        return str(m * 10 ** (-shift))
    s = str(m).rjust(shift + 1, "0")
    whole, frac = s[:-shift], s[-shift:].rstrip("0")
    return whole if not frac else f"{whole}.{frac}"


class _CallableModule(types.ModuleType):
    """Makes ``lurecert.verify(...)`` the API function while ``lurecert.verify`` stays this
    module (``import lurecert.verify`` and ``from lurecert.verify import ...`` work)."""

    def __call__(self, certificate: Any, *, case: Any = None) -> VerifyOutcome:
        from lurecert.api import verify

        return verify(certificate, case=case)


sys.modules[__name__].__class__ = _CallableModule


__all__ = [
    "KNOWN_VERSIONS",
    "CheckFailed",
    "ExactSystem",
    "Sector",
    "VerifyOutcome",
    "format_k",
    "load_certificate",
    "read_lyapunov",
    "read_rational_parameter",
    "read_sector",
    "read_system",
    "validate_certificate",
    "verify_certificate",
]
