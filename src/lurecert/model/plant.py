"""Linear plant models ``x' = A x + B u, y = C x``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lurecert._util import FloatArray, frozen_array


@dataclass(frozen=True)
class Plant:
    """A continuous-time LTI plant ``x' = A x + B u``, ``y = C x``.

    Attributes
    ----------
    A, B, C : ndarray
        Read-only state-space matrices of shapes (n, n), (n, m), (p, n).
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray

    def __post_init__(self) -> None:
        for name in ("A", "B", "C"):
            object.__setattr__(self, name, frozen_array(getattr(self, name), ndim=2))
        n = self.A.shape[0]
        if self.A.shape != (n, n) or self.B.shape[0] != n or self.C.shape[1] != n:
            raise ValueError(
                f"inconsistent plant shapes A{self.A.shape} B{self.B.shape} C{self.C.shape}"
            )

    @property
    def n_states(self) -> int:
        return int(self.A.shape[0])

    @property
    def n_inputs(self) -> int:
        return int(self.B.shape[1])

    @property
    def n_outputs(self) -> int:
        return int(self.C.shape[0])

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)
