"""The un-preloaded (homogeneous) contact loop behind the on/off cascade argument.

    PYTHONPATH=src python benchmarks/onoff_homogeneous.py cases/irb2000_joint1.toml 1265 1326 1400

For each stiffness ``k``, the reduced loop with ``xc = 0``,
``x' = A_r x - k b_r max(0, Cc x)`` (homogeneous of degree one, the limit the cascade
argument of :mod:`lurecert.criteria.onoff` needs to be GES):

* the largest and smallest growth rate ``log|x(T)| / T`` over 20 random unit starts
  (exact mode exponentials on a 1e-4 s grid, T = 20 s; floats, a measurement);
* whether a continuous piecewise-quadratic Lyapunov function on the four cones cut by
  the signs of ``Cc x`` and ``Cc A_mode x`` (S-procedure, cvxpy + Clarabel, float SDP
  only) has a positive margin, i.e. whether such a function could prove it GES.
"""

from __future__ import annotations

import argparse
import warnings

import cvxpy as cp
import numpy as np
from scipy.linalg import expm

from lurecert.criteria.onoff import reduce_case
from lurecert.model.case import load_case


def growth_rates(A: np.ndarray, Ac: np.ndarray, c: np.ndarray, *, starts: int = 20,
                 t_end: float = 20.0, dt: float = 1e-4, seed: int = 0) -> list[float]:
    rng = np.random.default_rng(seed)
    Ef, Ec = expm(A * dt), expm(Ac * dt)
    steps = int(round(t_end / dt))
    out = []
    for _ in range(starts):
        x = rng.standard_normal(A.shape[0])
        x /= np.linalg.norm(x)
        log_norm = 0.0
        for i in range(steps):
            x = (Ec if c @ x > 0 else Ef) @ x
            if i % 1000 == 999:  # renormalise: the rate is what is measured
                nx = float(np.linalg.norm(x))
                log_norm += np.log(nx)
                x /= nx
        out.append((log_norm + float(np.log(np.linalg.norm(x)))) / t_end)
    return out


def pwq_margin(A: np.ndarray, Ac: np.ndarray, b: np.ndarray, c: np.ndarray, k: float) -> float:
    n = A.shape[0]
    af, ac = c @ A, c @ Ac
    cb = float(c @ b)

    def sym(u: cp.Expression, v: np.ndarray) -> cp.Expression:
        return u @ v.reshape(1, -1) + v.reshape(-1, 1) @ u.T

    P1 = cp.Variable((n, n), symmetric=True)
    g, h, al = cp.Variable((n, 1)), cp.Variable((n, 1)), cp.Variable()
    P2 = P1 + sym(g, ac)                                     # across Cc Ac x = 0
    P3 = P1 + sym(h, c)                                      # across Cc x = 0
    P4 = P2 + sym(h + k * cb * g - al * af.reshape(-1, 1), c)  # continuous with P3 too
    cones = [(P1, Ac, np.vstack([c, ac])), (P2, Ac, np.vstack([c, -ac])),
             (P3, A, np.vstack([-c, af])), (P4, A, np.vstack([-c, -af]))]
    t = cp.Variable()
    cons = [cp.trace(P1) <= 1]
    eye = np.eye(n)
    for P, M, E in cones:
        U1, U2 = cp.Variable((2, 2), symmetric=True), cp.Variable((2, 2), symmetric=True)
        cons += [U1 >= 0, U2 >= 0, P - E.T @ U1 @ E >> t * eye,
                 -(M.T @ P + P @ M) - E.T @ U2 @ E >> t * eye]
    prob = cp.Problem(cp.Maximize(t), cons)
    with warnings.catch_warnings():  # the status is reported; the inaccuracy warning is noise
        warnings.filterwarnings("ignore", message="Solution may be inaccurate")
        prob.solve(solver=cp.CLARABEL)
    return float(t.value) if prob.status in ("optimal", "optimal_inaccurate") else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case")
    ap.add_argument("k", type=float, nargs="+")
    a = ap.parse_args()
    red = reduce_case(load_case(a.case))
    A, b, c = red.A, red.b, red.c
    for k in a.k:
        Ac = A - k * np.outer(b, c)
        rates = growth_rates(A, Ac, c)
        print(f"k={k:g}: growth rate max {max(rates):.3f} / min {min(rates):.3f} 1/s; "
              f"4-cone PWQ margin {pwq_margin(A, Ac, b, c, k):.3g} (> 0: such a function exists)",
              flush=True)


if __name__ == "__main__":
    main()
