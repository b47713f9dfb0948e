"""The Zames-Falb limit (dual test) against known limits and an independent primal LP."""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from flint import fmpq_poly
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from lurecert.criteria.zames_falb import certify_zames_falb
from lurecert.criteria.zf_dual import (
    _real_root_count,
    check_dual,
    exact_frequency_response,
    zames_falb_limit,
)
from lurecert.model.case import load_case, parse_case
from lurecert.model.lure import LureSystem, assemble

CASES = Path(__file__).resolve().parent.parent / "cases"


def tf_lure(num: list[float], den: list[float], *, odd: bool = False) -> LureSystem:
    c = parse_case(f'name = "t"\n[lure]\nnum = {list(map(float, num))}\n'
                   f'den = {list(map(float, den))}\n')
    return LureSystem(A=c.A, B=c.B, C=c.C, D=c.D, odd=odd)


#: The two-resonance plant of the Fitts type, stable for every constant gain.
FITTS = tf_lure([1.0, 0.0, 0.0], list(np.polymul([1, 0.2, 0.82], [1, 0.2, 1.22])))


@pytest.fixture(scope="module")
def fitts_limit():
    return zames_falb_limit(FITTS, odd=False, n_grid=120)


@pytest.fixture(scope="module")
def fitts_limit_odd():
    return zames_falb_limit(FITTS, odd=True, n_grid=120)


# ----------------------------------------------------------------------------
# Known limits
# ----------------------------------------------------------------------------


def test_third_order_limit_is_the_known_eight():
    """G = 1/(s+1)^3: Popov proves every k < 8 and the linear loop is unstable beyond the
    Hurwitz limit 8 (both classical), so the Zames-Falb limit of the class is exactly 8.
    The dual test must not go below 8 and should get close to it."""
    res = zames_falb_limit(tf_lure([1.0], [1.0, 3.0, 3.0, 1.0]), n_grid=120)
    assert res.proven
    assert res.k_exact is not None and res.k_exact >= 8
    assert res.k_exact <= Fraction(8) * (1 + Fraction(1, 10_000))


def test_limit_is_never_below_a_certified_multiplier(fitts_limit, fitts_limit_odd):
    """Soundness: an exactly verified Zames-Falb certificate at k forbids a proof at k."""
    for lim, odd in ((fitts_limit, False), (fitts_limit_odd, True)):
        cert = certify_zames_falb(FITTS, odd=odd)
        assert cert.certified and cert.k_max is not None
        assert lim.proven and lim.k is not None
        assert lim.k > cert.k_max
    # the odd class is larger, so its limit cannot be smaller
    assert fitts_limit_odd.k >= fitts_limit.k


def _piecewise_constant_lp(lure: LureSystem, k: float, *, odd: bool,
                           extra_w: tuple[float, ...]) -> float:
    """Margin of an independent primal LP over the Zames-Falb class.

    ``h`` piecewise constant on bins of 0.1 s over [-12, 12] s (``h >= 0`` unless odd),
    ``M = 1 + qs - H``, ``sum |masses| <= 1``, on a frequency grid that contains the
    dual test's frequencies. Returns the largest ``t`` with
    ``Re[M(jw)(1/k + G(jw))] >= t |1/k + G(jw)|`` on the grid.
    """
    w = np.unique(np.concatenate([np.geomspace(0.02, 30.0, 400), extra_w]))
    g = 1.0 / k + lure.transfer(1j * w)
    dt = 0.1
    starts = np.arange(-12.0, 12.0, dt)
    # bin of unit mass: (1/dt) Integral_{t0}^{t0+dt} e^{-jwt} dt
    E = np.exp(-1j * np.outer(w, starts)) * (1 - np.exp(-1j * w * dt))[:, None] / (
        1j * w * dt)[:, None]
    Hg = np.real(E * g[:, None])
    cols = [Hg, -Hg] if odd else [Hg]
    A = np.hstack(cols + [(w * g.imag)[:, None], np.abs(g)[:, None]])
    nm = len(cols) * starts.size
    l1 = np.zeros(A.shape[1])
    l1[:nm] = 1.0
    A = np.vstack([A, l1])
    b = np.concatenate([g.real, [1.0]])
    cost = np.zeros(A.shape[1])
    cost[-1] = -1.0
    bounds = [(0, 1)] * nm + [(0, None), (None, 1)]
    res = linprog(cost, A_ub=A, b_ub=b, bounds=bounds, method="highs")
    assert res.status == 0
    return -float(res.fun)


@pytest.mark.parametrize("odd", [False, True])
def test_limit_against_an_independent_primal_lp(odd, fitts_limit, fitts_limit_odd):
    """Weak duality and tightness on the Fitts-type plant: a primal LP over piecewise-
    constant kernels (no rational basis, no KYP, no trigonometric polynomial) cannot
    satisfy the condition at the dual's frequencies above the limit, and does so a few
    per cent below it (issue figures: about 1.02, and 2.24 odd)."""
    lim = fitts_limit_odd if odd else fitts_limit
    assert lim.proven and lim.k is not None
    assert lim.k == pytest.approx(2.24 if odd else 1.02, rel=0.02)
    freqs = lim.frequencies
    assert _piecewise_constant_lp(FITTS, lim.k * 1.01, odd=odd, extra_w=freqs) <= 1e-7
    assert _piecewise_constant_lp(FITTS, lim.k * 0.96, odd=odd, extra_w=freqs) > 0


