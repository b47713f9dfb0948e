"""The Zames-Falb limit: a finite, exactly checked proof that no multiplier exists.

Duality test (Jönsson & Laiou 1996; Wang, Carrasco & Heath, IEEE TAC 2018; Zhang,
Carrasco & Heath, IEEE TAC 2022). Write ``g(jw) = 1/k + G(jw)`` and
``M(s) = 1 + q s - H(s)`` with ``||h||_1 < 1`` (``h >= 0`` unless ``phi`` is odd),
the class of :mod:`lurecert.criteria.zames_falb`. A multiplier certifies ``k`` only if
``Re[M(jw) g(jw)] > 0`` at every ``w``. Take frequencies ``w_i`` and weights
``lambda_i >= 0``, not all zero. Since ``H(jw) = Integral h(t) e^(-jwt) dt``,

    sum_i lambda_i Re[M(jw_i) g_i] = sum_i lambda_i Re g_i - q sum_i lambda_i w_i Im g_i
                                      - Integral h(t) phi(t) dt,
    phi(t) = sum_i lambda_i Re[g_i e^(-j w_i t)].

If ``sum_i lambda_i w_i Im g_i = 0`` and, for all real ``t``,

    p+(t) = sum_i lambda_i Re[g_i (e^(-j w_i t) - 1)] >= 0        (every class), and
    p-(t) = -sum_i lambda_i Re[g_i (e^(-j w_i t) + 1)] >= 0       (odd class, too),

then the left side is ``<= sum lambda Re g + ||h||_1 max(0, -min phi) <= 0`` for every
``h >= 0`` (``<= sum lambda Re g + ||h||_1 max |phi| <= 0`` for every sign-free ``h``),
for every ``q`` of either sign: no multiplier of the class, with or without the Popov
term, can certify ``k``. The equality is not an extra restriction: ``p+(0) = 0``, so
``p+ >= 0`` forces ``p+'(0) = sum lambda_i w_i Im g_i = 0``. Because ``Re M(jw) >=
1 - ||h||_1 > 0``, a multiplier at ``k' > k`` would also work at ``k``, so the proof at
``k`` holds for every ``k' >= k``.

With harmonic frequencies ``w_i = m_i w0`` (integers ``m_i``), ``p+-`` are trigonometric
polynomials in ``theta = w0 t``. The substitution ``u = tan(theta/2)``,
``e^(j m theta) = (1 + ju)^(2m) / (1 + u^2)^m``, turns ``(1 + u^2)^max(m) p+-`` into a
polynomial ``P(u)`` with rational coefficients when ``w0``, ``k``, the weights and the
loop are rational (``G(j m w0)`` is then a Gaussian rational, computed exactly). ``P >= 0``
on the real line (hence ``p >= 0`` on the whole period, by continuity) is decided exactly:
``P`` is factored over Q, every factor of odd multiplicity must have no real root (Sturm
sequence), and ``P`` must be positive at one point that is not a root. The weights are
made to satisfy the equality exactly from the exact ``Im g_i``. Floats only choose
``w0``, the harmonics and the weights; the claim rests on the exact check alone.

Uses only numpy, scipy and python-flint besides :mod:`lurecert.kernel.exact` (no solver), so the
check may be re-run from the stored data by a trusted verifier.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from flint import fmpq, fmpq_mat, fmpq_poly
from scipy.optimize import minimize, minimize_scalar

from lurecert.kernel import exact
from lurecert.model.lure import LureSystem

#: Relative steps above the float estimate of the limit tried in turn for the exact proof.
BACKOFFS_UP = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 5e-2)
#: Significant decimal digits of the stored limit (rounded up) and of ``w0``.
K_DIGITS = 7
W_DIGITS = 10
#: Default largest harmonic number of a frequency pair, and of a triple.
DEFAULT_MAX_HARMONIC = 7
DEFAULT_MAX_HARMONIC_TRIPLE = 4
#: Default number of log-spaced base frequencies ``w0`` of the coarse search.
DEFAULT_N_GRID = 240
#: Points of the convex weight segment tried for three frequencies.
N_SEGMENT = 11
#: Candidates refined locally after the coarse search.
N_REFINE = 6


# ----------------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class DualCheck:
    """Outcome of the exact dual test at one ``k``.

    Attributes
    ----------
    passed : bool
        Whether the test proves that no Zames-Falb multiplier of the class certifies ``k``
        (nor any larger ``k``).
    reason : str
        ``""`` when passed; otherwise the first condition that failed.
    k : Fraction
    odd : bool
        Whether the sign-free (odd) class was refuted (which includes the other one).
    """

    passed: bool
    reason: str
    k: Fraction
    odd: bool


@dataclass(frozen=True)
class ZamesFalbLimit:
    """The smallest ``k`` at which the dual test proves that no multiplier exists.

    Attributes
    ----------
    status : {"proven", "not-found"}
        ``"proven"`` only when the exact check passed at ``k_exact``.
    k : float or None
        ``k_exact`` rounded up to a float; ``None`` unless proven.
    k_exact : Fraction or None
        No Zames-Falb multiplier (of the odd class when ``odd``, else of the non-odd
        class; either with or without the Popov term) certifies any ``k >= k_exact``.
    odd : bool
    w0 : float or None
        Base frequency in rad/s (``w0_exact`` rounded to a float).
    w0_exact : Fraction or None
    harmonics : tuple of int
        The harmonic numbers ``m_i``: the frequencies are ``m_i w0``.
    weights : tuple of Fraction
        The weights ``lambda_i`` (exact, summing to 1).
    k_estimate : float or None
        The float optimum of the search for these frequencies (not proven).
    reason : str
        Why nothing was proven (``""`` when proven).
    solve_seconds : float
    """

    status: str
    k: float | None
    k_exact: Fraction | None
    odd: bool
    w0: float | None = None
    w0_exact: Fraction | None = None
    harmonics: tuple[int, ...] = ()
    weights: tuple[Fraction, ...] = ()
    k_estimate: float | None = None
    reason: str = ""
    solve_seconds: float = 0.0

    @property
    def proven(self) -> bool:
        return self.status == "proven"

    @property
    def frequencies(self) -> tuple[float, ...]:
        """``m_i w0`` in rad/s."""
        if self.w0_exact is None:
            return ()
        return tuple(float(m * self.w0_exact) for m in self.harmonics)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict: floats with their exact ``"p/q"`` strings beside them."""
        def s(x: Fraction | None) -> str | None:
            return None if x is None else (str(x.numerator) if x.denominator == 1
                                           else f"{x.numerator}/{x.denominator}")
        return {"status": self.status, "k": self.k, "k_exact": s(self.k_exact),
                "odd": self.odd, "w0": self.w0, "w0_exact": s(self.w0_exact),
                "harmonics": list(self.harmonics), "frequencies": list(self.frequencies),
                "weights": [float(w) for w in self.weights],
                "weights_exact": [s(w) for w in self.weights],
                "k_estimate": self.k_estimate, "reason": self.reason}


