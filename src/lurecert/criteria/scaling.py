"""Exact (power-of-two) scaling of a Lur'e loop before an SDP solve.

The paper's ``A`` has entries near 1e4 and its ``Kf`` near 1e4, which wrecks
interior-point accuracy. We rescale time by ``omega``, balance the state with
a diagonal ``T`` and normalise the loop gain by ``g``, all powers of two, so
mapping a certificate back to the original coordinates is exact in floating
point and therefore in rationals.

Scaled data: ``As = T^-1 A T / omega``, ``Bs = g T^-1 B / omega``,
``Cs = C T``, ``Ds = g D``, i.e. ``Gs(s) = g G(omega s)``. A Popov
certificate ``(Ps, qs, deltas)`` of the scaled loop maps back to
``P = (g/omega) T^-T Ps T^-1``, ``q = qs / omega``, ``delta = deltas / g``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from flint import fmpq, fmpq_mat

from lurecert._util import FloatArray, frozen_array
from lurecert.kernel import exact
from lurecert.model.lure import Conditioned, LureSystem, condition


def _pow2(x: float) -> float:
    if not math.isfinite(x) or x <= 0:
        return 1.0
    return float(2.0 ** round(math.log2(x)))


@dataclass(frozen=True)
class Scaling:
    t: FloatArray  # diagonal of T, powers of two
    omega: float
    g: float

    def apply(self, lure: LureSystem) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(self.t)
        A = np.asarray(lure.A) * (t[None, :] / t[:, None]) / self.omega
        B = self.g * np.asarray(lure.B) / t[:, None] / self.omega
        C = np.asarray(lure.C) * t[None, :]
        D = self.g * np.asarray(lure.D)
        return A, B, C, D

    def lyapunov_to_original(self, Ps: np.ndarray) -> np.ndarray:
        tinv = 1.0 / np.asarray(self.t)
        return (self.g / self.omega) * Ps * tinv[:, None] * tinv[None, :]

    def to_dict(self) -> dict[str, object]:
        return {"state": [float(v) for v in self.t], "time": self.omega, "gain": self.g}


def choose_scaling(lure: LureSystem) -> Scaling:
    A = np.asarray(lure.A)
    eig = np.linalg.eigvals(A)
    omega = _pow2(float(np.max(np.abs(eig))) if eig.size else 1.0)
    As = A / omega
    Bs = np.asarray(lure.B) / omega
    Cs = np.asarray(lure.C)
    n = A.shape[0]
    # Balance the whole system matrix so that B and C are scaled with A.
    M = np.block([[As, Bs], [Cs, np.zeros((1, 1))]])
    try:
        _, (scale, _perm) = sla.matrix_balance(M, permute=False, separate=True)
        t = np.asarray(scale[:n], dtype=float) / float(scale[n])
        t = np.array([_pow2(v) for v in t])
    except (ValueError, np.linalg.LinAlgError):
        t = np.ones(n)
    return Scaling(t=frozen_array(t), omega=omega, g=_gain(lure, eig))


def _gain(lure: LureSystem, eig: np.ndarray) -> float:
    """A power of two making ``|g G|`` about 1 at its largest value probed at ``w = 0``
    and at every eigenvalue's magnitude and imaginary part (the peaks of lightly damped
    modes)."""
    probe = np.concatenate([[0.0], np.abs(eig.imag), np.abs(eig)])
    with np.errstate(all="ignore"):
        mags = np.abs(lure.transfer(1j * probe))
    mags = mags[np.isfinite(mags)]
    peak = float(mags.max()) if mags.size else 1.0
    return _pow2(1.0 / peak) if peak > 0 else 1.0


@dataclass(frozen=True)
class Conditioning:
    """A conditioning similarity followed by exact power-of-two time and gain scaling.

    The solver sees ``As = T^-1 A T / omega``, ``Bs = g T^-1 B / omega``,
    ``Cs = C T``, ``Ds = g D`` (``T`` from :func:`lurecert.model.lure.condition`, exact
    rational; the float data are its exact products rounded). A scaled Lyapunov matrix
    ``Ps`` maps back *exactly* to ``P = (g/omega) T^-T Ps T^-1`` over the rationals, so
    the certificate is checked on the matrices the user gave.
    """

    conditioned: Conditioned
    omega: float
    g: float

    def apply(self, lure: LureSystem) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        c = self.conditioned
        A = np.asarray(c.A) / self.omega
        B = self.g * np.asarray(c.B) / self.omega
        return A, B, np.asarray(c.C).copy(), self.g * np.asarray(lure.D)

    def lyapunov_to_original(self, Ps: np.ndarray | fmpq_mat) -> fmpq_mat:
        """``(g/omega) T^-T Ps T^-1`` exactly, from the (symmetric) float or rational ``Ps``."""
        Ti = self.conditioned.T_inv
        Pz = Ps if isinstance(Ps, fmpq_mat) else exact.rational_matrix(Ps)
        factor = exact.to_rational(self.g) / exact.to_rational(self.omega)
        return exact.symmetrize(Ti.transpose() * Pz * Ti * factor)  # type: ignore[attr-defined]

    def augmented_to_original(self, Ps: np.ndarray | fmpq_mat, nb: int) -> fmpq_mat:
        """The same for ``[x; xi; eta]``: ``S = diag(T, I, g I)`` in place of ``T``."""
        Ti = self.conditioned.T_inv
        n = Ti.nrows()  # type: ignore[attr-defined]
        N = n + 2 * nb
        rows = [[fmpq(0)] * N for _ in range(N)]
        for i in range(n):
            for j in range(n):
                rows[i][j] = Ti[i, j]  # type: ignore[index]
        ginv = 1 / exact.to_rational(self.g)
        for i in range(nb):
            rows[n + i][n + i] = fmpq(1)
            rows[n + nb + i][n + nb + i] = ginv
        Si = fmpq_mat(rows)
        Pz = Ps if isinstance(Ps, fmpq_mat) else exact.rational_matrix(Ps)
        factor = exact.to_rational(self.g) / exact.to_rational(self.omega)
        return exact.symmetrize(Si.transpose() * Pz * Si * factor)

    def to_dict(self) -> dict[str, object]:
        return {"time": self.omega, "gain": self.g, **self.conditioned.to_dict()}


def choose_conditioning(lure: LureSystem, *, canonical: bool = False) -> Conditioning:
    """Conditioning similarity (:func:`lurecert.model.lure.condition`), then time and gain scales.

    The gain ``g`` (a power of two) makes ``|g G|`` about 1 at its largest probed value,
    probing ``w = 0``, every eigenvalue's magnitude and imaginary part, and the peaks of
    lightly damped modes. ``canonical`` as for :func:`lurecert.model.lure.condition`.
    """
    c = condition(lure, canonical=canonical)
    A = np.asarray(c.A)
    eig = np.linalg.eigvals(A) if A.size else np.zeros(0)
    return Conditioning(conditioned=c, omega=c.omega, g=_gain(lure, eig))
