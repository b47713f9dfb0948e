"""A wider Zames-Falb multiplier search: a gridded LP picks the basis, the KYP LMI proves.

The default basis of :mod:`lurecert.criteria.zames_falb` has two real poles of order 2.
Resonant loops need kernels that look like delays (``h`` concentrated near some
``t = T``), which a long chain of one repeated pole represents: the terms
``(p/(s+p))^j``, ``j = 1..J``, have the nonnegative impulse responses
``p^j t^(j-1) e^(-pt)/(j-1)!`` (unit L1 norm, peak at ``t = (j-1)/p``), a
Laguerre-like family. These are exactly the basis terms the existing certificate schema
and verifier handle (``poles`` x ``order``), so no schema change is needed.

Steps:

1. **LP over a wide dictionary** (float, proves nothing): many poles geometric over
   the loop's bandwidth, chain orders up to ``order``, causal and anticausal, with the
   Popov term. At fixed ``k`` the condition ``Re[M(jw)(1/k + G(jw))] >= t |1/k + G(jw)|``
   on a dense frequency grid (log-spaced, plus points clustered at every lightly
   damped mode) is linear in the coefficients; ``maximise t`` is one HiGHS LP and the
   largest ``k`` with ``t > 0`` is found by bisection. The LP value is an estimate of
   the dictionary's optimum (the grid only relaxes it).
2. **Selection.** Within a budget of ``order`` terms per side (the KYP LMI then has at
   most ``n + 2 order`` states), two shapes are compared by their LP limits: one pole
   with a chain of ``order`` terms, and two poles with ``order // 2`` each (the best
   single pole at that order plus the best second one). The chain is then cut to the
   highest order the LP solution uses (at least 2).
3. **Proof.** :func:`lurecert.criteria.zames_falb.certify_zames_falb` with those poles
   and that order, given the LP: the LP's multiplier just below ``k_lp`` is proven first
   (``P`` from the KYP Riccati equation, :mod:`lurecert.criteria.riccati`), and the KYP
   LMI search with back-offs runs only when that needed a back-off above ``1e-3``; either
   way exact rational verification as for the default basis, so the certificate is
   checked by the existing ``zames-falb`` verifier unchanged. Its search is capped at the
   proven Zames-Falb limit of :mod:`lurecert.criteria.zf_dual` (passed as the
   ``hurwitz`` cap, which is not stored), since no certificate of the class can lie
   above it.

The result is the better of the default basis and the wide basis, so it is never below
the default result; it can never exceed the Zames-Falb limit of
:mod:`lurecert.criteria.zf_dual` (both are theorems about the same class).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import linprog

from lurecert.criteria.popov import CriterionResult
from lurecert.criteria.zf_dual import ZamesFalbLimit, zames_falb_limit
from lurecert.model.lure import HurwitzLimit, LureSystem, hurwitz_limit

#: Default largest number of basis terms per side (the KYP LMI has n + 2 x this states).
DEFAULT_MAX_TERMS = 16
#: Default number of candidate poles of the dictionary.
DEFAULT_N_CANDIDATES = 12
#: Relative bracket width of the LP bisection on ``k``.
LP_REL_TOL = 1e-3
#: Relative bracket width of the KYP bisection of the wide basis (each SDP is larger).
WIDE_REL_TOL = 1e-3
#: L1 margin of the LP (the KYP problem has its own, smaller one).
LP_L1_MARGIN = 1e-6
#: A pole is added only if it raises the LP limit by more than this (relative).
ADD_GAIN = 2e-3


@dataclass(frozen=True)
class LPEstimate:
    """The gridded LP's largest ``k`` for one dictionary (a float estimate, not proven).

    Attributes
    ----------
    k : float or None
        Largest ``k`` with a positive LP margin (``None``: none found; ``inf``: every
        ``k`` tried up to the cap).
    poles : tuple of float
    order : int
    causal, anticausal : ndarray
        Coefficients at ``k``, shape ``(len(poles), order)`` (read-only).
    q : float
    """

    k: float | None
    poles: tuple[float, ...]
    order: int
    causal: np.ndarray
    anticausal: np.ndarray
    q: float


def frequency_grid(lure: LureSystem, *, n: int = 1500) -> np.ndarray:
    """Log grid two decades beyond the modes, plus clusters at lightly damped modes."""
    ev = np.linalg.eigvals(np.asarray(lure.A))
    mags = np.abs(ev)
    mags = mags[mags > 0]
    lo, hi = (float(mags.min()) / 100, float(mags.max()) * 100) if mags.size else (1e-2, 1e2)
    pts = [np.geomspace(lo, hi, n)]
    for z in ev:
        if z.imag > 0 and abs(z.real) < 0.3 * abs(z):
            pts.append(z.imag + abs(z.real) * np.linspace(-15, 15, 121))
    w = np.unique(np.concatenate(pts))
    return w[w > 0]


def _terms(poles: Sequence[float], order: int, s: np.ndarray) -> np.ndarray:
    """``(p/(s+p))^j`` for every pole and ``j = 1..order``: shape ``(len(s), nb)``."""
    cols = []
    for p in poles:
        base = p / (s + p)
        acc = np.ones_like(s)
        for _ in range(order):
            acc = acc * base
            cols.append(acc)
    return np.stack(cols, axis=1)


class LPRoute:
    """The margin LP of one dictionary at variable ``k`` (dense, HiGHS)."""

    def __init__(self, lure: LureSystem, poles: Sequence[float], order: int, *, odd: bool,
                 use_q: bool, w: np.ndarray) -> None:
        self.poles, self.order, self.odd, self.use_q = tuple(poles), order, odd, use_q
        s = 1j * w
        self.w = w
        self._lure_transfer = lure.transfer
        self.G = lure.transfer(s)
        self.B = _terms(poles, order, s)
        self.nb = self.B.shape[1]

    def with_frequencies(self, extra: np.ndarray) -> LPRoute:
        """The same LP on its grid plus the frequencies ``extra`` (rad/s, positive)."""
        out = object.__new__(LPRoute)
        out.poles, out.order, out.odd, out.use_q = self.poles, self.order, self.odd, self.use_q
        ex = np.asarray(extra, dtype=float).ravel()
        ex = ex[np.isfinite(ex) & (ex > 0)]
        s = 1j * ex
        out.w = np.concatenate([self.w, ex])
        out.G = np.concatenate([self.G, self._lure_transfer(s)])
        out.B = np.vstack([self.B, _terms(self.poles, self.order, s)])
        out.nb = self.nb
        out._lure_transfer = self._lure_transfer
        return out

    def solve(self, k: float) -> tuple[float, np.ndarray, np.ndarray, float] | None:
        g = 1.0 / k + self.G
        rho = np.abs(g)
        Hc = np.real(self.B * g[:, None])            # Re[b(jw) g]
        Ha = np.real(np.conj(self.B) * g[:, None])   # Re[b(-jw) g]
        blocks = [Hc, Ha] if not self.odd else [Hc, -Hc, Ha, -Ha]
        cols = list(blocks)
        if self.use_q:
            cols.append((self.w * g.imag)[:, None])
        cols.append(rho[:, None])
        A_ub = np.hstack(cols)
        b_ub = g.real
        nvar = A_ub.shape[1]
        l1 = np.zeros(nvar)
        l1[: len(blocks) * self.nb] = 1.0
        A_ub = np.vstack([A_ub, l1])
        b_ub = np.concatenate([b_ub, [1.0 - LP_L1_MARGIN]])
        cost = np.zeros(nvar)
        cost[-1] = -1.0
        bounds = [(0.0, 1.0)] * (len(blocks) * self.nb)
        if self.use_q:
            bounds.append((0.0, None))
        bounds.append((None, 1.0))
        res = linprog(cost, A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
        if res.status != 0:
            return None
        x = res.x
        t = -float(res.fun)
        nb = self.nb
        if self.odd:
            c, a = x[:nb] - x[nb:2 * nb], x[2 * nb:3 * nb] - x[3 * nb:4 * nb]
        else:
            c, a = x[:nb], x[nb:2 * nb]
        q = float(x[len(blocks) * nb]) if self.use_q else 0.0
        return t, c, a, q

    def limit(self, k_top: float, k_bottom: float) -> LPEstimate:
        """Largest ``k`` in ``[k_bottom, k_top]`` with margin ``t > 0`` (bisection)."""

        def feasible(k: float) -> tuple[float, np.ndarray, np.ndarray, float] | None:
            r = self.solve(k)
            return r if r is not None and r[0] > 1e-9 else None

        def est(k: float | None, r: tuple | None) -> LPEstimate:
            z = np.zeros((len(self.poles), self.order))
            c, a, q = (z, z, 0.0) if r is None else (
                r[1].reshape(len(self.poles), self.order),
                r[2].reshape(len(self.poles), self.order), r[3])
            for arr in (c, a):
                arr.flags.writeable = False
            return LPEstimate(k=k, poles=self.poles, order=self.order, causal=c, anticausal=a,
                              q=q)

        top = feasible(k_top)
        if top is not None:
            return est(k_top if math.isfinite(k_top) else math.inf, top)
        lo, r_lo = k_bottom, feasible(k_bottom)
        if r_lo is None:
            return est(None, None)
        hi = k_top
        while hi / lo - 1 > LP_REL_TOL:
            mid = math.sqrt(lo * hi)
            r = feasible(mid)
            if r is not None:
                lo, r_lo = mid, r
            else:
                hi = mid
        return est(lo, r_lo)


def candidate_poles(lure: LureSystem, *, n: int = DEFAULT_N_CANDIDATES) -> tuple[float, ...]:
    """``n`` poles geometric from a tenth of the slowest to ten times the fastest mode.

    Rounded to 3 significant digits. A chain ``(p/(s+p))^j`` peaks at ``t = (j-1)/p``,
    so fast poles with long chains represent short delays, slow poles long ones.
    """
    mags = np.abs(np.linalg.eigvals(np.asarray(lure.A)))
    mags = mags[mags > 0]
    lo, hi = (float(mags.min()) / 10, float(mags.max()) * 10) if mags.size else (0.1, 10.0)
    return tuple(float(f"{p:.3g}") for p in np.geomspace(lo, hi, n))


@dataclass(frozen=True)
class WideSelection:
    """The basis chosen by the LP and the LP estimates behind the choice.

    Attributes
    ----------
    poles : tuple of float
    order : int
    k_lp : float or None
        The LP estimate of the chosen basis (not proven).
    """

    poles: tuple[float, ...]
    order: int
    k_lp: float | None


def select_basis(lure: LureSystem, *, odd: bool, popov: bool = True,
                 candidates: Sequence[float] | None = None, max_terms: int = DEFAULT_MAX_TERMS,
                 k_top: float, k_bottom: float) -> WideSelection:
    """Pick poles and a chain order by the gridded LP within ``max_terms`` terms per side.

    Two shapes are compared: one pole with a chain of ``max_terms`` (long delays), and
    two poles with chains of ``max_terms // 2`` each (the best single pole at that order,
    plus the best second pole). A chain of order ``J`` contains every lower order, so the
    LP value grows with ``J``; the order kept is the highest one the LP solution uses
    (at least 2). The LP bisection runs in ``[k_bottom, k_top]``.
    """
    use_q = popov and lure.strictly_proper
    cands = tuple(candidates) if candidates is not None else candidate_poles(lure)
    w = frequency_grid(lure)

    def lp(poles: Sequence[float], order: int) -> LPEstimate:
        return LPRoute(lure, poles, order, odd=odd, use_q=use_q, w=w).limit(k_top, k_bottom)

    def key(e: LPEstimate) -> float:
        return -math.inf if e.k is None else e.k

    options: list[LPEstimate] = []
    options.append(max((lp([p], max_terms) for p in cands), key=key))
    half = max_terms // 2
    if half >= 1 and len(cands) > 1:
        first = max((lp([p], half) for p in cands), key=key)
        if first.k is not None:
            second = max((lp([first.poles[0], p], half) for p in cands
                          if p != first.poles[0]), key=key)
            options.append(second if key(second) > key(first) * (1 + ADD_GAIN) else first)
    best = max(options, key=key)
    used = np.abs(best.causal) + np.abs(best.anticausal)
    tot = float(used.sum())
    j_max = min(2, best.order)
    if tot > 0:
        sig = np.nonzero(used.sum(axis=0) > 1e-3 * tot)[0]
        if sig.size:
            j_max = max(j_max, int(sig.max()) + 1)
    return WideSelection(poles=tuple(sorted(best.poles)), order=j_max, k_lp=best.k)


def gain_scale(lure: LureSystem) -> float:
    """``1 / max |G(jw)|`` over a coarse grid: the scale of interesting ``k``."""
    w = frequency_grid(lure, n=200)
    return 1.0 / float(np.max(np.abs(lure.transfer(1j * w))))


def search_wide_basis(
    lure: LureSystem,
    *,
    certify: Callable[..., CriterionResult],
    hurwitz: HurwitzLimit | None = None,
    case_info: Mapping[str, str] | None = None,
    poles: Sequence[float] | None = None,
    order: int = DEFAULT_MAX_TERMS,
    odd: bool | None = None,
    popov: bool = True,
    default: CriterionResult | None = None,
    limit: ZamesFalbLimit | None = None,
    rel_tol: float = WIDE_REL_TOL,
) -> CriterionResult:
    """Zames-Falb ``k_max`` over a wide basis, exactly verified; never below the default.

    The search of :func:`lurecert.criteria.zames_falb.certify_zames_falb_wide`, which
    hands in its prover (this module sits below the criterion's, so the import graph
    stays acyclic).

    Parameters
    ----------
    lure : LureSystem
    certify : callable
        The Zames-Falb prover, :func:`lurecert.criteria.zames_falb.certify_zames_falb`.
    hurwitz : HurwitzLimit, optional
    case_info : Mapping, optional
        As for :func:`~lurecert.criteria.zames_falb.certify_zames_falb`.
    poles : sequence of float, optional
        Candidate poles of the LP dictionary (rad/s); default :func:`candidate_poles`.
    order : int
        Largest number of basis terms per side (chain order of one pole; two poles
        get half each). The KYP LMI has ``n + 2 order`` states at most.
    odd : bool, optional
        Default ``lure.odd``.
    popov : bool
        Include the Popov term.
    default : CriterionResult, optional
        The default-basis result if already computed (else computed here).
    limit : ZamesFalbLimit, optional
        The dual-test limit if already computed (else computed here). A proven limit
        caps the searches: no multiplier of the class certifies a larger ``k``.
    rel_tol : float
        Relative bisection bracket of the KYP search.

    Returns
    -------
    CriterionResult
        The wide-basis result when it certifies a larger ``k`` than the default basis,
        else the default result. ``multiplier["basis"]`` is ``"wide"`` or ``"default"``,
        ``multiplier["k_lp"]`` the LP estimate of the wide basis (not proven) and
        ``multiplier["zames_falb_limit"]`` the proven limit (or ``None``).
    """
    if poles is not None and (isinstance(poles, str) or not isinstance(poles, Sequence)
                              or not poles or not all(
                                  isinstance(p, int | float) and not isinstance(p, bool)
                                  and math.isfinite(p) and p > 0 for p in poles)):
        raise ValueError(f"poles={poles!r} must be a non-empty sequence of positive numbers")
    if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= 64:
        raise ValueError(f"order={order!r} must be an integer in [1, 64]")
    if odd is not None and not isinstance(odd, bool):
        raise ValueError(f"odd={odd!r} must be True, False or None")
    if not isinstance(popov, bool):
        raise ValueError(f"popov={popov!r} must be True or False")
    if not (isinstance(rel_tol, float) and 0 < rel_tol < 0.5):
        raise ValueError(f"rel_tol={rel_tol!r} must be a float in (0, 0.5)")
    t0 = time.perf_counter()
    is_odd = lure.odd if odd is None else odd
    hl = hurwitz if hurwitz is not None else hurwitz_limit(lure)
    base = default if default is not None else certify(
        lure, hurwitz=hl, case_info=case_info, odd=is_odd, popov=popov)
    lim = limit if limit is not None else zames_falb_limit(lure, odd=is_odd)
    if lim.odd != is_odd and not lim.odd:
        raise ValueError("limit must be the odd-class limit for an odd search")
    # The proven limit (when there is one) caps the search; so does the Hurwitz limit.
    top = hl.k
    if lim.proven and lim.k is not None:
        top = min(top, lim.k)
    info: dict[str, Any] = {"zames_falb_limit": lim.k if lim.proven else None}
    if base.certified and base.unbounded:
        return _relabel(base, "default", info, t0)
    bottom = base.k_max if base.certified and base.k_max else 1e-3 * gain_scale(lure)
    if not math.isfinite(top):
        top = 1e6 * gain_scale(lure)
    if not top > bottom * (1 + rel_tol):
        return _relabel(base, "default", info, t0)
    sel = select_basis(lure, odd=is_odd, popov=popov, candidates=poles, max_terms=order,
                       k_top=top, k_bottom=bottom)
    info["k_lp"] = sel.k_lp
    if sel.k_lp is None or not sel.k_lp > bottom * (1 + rel_tol):
        return _relabel(base, "default", info, t0)
    # Search below the cap: a proven limit is an upper bound on every certificate of the
    # class, so using it as the top of the bisection loses nothing. (The cap is not stored
    # in the certificate; the exact check alone decides.)
    cap = HurwitzLimit(k=min(hl.k, top) if math.isfinite(top) else hl.k,
                       frequency=hl.frequency)
    lp = LPRoute(lure, sel.poles, sel.order, odd=is_odd, use_q=popov and lure.strictly_proper,
                 w=frequency_grid(lure))
    wide = certify(lure, hurwitz=cap, case_info=case_info, poles=list(sel.poles),
                   order=sel.order, odd=is_odd, popov=popov, rel_tol=rel_tol, lp=lp,
                   lp_k=sel.k_lp)
    if _better(wide, base):
        return _relabel(wide, "wide", info, t0)
    return _relabel(base, "default", info, t0)


def _better(r: CriterionResult, other: CriterionResult) -> bool:
    if not r.certified:
        return False
    if not other.certified:
        return True
    if r.unbounded or other.unbounded:
        return r.unbounded and not other.unbounded
    return r.k_max is not None and other.k_max is not None and r.k_max > other.k_max


def _relabel(r: CriterionResult, label: str, info: Mapping[str, Any],
             t0: float) -> CriterionResult:
    return CriterionResult(
        criterion=r.criterion, k_max=r.k_max, unbounded=r.unbounded,
        certificate=r.certificate, k_optimum=r.k_optimum, backoff=r.backoff,
        status=r.status, reason=r.reason, multiplier={**r.multiplier, "basis": label, **info},
        solve_seconds=time.perf_counter() - t0, extra=dict(r.extra))


__all__ = [
    "LPEstimate",
    "WideSelection",
    "candidate_poles",
    "search_wide_basis",
    "frequency_grid",
    "select_basis",
]
