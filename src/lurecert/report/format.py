"""Number formatting shared by the HTML and PDF reporters.

Both reporters format every number through these functions, so the page and
the PDF show the same digits. Sector bounds keep the 7 significant digits they
were certified with (see :data:`lurecert.criteria.popov.K_DIGITS`); they are
rounded down already, so printing them with ``%.7g`` loses nothing.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

_SUPERSCRIPT = str.maketrans(
    "-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079"
)


def num(x: float | None, digits: int = 4) -> str:
    """A float with ``digits`` significant digits; ``inf`` as the sign, ``None`` as a dash."""
    if x is None:
        return "\u2013"
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "\u221e" if x > 0 else "\u2212\u221e"
    if x == 0:
        return "0"
    s = f"{x:.{digits}g}"
    if "e" in s:
        mant, exp = s.split("e")
        s = f"{mant}\u00b710{str(int(exp)).translate(_SUPERSCRIPT)}"
    return s.replace("-", "\u2212")


def k_value(k: float | None, *, unbounded: bool = False) -> str:
    """A certified sector bound: all 7 stored digits, or ``\u221e`` when unbounded."""
    if unbounded:
        return "\u221e"
    return num(k, 7)


def ratio(x: float | None) -> str:
    """A margin ``k_max / k`` such as ``41.9\u00d7``."""
    if x is None:
        return "\u2013"
    if math.isinf(x):
        return "\u221e"
    return f"{num(x, 3)}\u00d7"


def complex_value(z: complex, digits: int = 4) -> str:
    """``a \u00b1 bj`` with ``digits`` significant digits on each part."""
    z = complex(z)
    re_, im_ = z.real, z.imag
    scale = max(abs(re_), abs(im_), 1e-300)
    # Imaginary parts at rounding level are shown as real poles.
    if abs(im_) <= 1e-12 * scale:
        return num(re_, digits)
    if abs(re_) <= 1e-12 * scale:
        re_s = "0"
    else:
        re_s = num(re_, digits)
    sign = "+" if im_ > 0 else "\u2212"
    return f"{re_s} {sign} {num(abs(im_), digits)}j"


def sorted_poles(poles: Iterable[complex]) -> list[complex]:
    """Poles sorted by real part, then by imaginary part (conjugates together)."""
    arr = [complex(z) for z in poles]
    return sorted(arr, key=lambda z: (round(z.real, 12), -z.imag))


#: Parts of an eigenvalue below this times the largest modulus are shown as 0: far below
#: the display precision, and where the eigenvalue solver leaves its noise (a rigid-body
#: or repeated mode comes out as ``0 +- 1e-7j``).
POLE_RESOLUTION = 1e-6


def signed_offset(symbol: str, value: float, digits: int = 4) -> str:
    """``y \u2212 0.05`` or ``y + 0.05`` (never a double minus); ``y`` when ``value`` is 0."""
    if value == 0:
        return symbol
    sign = "\u2212" if value > 0 else "+"
    return f"{symbol} {sign} {num(abs(value), digits)}"


def pole_list(poles: Iterable[complex], digits: int = 4) -> list[str]:
    """Formatted poles, one per conjugate pair (``a \u00b1 bj``) or real pole.

    Parts below :data:`POLE_RESOLUTION` times the largest pole modulus are rounding
    noise of the eigenvalue solver and are shown as 0 (e.g. a rigid-body mode).
    """
    out: list[str] = []
    ps = sorted_poles(poles)
    tiny = POLE_RESOLUTION * max([abs(z) for z in ps] + [1e-300])
    ps = sorted_poles(complex(0.0 if abs(z.real) <= tiny else z.real,
                              0.0 if abs(z.imag) <= tiny else z.imag) for z in ps)
    for z in ps:
        scale = max(abs(z.real), abs(z.imag), 1e-300)
        if z.imag < -1e-12 * scale:
            continue  # the conjugate of a pole already listed
        if abs(z.imag) <= 1e-12 * scale:
            out.append(num(z.real, digits))
        else:
            out.append(f"{num(z.real, digits)} \u00b1 {num(z.imag, digits)}j")
    return out


def matrix(values: np.ndarray, digits: int = 4) -> list[list[str]]:
    """A 2-d array as rows of formatted entries."""
    arr = np.atleast_2d(np.asarray(values, dtype=float))
    return [[num(float(v), digits) for v in row] for row in arr]


def seconds(x: float) -> str:
    """A duration such as ``0.42 s``."""
    return f"{num(x, 2)} s"