# ----------------------------------------------------------------------------
# Exact arithmetic
# ----------------------------------------------------------------------------


def _frac(x: fmpq) -> Fraction:
    return Fraction(int(x.p), int(x.q))


def _fq(x: Fraction | int) -> fmpq:
    x = Fraction(x)
    return fmpq(x.numerator, x.denominator)


def exact_frequency_response(lure: LureSystem, w: Fraction) -> tuple[Fraction, Fraction]:
    """``(Re, Im)`` of ``G(jw)`` exactly, for the exact rationals of the loop's floats.

    Solves ``(jwI - A)(xr + j xi) = B`` as the real system
    ``[[-A, -wI], [wI, -A]] [xr; xi] = [B; 0]`` over Q.
    """
    A, B = exact.rational_matrix(np.asarray(lure.A)), exact.rational_matrix(np.asarray(lure.B))
    C, D = exact.rational_matrix(np.asarray(lure.C)), exact.rational_matrix(np.asarray(lure.D))
    n = A.nrows()
    wq = _fq(w)
    big = fmpq_mat(2 * n, 2 * n)
    rhs = fmpq_mat(2 * n, 1)
    for i in range(n):
        for j in range(n):
            big[i, j] = -A[i, j]
            big[n + i, n + j] = -A[i, j]
        big[i, n + i] = -wq
        big[n + i, i] = wq
        rhs[i, 0] = B[i, 0]
    x = big.solve(rhs)
    re = D[0, 0] + sum((C[0, i] * x[i, 0] for i in range(n)), fmpq(0))
    im = sum((C[0, i] * x[n + i, 0] for i in range(n)), fmpq(0))
    return _frac(re), _frac(im)


