"""lurecert.kernel.routh: exact Routh-Hurwitz and the validated Hurwitz limit, against limits
known in closed form and against polynomials built from known roots."""

from __future__ import annotations

import math
from fractions import Fraction

import pytest
from flint import fmpq, fmpq_mat, fmpq_poly
from hypothesis import given
from hypothesis import strategies as st

from lurecert.kernel import routh


def _poly_from_roots(roots: list[Fraction], pairs: list[tuple[Fraction, Fraction]]) -> fmpq_poly:
    p = fmpq_poly([1])
    for r in roots:
        p *= fmpq_poly([fmpq(-r.numerator, r.denominator), 1])  # s - r
    for re, im in pairs:
        # (s - re)^2 + im^2
        a = fmpq(re.numerator, re.denominator)
        b = fmpq(im.numerator, im.denominator)
        p *= fmpq_poly([a * a + b * b, -2 * a, 1])
    return p


rat = st.fractions(min_value=-5, max_value=5, max_denominator=7)


@given(st.lists(rat, min_size=0, max_size=4),
       st.lists(st.tuples(rat, st.fractions(min_value=Fraction(1, 7), max_value=5,
                                            max_denominator=7)), max_size=2))
def test_routh_agrees_with_the_roots_it_was_built_from(roots, pairs):
    p = _poly_from_roots(roots, pairs)
    stable = all(r < 0 for r in roots) and all(re < 0 for re, _ in pairs)
    assert routh.routh_hurwitz_poly(p) == stable
    assert routh.routh_hurwitz_poly(p * fmpq(-3)) == stable  # the sign of p is immaterial


def _loop(den: list[int], num: list[int], d: int = 0) -> routh.LoopPolynomials:
    """A controllable realisation of num/den + d (den monic, ascending coefficients)."""
    n = len(den) - 1
    A = fmpq_mat(n, n)
    for i in range(n - 1):
        A[i, i + 1] = 1
    for j in range(n):
        A[n - 1, j] = -den[j]
    B = fmpq_mat(n, 1)
    B[n - 1, 0] = 1
    C = fmpq_mat(1, n)
    for j, c in enumerate(num):
        C[0, j] = c
    return routh.loop_polynomials(A, B, C, fmpq_mat([[d]]))


@pytest.mark.parametrize("den, num, d, k_h", [
    ([1, 3, 3, 1], [1], 0, 8.0),        # 1/(s+1)^3: the classic 8
    ([6, 11, 6, 1], [1], 0, 60.0),      # 1/((s+1)(s+2)(s+3)): 6*11 = 6 + k
    ([1, 1], [1], 0, math.inf),         # 1/(s+1): no crossing at any gain
    ([1, 1], [1], -2, 0.5),             # D = -2: ill-posed at k = -1/D
    ([2, 3, 1], [-1], 0, 2.0),          # -1/((s+1)(s+2)): the real root crosses 0 at k = 2
])
def test_hurwitz_limit_in_closed_form(den, num, d, k_h):
    h = routh.exact_hurwitz_limit(_loop(den, num, d))
    assert h.proven
    if math.isinf(k_h):
        assert h.k_lower == h.k_upper == math.inf
    else:
        assert h.k_lower <= k_h <= h.k_upper and h.k_upper - h.k_lower <= 1e-12 * k_h


def test_stable_just_below_and_not_at_the_limit():
    polys = _loop([1, 3, 3, 1], [1])
    assert routh.is_stable_exact(polys, fmpq(7999, 1000))
    assert not routh.is_stable_exact(polys, fmpq(8))
    assert routh.fraction_below(8.0) < 8


def test_unstable_open_loop_is_not_proven():
    h = routh.exact_hurwitz_limit(_loop([-1, 1], [1]))  # a pole at +1
    assert not h.proven and "not Hurwitz" in h.reason
