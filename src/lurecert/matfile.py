"""Reading a SISO state-space model from a MATLAB ``.mat`` file (scipy.io)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lurecert._util import FloatArray, frozen_array
from lurecert.errors import CaseError


@dataclass(frozen=True)
class MatSystem:
    """``A, B, C, D`` read from a ``.mat`` file (``D`` is 0 when the file has none)."""

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray


def read_mat_system(path: str | Path, *, key: str = "path", A: str = "A", B: str = "B",
                    C: str = "C", D: str = "D") -> MatSystem:
    """Read the SISO realisation ``A, B, C[, D]`` stored under the given variable names.

    Parameters
    ----------
    path : str or Path
        A MATLAB ``.mat`` file (version 4 to 7.2; scipy.io cannot read v7.3/HDF5).
    key : str
        The name used in error messages for the file (an argument or case key).
    A, B, C, D : str
        Variable names. ``D`` may be absent from the file (then ``D = 0``).

    Raises
    ------
    CaseError
        Naming ``key`` (and the variable) when the file cannot be read, a variable is
        missing, or the shapes are not those of a SISO system.
    """
    import scipy.io

    p = Path(path)
    try:
        data = scipy.io.loadmat(str(p))
    except FileNotFoundError:
        raise CaseError(key, f"no such file: {str(p)!r}") from None
    except (OSError, ValueError, NotImplementedError, TypeError) as exc:
        raise CaseError(key, f"cannot read {str(p)!r} as a MATLAB .mat file ("
                        f"{' '.join(str(exc).split()) or 'unreadable'})") from None
    out: dict[str, np.ndarray] = {}
    for role, var in (("A", A), ("B", B), ("C", C), ("D", D)):
        if var not in data:
            if role == "D":
                out["D"] = np.zeros((1, 1))
                continue
            have = ", ".join(sorted(k for k in data if not k.startswith("__"))) or "none"
            raise CaseError(key, f"{str(p)!r} has no variable {var!r} (for {role}; it has: "
                            f"{have})")
        v = data[var]
        if not (isinstance(v, np.ndarray) and np.issubdtype(v.dtype, np.number)):
            raise CaseError(key, f"variable {var!r} in {str(p)!r} is not a numeric matrix")
        if np.iscomplexobj(v):
            raise CaseError(key, f"variable {var!r} in {str(p)!r} is complex")
        out[role] = np.asarray(v, dtype=float)
    n = out["A"].shape[0]
    if out["A"].ndim != 2 or out["A"].shape != (n, n) or n == 0:
        raise CaseError(key, f"variable {A!r} must be a square matrix, got shape "
                        f"{'x'.join(map(str, out['A'].shape))}")
    Bm, Cm, Dm = out["B"], out["C"], out["D"]
    if Bm.size != n or Cm.size != n or Dm.size != 1:
        raise CaseError(key, f"the system must be SISO with {n} states: {B!r} has "
                        f"{Bm.size} entries, {C!r} has {Cm.size}, {D!r} has {Dm.size}")
    for role, m in out.items():
        if not np.all(np.isfinite(m)):
            raise CaseError(key, f"variable for {role} in {str(p)!r} has non-finite entries")
    return MatSystem(A=frozen_array(out["A"]), B=frozen_array(Bm.reshape(n, 1)),
                     C=frozen_array(Cm.reshape(1, n)), D=frozen_array(Dm.reshape(1, 1)))