# ----------------------------------------------------------------------------
# The exact check
# ----------------------------------------------------------------------------


def test_exact_check_is_sharp_and_rejects_tampering(fitts_limit):
    lim = fitts_limit
    kw = {"w0": lim.w0_exact, "harmonics": lim.harmonics, "weights": lim.weights,
          "odd": False}
    assert check_dual(FITTS, k=lim.k_exact, **kw).passed
    # a larger k is refuted as well (monotone), a smaller one is not by this witness
    assert check_dual(FITTS, k=lim.k_exact * 2, **kw).passed
    low = check_dual(FITTS, k=lim.k_exact * Fraction(99, 100), **kw)
    assert not low.passed and "p+" in low.reason
    # weights off the exact balance sum lambda m Im g = 0: rejected
    w = list(lim.weights)
    w[0] += Fraction(1, 10**12)
    bad = check_dual(FITTS, k=lim.k_exact, **{**kw, "weights": w})
    assert not bad.passed and "Popov" in bad.reason
    # a shifted frequency breaks the balance too
    shifted = check_dual(FITTS, k=lim.k_exact, **{**kw, "w0": lim.w0_exact * Fraction(1001,
                                                                                     1000)})
    assert not shifted.passed
    # the non-odd witness does not refute the larger odd class at the same k
    assert not check_dual(FITTS, k=lim.k_exact, **{**kw, "odd": True}).passed
    neg = check_dual(FITTS, k=lim.k_exact, **{**kw, "weights": [-x for x in lim.weights]})
    assert not neg.passed


def test_exact_frequency_response_matches_floats():
    lure = tf_lure([1.0, -2.0, 3.0], [1.0, 4.0, 6.0, 4.0, 1.0])
    for w in (Fraction(1, 3), Fraction(7, 2), Fraction(40)):
        re, im = exact_frequency_response(lure, w)
        g = lure.transfer(1j * float(w))[0]
        assert float(re) == pytest.approx(g.real, rel=1e-12, abs=1e-14)
        assert float(im) == pytest.approx(g.imag, rel=1e-12, abs=1e-14)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(-9, 9), min_size=1, max_size=7))
def test_sturm_count_matches_numpy(roots):
    """A product of (u - r) over distinct integers and an irreducible quadratic."""
    rs = sorted(set(roots))
    p = fmpq_poly([1, 0, 3])  # u^2 + 3: no real root
    for r in rs:
        p *= fmpq_poly([-r, 1])
    assert _real_root_count(p) == len(rs)


def test_paper_case_limit_is_above_the_certificate():
    asm = assemble(load_case(CASES / "irb2000_joint1.toml"))
    lim = zames_falb_limit(asm.lure, n_grid=120)
    assert lim.proven and lim.k is not None
    # README: certified Zames-Falb 1067.732; Hurwitz limit 1691.5
    assert 1067.732 < lim.k < 1691.5
    doc = lim.to_json()
    assert doc["status"] == "proven" and Fraction(doc["k_exact"]) == lim.k_exact
    assert math.isclose(sum(doc["weights"]), 1.0)


def test_second_order_loop_has_no_limit():
    """1/(s^2 + s + 1): Popov proves every k, so no dual proof may exist."""
    res = zames_falb_limit(tf_lure([1.0], [1.0, 1.0, 1.0]), n_grid=60)
    assert not res.proven and res.k is None and res.reason


@pytest.mark.parametrize(("kw", "match"), [
    ({"odd": 1}, "odd"), ({"max_harmonic": 1}, "max_harmonic"),
    ({"n_grid": 3}, "n_grid"), ({"w_range": (2.0, 1.0)}, "w_range"),
    ({"max_harmonic": 41}, "max_harmonic")])
def test_limit_validates_options(kw, match):
    with pytest.raises(ValueError, match=match):
        zames_falb_limit(FITTS, **kw)


def test_check_validates_arguments():
    with pytest.raises(ValueError, match="k="):
        check_dual(FITTS, k=Fraction(0), w0=Fraction(1), harmonics=(1, 2),
                   weights=(Fraction(1), Fraction(1)), odd=False)
    with pytest.raises(ValueError, match="harmonics"):
        check_dual(FITTS, k=Fraction(1), w0=Fraction(1), harmonics=(1, 1),
                   weights=(Fraction(1), Fraction(1)), odd=False)
    with pytest.raises(ValueError, match="weights"):
        check_dual(FITTS, k=Fraction(1), w0=Fraction(1), harmonics=(1, 2),
                   weights=(Fraction(1),), odd=False)


def test_check_rejects_a_frequency_at_a_pole():
    osc = tf_lure([1.0], [1.0, 0.0, 4.0])  # poles at +-2j
    res = check_dual(osc, k=Fraction(1), w0=Fraction(1), harmonics=(1, 2),
                     weights=(Fraction(1, 2), Fraction(1, 2)), odd=False)
    assert not res.passed and "pole" in res.reason


def test_no_limit_where_zames_falb_proves_every_slope():
    """IQCbeta's iqc_slope example: the shipped Zames-Falb certificate proves [0, inf)
    (README), so the dual test must find nothing, in either class."""
    lure = assemble(load_case(CASES / "iqc_slope_odd.toml")).lure
    for odd in (False, True):
        assert not zames_falb_limit(lure, odd=odd, n_grid=120).proven
