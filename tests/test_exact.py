"""lurecert.kernel.exact: exact conversion of floats and an exact positive-definiteness test,
checked against independent arithmetic (Python fractions, a Bareiss determinant)."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from flint import fmpq, fmpq_mat
from hypothesis import given
from hypothesis import strategies as st

from lurecert.kernel import exact


def _minor(rows: list[list[Fraction]], k: int) -> Fraction:
    """The k-th leading principal minor by fraction-free Gaussian elimination."""
    a = [list(r[:k]) for r in rows[:k]]
    det = Fraction(1)
    for i in range(k):
        piv = next((r for r in range(i, k) if a[r][i] != 0), None)
        if piv is None:
            return Fraction(0)
        if piv != i:
            a[i], a[piv] = a[piv], a[i]
            det = -det
        det *= a[i][i]
        for r in range(i + 1, k):
            f = a[r][i] / a[i][i]
            a[r] = [x - f * y for x, y in zip(a[r], a[i], strict=True)]
    return det


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_a_float_becomes_the_dyadic_rational_it_stores(x: float):
    q = exact.to_rational(x)
    assert Fraction(int(q.p), int(q.q)) == Fraction(x)
    assert float(Fraction(exact.rational_str(q))) == x


@pytest.mark.parametrize("bad, err", [(math.nan, ValueError), (math.inf, ValueError),
                                      (True, TypeError)])
def test_non_numbers_are_refused(bad, err):
    with pytest.raises(err):
        exact.to_rational(bad)


def test_strings_and_fractions_are_exact():
    assert exact.to_rational("-3/7") == fmpq(-3, 7)
    assert exact.to_rational(Fraction(5, 9)) == fmpq(5, 9)
    assert exact.rational_str(fmpq(10, 2)) == "5"


@given(st.lists(st.integers(-6, 6), min_size=9, max_size=9), st.integers(-3, 3))
def test_definiteness_is_decided_by_the_leading_minors(entries: list[int], shift: int):
    # S = M M' + shift I: sometimes positive definite, sometimes singular or indefinite
    M = np.array(entries, dtype=object).reshape(3, 3)
    rows = [[Fraction(int(sum(M[i, k] * M[j, k] for k in range(3)))) + (shift if i == j else 0)
             for j in range(3)] for i in range(3)]
    out = exact.ldl_positive_definite(fmpq_mat([[fmpq(v.numerator, v.denominator) for v in r]
                                                for r in rows]))
    minors = [_minor(rows, k) for k in (1, 2, 3)]
    # Sylvester: positive definite iff every leading principal minor is positive
    assert out.positive_definite == all(m > 0 for m in minors)
    if not out.positive_definite:
        # the first non-positive pivot is where the leading minors stop being positive
        first = next(i for i, m in enumerate(minors) if m <= 0)
        assert out.failed_pivot == first


def test_a_nearly_singular_matrix_is_decided_exactly():
    eps = fmpq(1, 10**40)
    S = fmpq_mat([[1, 1], [1, 1]]) + fmpq_mat([[0, 0], [0, eps]])
    assert exact.ldl_positive_definite(S).positive_definite  # det = eps > 0
    assert not exact.ldl_positive_definite(fmpq_mat([[1, 1], [1, 1]])).positive_definite


def test_asymmetric_or_non_square_is_an_error():
    with pytest.raises(ValueError, match="symmetric"):
        exact.ldl_positive_definite(fmpq_mat([[1, 2], [0, 1]]))
    with pytest.raises(ValueError, match="square"):
        exact.ldl_positive_definite(fmpq_mat(2, 3))
