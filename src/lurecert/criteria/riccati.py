"""KYP certificates from the Riccati equation, refined over the rationals (no SDP).

For ``X' = A X + B w`` and a quadratic form ``Pi = [[Pi11, pi12], [pi12', pi22]]`` with
``pi22 < 0``, the KYP lemma says that a symmetric ``P`` with

    L(P) = [[A'P + PA + Pi11, PB + pi12], [B'P + pi12', pi22]] < 0

exists exactly when ``[(jwI - A)^-1 B; 1]^* Pi [(jwI - A)^-1 B; 1] < 0`` for every real
``w`` (with ``A`` Hurwitz). When that frequency-domain inequality holds with a margin, a
solution comes from the Riccati *equation*

    F(P) = A'P + PA + Pi11 + (PB + pi12) R^-1 (B'P + pi12') + Q = 0,   R = -pi22 > 0,

for a small ``Q > 0``: then ``L(P) = -diag(Q, 0) - u u' / R`` with ``u = [PB + pi12; -R]``,
negative definite. Its smallest eigenvalue can be tiny next to ``P`` (a slow pole makes
``P`` large in the slow direction, and the direction ``u`` almost lies in the ``X``
block), so the float solution of the Riccati equation is refined by Newton steps whose
residual ``F(P)`` is computed exactly over the rationals: the refined ``P`` satisfies the
equation to far below float precision, and the exact check of ``L(P) < 0`` (done by the
caller, in the trusted kernel) then sees the margin ``Q``.

This is how a circle or Popov sector is proven at the frequency-domain optimum (backed
off by a relative margin) when the interior-point SDP loses the slow modes in its
tolerances: the SDP is not needed at all once ``k`` and the multiplier are known.
Nothing here is trusted: a ``P`` that is wrong simply fails the exact check.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np
import scipy.linalg as sla
from flint import fmpq, fmpq_mat

from lurecert.kernel import (
    exact,  #: Newton refinements of the float Riccati solution (each squares the relative error).
)

REFINEMENTS = 2
#: Fractions of the largest admissible ``Q`` tried (larger ``Q``: larger margin, but the
#: Riccati equation must still have a stabilising solution).
Q_FRACTIONS = (0.5, 0.1, 1e-2)


def to_float(m: fmpq_mat) -> np.ndarray:
    """An ``fmpq_mat`` rounded to a float array."""
    return np.array([[float(m[i, j]) for j in range(m.ncols())]  # type: ignore[arg-type]
                     for i in range(m.nrows())], dtype=float)


def _sym(m: fmpq_mat) -> fmpq_mat:
    return exact.symmetrize(m)


def riccati_residual(A: fmpq_mat, B: fmpq_mat, Pi11: fmpq_mat, pi12: fmpq_mat, R: fmpq,
                     Q: fmpq_mat, P: fmpq_mat) -> fmpq_mat:
    """``F(P)`` exactly (see the module docstring)."""
    v = P * B + pi12
    return A.transpose() * P + P * A + Pi11 + v * v.transpose() / R + Q


def riccati_solution(A: np.ndarray, B: np.ndarray, Pi11: np.ndarray, pi12: np.ndarray,
                     pi22: float, Q: np.ndarray) -> np.ndarray | None:
    """The float solution of ``F(P) = 0`` whose closed loop ``A + B K`` is Hurwitz
    (``K = R^-1 (B'P + pi12')``), or ``None`` when the Riccati equation has none."""
    R = -float(pi22)
    if not (R > 0 and math.isfinite(R)):
        return None
    # X = -P solves the standard CARE  A'X + XA - (XB + S) R^-1 (B'X + S') + Qc = 0
    # with S = -pi12 and Qc = -(Pi11 + Q).
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            X = sla.solve_continuous_are(A, B, -(Pi11 + Q), np.array([[R]]), s=-pi12)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(X)):
        return None
    P = -0.5 * (X + X.T)
    return P


def refined_solution(A: fmpq_mat, B: fmpq_mat, Pi11: fmpq_mat, pi12: fmpq_mat, pi22: fmpq,
                     Q: fmpq_mat, *, refinements: int = REFINEMENTS) -> fmpq_mat | None:
    """A rational ``P`` solving ``F(P) = 0`` far below float precision, or ``None``.

    The float solution is corrected by Newton steps
    ``(A + BK)' D + D (A + BK) = -F(P)`` whose right-hand side is the exact residual.
    """
    Af, Bf = to_float(A), to_float(B)
    Pf = riccati_solution(Af, Bf, to_float(Pi11), to_float(pi12), float(pi22), to_float(Q))
    if Pf is None:
        return None
    R = -pi22
    P = _sym(exact.rational_matrix(Pf))
    for _ in range(refinements):
        F = riccati_residual(A, B, Pi11, pi12, R, Q, P)
        Pc = to_float(P)
        K = (Bf.T @ Pc + to_float(pi12).T) / float(R)
        Acl = Af + Bf @ K
        try:
            with warnings.catch_warnings():  # a near-singular step only fails the exact check
                warnings.simplefilter("ignore")
                D = sla.solve_continuous_lyapunov(Acl.T, -to_float(F))
        except (np.linalg.LinAlgError, ValueError):
            break
        if not np.all(np.isfinite(D)):
            break
        P = _sym(P + exact.rational_matrix(0.5 * (D + D.T)))
    return P


def input_gain_peak(A: np.ndarray, B: np.ndarray, frequencies: Sequence[float]) -> float:
    """``max_w |A (jwI - A)^-1 B|^2`` over the given frequencies and ``w = 0`` (``|B|^2``).

    The weight ``Q = e A'A`` costs ``e |A (jwI - A)^-1 B|^2`` of the frequency-domain
    margin at ``w``: bounded at ``w = 0`` and ``w = inf`` however slow a pole is, so ``e``
    need not shrink with the slowest mode (as it would with ``Q = e I``).
    """
    n = A.shape[0]
    peak = float(np.sum(B * B))
    eye = np.eye(n)
    for w in frequencies:
        if not (math.isfinite(w) and w >= 0):
            continue
        x = np.linalg.solve(1j * w * eye - A, B[:, 0])
        peak = max(peak, float(np.sum(np.abs(A @ x) ** 2)))
    return peak


def probe_frequencies(A: np.ndarray, extra: Sequence[float] = ()) -> list[float]:
    """A log grid over the modes of ``A`` plus every mode's magnitude and imaginary part."""
    eig = np.linalg.eigvals(A)
    mags = np.abs(eig)
    mags = mags[mags > 0]
    lo, hi = (float(mags.min()) / 100, float(mags.max()) * 100) if mags.size else (1e-2, 1e2)
    grid = np.geomspace(lo, hi, 400)
    pts = [*grid, *np.abs(eig.imag), *mags, *(float(x) for x in extra)]
    return [float(x) for x in pts if math.isfinite(float(x))]


def weight(A: np.ndarray) -> np.ndarray:
    """``A'A``: the shape of ``Q`` (see :func:`input_gain_peak`)."""
    return A.T @ A


__all__ = ["input_gain_peak", "probe_frequencies", "refined_solution", "riccati_residual",
           "riccati_solution", "to_float", "weight"]