def _cis_polys(m: int) -> tuple[fmpq_poly, fmpq_poly]:
    """Real and imaginary parts of ``(1 + ju)^(2m)``: ``(1 + u^2)^m (cos, sin)(m theta)``."""
    re, im = [0] * (2 * m + 1), [0] * (2 * m + 1)
    for r in range(2 * m + 1):
        c = math.comb(2 * m, r)
        if r % 2 == 0:
            re[r] = c * (-1) ** (r // 2)
        else:
            im[r] = c * (-1) ** ((r - 1) // 2)
    return fmpq_poly(re), fmpq_poly(im)


def _real_root_count(f: fmpq_poly) -> int:
    """Number of distinct real roots of a squarefree ``f`` (Sturm's theorem)."""
    if f.degree() <= 0:
        return 0
    seq = [f, f.derivative()]
    while seq[-1].degree() > 0:
        r = seq[-2] % seq[-1]
        if r.is_zero():
            break
        seq.append(-r)

    def changes(signs: list[int]) -> int:
        s = [x for x in signs if x != 0]
        return sum(1 for a, b in zip(s, s[1:], strict=False) if a != b)

    lead = [1 if p.leading_coefficient() > 0 else -1 for p in seq]
    at_minus = [lc * (-1) ** p.degree() for lc, p in zip(lead, seq, strict=True)]
    return changes(at_minus) - changes(lead)


def _nonnegative_on_reals(P: fmpq_poly) -> str:
    """``""`` when ``P(u) >= 0`` for every real ``u`` (decided exactly), else why not."""
    if P.is_zero():
        return ""
    _, factors = P.factor()
    for f, e in factors:
        if e % 2 == 1 and _real_root_count(f) > 0:
            return f"a factor of degree {f.degree()} has a real root of odd multiplicity"
    # No sign change on R: the sign at any non-root decides.
    for num in itertools.count():
        u = fmpq(num % 7, 1 + num // 7) if num else fmpq(0)
        v = P(u)
        if v != 0:
            return "" if v > 0 else "negative"
    raise AssertionError("unreachable")  # pragma: no cover


def _trig_polynomials(harmonics: Sequence[int], weights: Sequence[fmpq],
                      re_g: Sequence[fmpq], im_g: Sequence[fmpq]) -> tuple[fmpq_poly, fmpq_poly]:
    """``(1 + u^2)^M p+`` and ``(1 + u^2)^M p-`` as polynomials in ``u = tan(theta/2)``."""
    M = max(harmonics)
    one = fmpq_poly([1, 0, 1])
    full = one ** M
    Pp, Pm = fmpq_poly([0]), fmpq_poly([0])
    for m, lam, a, b in zip(harmonics, weights, re_g, im_g, strict=True):
        cr, ci = _cis_polys(m)
        rest = one ** (M - m)
        cos_p, sin_p = cr * rest, ci * rest  # (1 + u^2)^M cos(m theta), ... sin
        Pp += (cos_p - full) * (lam * a) + sin_p * (lam * b)
        Pm -= (cos_p + full) * (lam * a) + sin_p * (lam * b)
    return Pp, Pm


def check_dual(lure: LureSystem, *, k: Fraction, w0: Fraction, harmonics: Sequence[int],
               weights: Sequence[Fraction], odd: bool) -> DualCheck:
    """Decide exactly whether the dual test at ``k`` refutes every Zames-Falb multiplier.

    Parameters
    ----------
    lure : LureSystem
        The loop; its matrices are taken as the exact rationals of their floats.
    k : Fraction
        Sector (slope) bound, ``> 0``.
    w0 : Fraction
        Base frequency in rad/s, ``> 0``.
    harmonics : sequence of int
        Distinct positive harmonic numbers ``m_i`` (frequencies ``m_i w0``).
    weights : sequence of Fraction
        ``lambda_i >= 0``, not all zero; ``sum lambda_i m_i Im G(j m_i w0) = 0`` exactly.
    odd : bool
        Refute the sign-free (odd) class too (``p- >= 0`` as well).

    Returns
    -------
    DualCheck
    """
    k, w0 = Fraction(k), Fraction(w0)
    if not k > 0:
        raise ValueError(f"k={k!r} must be > 0")
    if not w0 > 0:
        raise ValueError(f"w0={w0!r} must be > 0")
    hs = list(harmonics)
    if (not hs or any(isinstance(m, bool) or not isinstance(m, int) or m < 1 for m in hs)
            or len(set(hs)) != len(hs)):
        raise ValueError(f"harmonics={harmonics!r} must be distinct positive integers")
    ws = [Fraction(x) for x in weights]
    if len(ws) != len(hs):
        raise ValueError(f"weights={weights!r} must have one entry per harmonic")
    if not isinstance(odd, bool):
        raise ValueError(f"odd={odd!r} must be True or False")

    def fail(why: str) -> DualCheck:
        return DualCheck(False, why, k, odd)

    if any(x < 0 for x in ws) or not any(x > 0 for x in ws):
        return fail("the weights must be >= 0 and not all zero")
    delta = 1 / k
    re_g, im_g = [], []
    for m in hs:
        try:
            re, im = exact_frequency_response(lure, m * w0)
        except ZeroDivisionError:  # (jwI - A) singular: G has a pole at this frequency
            return fail(f"G has a pole at the test frequency {float(m * w0)!r}")
        re_g.append(_fq(re + delta))
        im_g.append(_fq(im))
    lam = [_fq(x) for x in ws]
    popov = sum((lam[i] * hs[i] * im_g[i] for i in range(len(hs))), fmpq(0))
    if popov != 0:
        return fail("sum lambda_i m_i Im g_i != 0 (a Popov term or a small delay would "
                    "defeat the test)")
    Pp, Pm = _trig_polynomials(hs, lam, re_g, im_g)
    why = _nonnegative_on_reals(Pp)
    if why:
        return fail(f"p+(theta) >= 0 fails ({why})")
    if odd:
        why = _nonnegative_on_reals(Pm)
        if why:
            return fail(f"p-(theta) >= 0 fails ({why})")
    return DualCheck(True, "", k, odd)


# ----------------------------------------------------------------------------
# Float search (chooses w0, harmonics and weights; proves nothing)
# ----------------------------------------------------------------------------


def _pair_weights(m: Sequence[int], b: np.ndarray) -> np.ndarray | None:
    """Weights (summing to 1) of two frequencies with ``sum lambda m b = 0``, else None."""
    if not b[0] * b[1] < 0:
        return None
    lam = np.array([m[1] * abs(b[1]), m[0] * abs(b[0])])
    return lam / lam.sum()


def _delta_bounds(m: Sequence[int], lam: np.ndarray, G: np.ndarray, theta: np.ndarray,
                  odd: bool) -> np.ndarray:
    """Largest ``delta = 1/k`` with ``p+ >= 0`` (and ``p- >= 0``) on the ``theta`` grid.

    ``lam`` and ``G`` have shape ``(n, len(m))`` (one row per base frequency).
    """
    ma = np.asarray(m, dtype=float)[:, None]
    Cm, Sm = np.cos(ma * theta[None, :]), np.sin(ma * theta[None, :])
    LG = lam * G
    # Re[(x + jy)(cos - j sin - 1)] = x (cos - 1) + y sin
    Fp = LG.real @ (Cm - 1) + LG.imag @ Sm
    Wp = lam @ (1 - Cm)
    tiny = 1e-12

    def ratio_min(F: np.ndarray, W: np.ndarray) -> np.ndarray:
        ok = W > tiny
        d = np.where(ok, F / np.where(ok, W, 1.0), np.inf).min(axis=1)
        d[np.any(~ok & (F < -tiny), axis=1)] = -np.inf
        return d

    d = ratio_min(Fp, Wp)
    m2 = ma[:, 0] ** 2
    # theta -> 0: the ratio tends to -sum lam m^2 Re G / sum lam m^2
    d = np.minimum(d, -(lam * m2 * G.real).sum(axis=1) / (lam * m2).sum(axis=1))
    if odd:
        Fm = -(LG.real @ (Cm + 1) + LG.imag @ Sm)
        d = np.minimum(d, ratio_min(Fm, lam @ (1 + Cm)))
    return d


def _delta_bound(m: Sequence[int], lam: np.ndarray, G: np.ndarray, theta: np.ndarray,
                 odd: bool) -> float:
    """:func:`_delta_bounds` at one base frequency."""
    return float(_delta_bounds(m, lam[None, :], G[None, :], theta, odd)[0])


def _theta_grid(M: int, per: int) -> np.ndarray:
    K = per * M
    return 2 * np.pi * np.arange(1, K) / K


def _harmonic_sets(max_pair: int, max_triple: int) -> list[tuple[int, ...]]:
    sets: list[tuple[int, ...]] = [
        (a, b) for a in range(1, max_pair + 1) for b in range(a + 1, max_pair + 1)
        if math.gcd(a, b) == 1]
    sets += [t for t in itertools.combinations(range(1, max_triple + 1), 3)
             if math.gcd(*t) == 1]
    return sets


@dataclass(frozen=True)
class _Candidate:
    delta: float
    w0: float
    harmonics: tuple[int, ...]
    s: float  # position on the weight segment (triples); 0 for pairs
    pair_a: tuple[int, int] = (0, 1)
    pair_b: tuple[int, int] = (0, 1)


def _segment_ends(m: tuple[int, ...], b: np.ndarray) -> list[tuple[int, int]]:
    """Index pairs of a triple whose ``Im g`` have opposite signs (the segment's ends)."""
    return [(i, j) for i, j in itertools.combinations(range(len(m)), 2) if b[i] * b[j] < 0]


def _weights_on_segment(m: tuple[int, ...], b: np.ndarray, ends: tuple[tuple[int, int], ...],
                        s: float) -> np.ndarray:
    lam = np.zeros(len(m))
    for e, wgt in zip(ends, (1 - s, s), strict=True):
        i, j = e
        pw = _pair_weights((m[i], m[j]), b[[i, j]])
        assert pw is not None
        lam[i] += wgt * pw[0]
        lam[j] += wgt * pw[1]
    return lam


def _evaluate(lure: LureSystem, m: tuple[int, ...], w0: float, s: float | None,
              theta: np.ndarray, odd: bool) -> tuple[float, float, tuple, tuple]:
    """Best ``delta`` at ``w0`` for harmonics ``m`` (and segment position ``s``)."""
    G = lure.transfer(1j * w0 * np.asarray(m, dtype=float))
    b = G.imag
    if len(m) == 2:
        lam = _pair_weights(m, b)
        if lam is None:
            return -math.inf, 0.0, (0, 1), (0, 1)
        return _delta_bound(m, lam, G, theta, odd), 0.0, (0, 1), (0, 1)
    ends = _segment_ends(m, b)
    if len(ends) != 2:
        return -math.inf, 0.0, (0, 1), (0, 1)
    e = (ends[0], ends[1])
    ss = np.linspace(0, 1, N_SEGMENT) if s is None else np.array([s])
    best, best_s = -math.inf, 0.0
    for sv in ss:
        d = _delta_bound(m, _weights_on_segment(m, b, e, float(sv)), G, theta, odd)
        if d > best:
            best, best_s = d, float(sv)
    return best, best_s, e[0], e[1]


def _objective(delta: float) -> float:
    # minimised; finite so that the line searches stay well defined
    return -delta if math.isfinite(delta) else 1e300


def _frequency_range(lure: LureSystem) -> tuple[float, float]:
    ev = np.linalg.eigvals(np.asarray(lure.A))
    mags = np.abs(ev)
    mags = mags[mags > 0]
    if mags.size == 0:
        return 0.01, 100.0
    return float(mags.min()) / 20, float(mags.max()) * 5


# ----------------------------------------------------------------------------
# Exact certificate from a candidate
# ----------------------------------------------------------------------------


def _round_sig(x: float, digits: int, *, up: bool) -> Fraction:
    e = math.floor(math.log10(x)) - (digits - 1)
    scale = Fraction(10) ** e
    q = Fraction(x) / scale
    n = math.ceil(q) if up else math.floor(q)
    return n * scale


def _exact_weights(lure: LureSystem, cand: _Candidate, w0: Fraction) -> list[Fraction] | None:
    m = cand.harmonics
    im = [exact_frequency_response(lure, mi * w0)[1] for mi in m]

    def pair(i: int, j: int) -> tuple[Fraction, Fraction] | None:
        if not im[i] * im[j] < 0:
            return None
        li, lj = m[j] * abs(im[j]), m[i] * abs(im[i])
        return li / (li + lj), lj / (li + lj)

    lam = [Fraction(0)] * len(m)
    ends = [(0, 1)] if len(m) == 2 else [cand.pair_a, cand.pair_b]
    s = Fraction(cand.s).limit_denominator(1000)
    for e, wgt in zip(ends, [Fraction(1)] if len(m) == 2 else [1 - s, s], strict=True):
        pw = pair(*e)
        if pw is None:
            return None
        lam[e[0]] += wgt * pw[0]
        lam[e[1]] += wgt * pw[1]
    return lam


def zames_falb_limit(lure: LureSystem, *, odd: bool | None = None,
                     max_harmonic: int = DEFAULT_MAX_HARMONIC,
                     max_harmonic_triple: int = DEFAULT_MAX_HARMONIC_TRIPLE,
                     n_grid: int = DEFAULT_N_GRID,
                     w_range: tuple[float, float] | None = None) -> ZamesFalbLimit:
    """The smallest ``k`` at which the dual test proves that no Zames-Falb multiplier exists.

    Searches coprime frequency pairs ``(a w0, b w0)`` with ``a < b <= max_harmonic`` and
    triples with harmonics up to ``max_harmonic_triple`` over a log grid of ``w0`` (and,
    for triples, over the segment of admissible weights), refines the best candidates
    locally, then proves the bound exactly with :func:`check_dual` at ``k`` rounded up
    above the float estimate (relative steps :data:`BACKOFFS_UP`).

    Parameters
    ----------
    lure : LureSystem
    odd : bool, optional
        Refute the sign-free class (odd ``phi``); default ``lure.odd``.
    max_harmonic : int
        Largest harmonic number of a pair (>= 2).
    max_harmonic_triple : int
        Largest harmonic number of a triple (< 3: no triples).
    n_grid : int
        Number of base frequencies of the coarse search (>= 8).
    w_range : (float, float), optional
        Range of ``w0`` in rad/s; default from a twentieth of the slowest to five times
        the fastest eigenvalue magnitude of ``A``.

    Returns
    -------
    ZamesFalbLimit
        ``status = "proven"`` with ``k_exact`` only when the exact check passed.
    """
    if odd is not None and not isinstance(odd, bool):
        raise ValueError(f"odd={odd!r} must be True, False or None")
    for name, v, lo in (("max_harmonic", max_harmonic, 2),
                        ("max_harmonic_triple", max_harmonic_triple, 0),
                        ("n_grid", n_grid, 8)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo or v > 10_000:
            raise ValueError(f"{name}={v!r} must be an integer in [{lo}, 10000]")
    if max_harmonic > 40 or max_harmonic_triple > 12:
        raise ValueError(f"max_harmonic={max_harmonic!r} must be <= 40 and "
                         f"max_harmonic_triple={max_harmonic_triple!r} <= 12")
    if w_range is not None:
        if (not isinstance(w_range, tuple | list) or len(w_range) != 2
                or not all(isinstance(x, int | float) and math.isfinite(x) and x > 0
                           for x in w_range) or not w_range[0] < w_range[1]):
            raise ValueError(f"w_range={w_range!r} must be two increasing positive numbers")
    is_odd = lure.odd if odd is None else odd
    t0 = time.perf_counter()
    lo, hi = w_range if w_range is not None else _frequency_range(lure)
    grid = np.geomspace(lo, hi, n_grid)
    sets = _harmonic_sets(max_harmonic, max_harmonic_triple)
    M_all = max(max(s) for s in sets)
    # G at every m w0 once
    ms = np.arange(1, M_all + 1)
    Gtab = lure.transfer(1j * np.outer(grid, ms)).reshape(n_grid, M_all)

    cands: list[_Candidate] = []
    for m in sets:
        theta = _theta_grid(max(m), 192)
        G = Gtab[:, [mi - 1 for mi in m]]
        b = G.imag
        ma = np.asarray(m, dtype=float)
        if len(m) == 2:
            rows = np.nonzero(b[:, 0] * b[:, 1] < 0)[0]
            if rows.size == 0:
                continue
            lam = np.stack([ma[1] * np.abs(b[rows, 1]), ma[0] * np.abs(b[rows, 0])], axis=1)
            lam /= lam.sum(axis=1, keepdims=True)
            d = _delta_bounds(m, lam, G[rows], theta, is_odd)
            cands += [_Candidate(float(dv), float(grid[r]), m, 0.0)
                      for dv, r in zip(d, rows, strict=True) if dv > 0]
        else:
            for r in range(n_grid):
                ends = _segment_ends(m, b[r])
                if len(ends) != 2:
                    continue
                e = (ends[0], ends[1])
                lam = np.stack([_weights_on_segment(m, b[r], e, float(sv))
                                for sv in np.linspace(0, 1, N_SEGMENT)])
                d = _delta_bounds(m, lam, np.repeat(G[r][None, :], N_SEGMENT, axis=0), theta,
                                  is_odd)
                cands += [_Candidate(float(dv), float(grid[r]), m, float(sv), e[0], e[1])
                          for dv, sv in zip(d, np.linspace(0, 1, N_SEGMENT), strict=True)
                          if dv > 0]
    if not cands:
        return ZamesFalbLimit(status="not-found", k=None, k_exact=None, odd=is_odd,
                              reason="no frequency set refutes any k > 0",
                              solve_seconds=time.perf_counter() - t0)
    # The best few candidates with distinct (harmonics, w0 region), refined locally.
    cands.sort(key=lambda c: -c.delta)
    picked: list[_Candidate] = []
    for c in cands:
        if all(c.harmonics != p.harmonics or abs(math.log(c.w0 / p.w0)) > 0.1 for p in picked):
            picked.append(c)
        if len(picked) >= N_REFINE:
            break
    step = math.log(grid[1] / grid[0])
    refined: list[_Candidate] = []
    for c in picked:
        theta = _theta_grid(max(c.harmonics), 2048)
        x0 = math.log(c.w0)
        if len(c.harmonics) == 2:
            r = minimize_scalar(
                lambda x, m=c.harmonics, th=theta: _objective(
                    _evaluate(lure, m, math.exp(x), None, th, is_odd)[0]),
                bounds=(x0 - 1.5 * step, x0 + 1.5 * step), method="bounded",
                options={"xatol": 1e-10})
            w0 = math.exp(float(r.x))
            d, s, ea, eb = _evaluate(lure, c.harmonics, w0, None, theta, is_odd)
        else:
            def neg(v: np.ndarray, m: tuple[int, ...] = c.harmonics,
                    th: np.ndarray = theta) -> float:
                s_ = min(1.0, max(0.0, float(v[1])))
                return _objective(_evaluate(lure, m, math.exp(float(v[0])), s_, th, is_odd)[0])
            r = minimize(neg, np.array([x0, c.s]), method="Nelder-Mead",
                         options={"xatol": 1e-9, "fatol": 1e-14, "maxiter": 400})
            w0 = math.exp(float(r.x[0]))
            s_ = min(1.0, max(0.0, float(r.x[1])))
            d, s, ea, eb = _evaluate(lure, c.harmonics, w0, s_, theta, is_odd)
        if d > c.delta:
            refined.append(_Candidate(d, w0, c.harmonics, s, ea, eb))
        else:
            refined.append(c)
    refined.sort(key=lambda c: -c.delta)

    last = "no candidate verified exactly"
    best: ZamesFalbLimit | None = None
    for c in refined:
        k_est = 1.0 / c.delta
        if best is not None and best.k_exact is not None and k_est >= best.k_exact:
            continue
        w0q = _round_sig(c.w0, W_DIGITS, up=False)
        lam = _exact_weights(lure, c, w0q)
        if lam is None:
            last = "the rounded base frequency changed a sign of Im G"
            continue
        for b in BACKOFFS_UP:
            kq = _round_sig(k_est * (1 + b), K_DIGITS, up=True)
            if best is not None and best.k_exact is not None and kq >= best.k_exact:
                break
            chk = check_dual(lure, k=kq, w0=w0q, harmonics=c.harmonics, weights=lam,
                             odd=is_odd)
            if chk.passed:
                kf = float(kq)
                if Fraction(kf) < kq:
                    kf = math.nextafter(kf, math.inf)
                best = ZamesFalbLimit(status="proven", k=kf, k_exact=kq, odd=is_odd,
                                      w0=float(w0q), w0_exact=w0q, harmonics=c.harmonics,
                                      weights=tuple(lam), k_estimate=k_est)
                break
            last = chk.reason
    elapsed = time.perf_counter() - t0
    if best is not None:
        return ZamesFalbLimit(**{**best.__dict__, "solve_seconds": elapsed})
    return ZamesFalbLimit(status="not-found", k=None, k_exact=None, odd=is_odd,
                          k_estimate=1.0 / refined[0].delta, reason=last,
                          solve_seconds=elapsed)

__all__ = [
    "DualCheck",
    "ZamesFalbLimit",
    "check_dual",
    "exact_frequency_response",
    "zames_falb_limit",
]
