"""Measurement (not a proof): LP estimate of "comb" kernels on the Fitts-type plant.

A candidate kernel family for a future basis (not implemented in the KYP or the schema):
h(t) = e^(-a t) (1 - cos(b t - phi))^r / norm, nonnegative, with a rational Laplace
transform of 2r + 1 first-order terms and an L1 norm that is its value at s = 0. The
dictionary holds 72 combs (b = w0 x {0.97, 1, 1.03}, 24 phases), causal and anticausal,
plus the Popov term; the gridded LP (HiGHS) bisects k up to the proven limit.

    python benchmarks/zf_comb_kernels_lp.py [--odd] [--r 8,12] [--a 0.1,0.25,0.4]
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from scipy.optimize import linprog

from lurecert.criteria.zf_dual import zames_falb_limit
from lurecert.criteria.zf_wide import frequency_grid
from lurecert.model.case import parse_case
from lurecert.model.lure import LureSystem


def _comb(s: np.ndarray, a: float, b: float, r: int, phi: float) -> np.ndarray:
    x = np.linspace(0, 2 * np.pi, 4097)[:-1]
    f = (1 - np.cos(x)) ** r  # = sum_l alpha_l cos(l x)
    alpha = [float(np.mean(f))] + [2 * float(np.mean(f * np.cos(l * x)))
                                   for l in range(1, r + 1)]
    H = np.zeros_like(s)
    H0 = 0.0
    for l, al in enumerate(alpha):
        H = H + al * 0.5 * (np.exp(-1j * l * phi) / (s + a - 1j * l * b)
                            + np.exp(1j * l * phi) / (s + a + 1j * l * b))
        H0 += al * (np.exp(-1j * l * phi) / (a - 1j * l * b)).real
    return H / H0


def _lp_limit(w: np.ndarray, Gw: np.ndarray, cols: list[np.ndarray], top: float,
              bottom: float, odd: bool) -> float:
    Bm = np.stack(cols, axis=1)

    def feasible(k: float) -> bool:
        g = 1 / k + Gw
        Hc, Ha = np.real(Bm * g[:, None]), np.real(np.conj(Bm) * g[:, None])
        blocks = [Hc, Ha] if not odd else [Hc, -Hc, Ha, -Ha]
        A = np.hstack(blocks + [(w * g.imag)[:, None], np.abs(g)[:, None]])
        nb = len(blocks) * Bm.shape[1]
        l1 = np.zeros(A.shape[1])
        l1[:nb] = 1
        cost = np.zeros(A.shape[1])
        cost[-1] = -1
        r = linprog(cost, A_ub=np.vstack([A, l1]), b_ub=np.concatenate([g.real, [1 - 1e-6]]),
                    bounds=[(0, 1)] * nb + [(0, None), (None, 1)], method="highs")
        return r.status == 0 and -r.fun > 1e-9

    lo, hi = bottom, top
    if feasible(hi):
        return hi
    while hi / lo - 1 > 1e-3:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if feasible(mid) else (lo, mid)
    return lo


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--odd", action="store_true")
    ap.add_argument("--r", default="8,12")
    ap.add_argument("--a", default="0.1,0.25,0.4")
    args = ap.parse_args()
    den = [float(x) for x in np.polymul([1, 0.2, 0.82], [1, 0.2, 1.22])]
    c = parse_case(f'name = "fitts"\n[lure]\nnum = [1.0, 0.0, 0.0]\nden = {den}\n')
    lure = LureSystem(A=c.A, B=c.B, C=c.C, D=c.D, odd=args.odd)
    lim = zames_falb_limit(lure)
    assert lim.proven and lim.k is not None and lim.w0 is not None
    w = frequency_grid(lure)
    s = 1j * w
    Gw = lure.transfer(s)
    print(f"Fitts plant, odd={args.odd}: proven limit {lim.k:.7g}, w0 {lim.w0:.7g}")
    for r in (int(x) for x in args.r.split(",")):
        for a in (float(x) for x in args.a.split(",")):
            cols = [_comb(s, a, lim.w0 * f, r, phi) for f in (0.97, 1.0, 1.03)
                    for phi in np.linspace(0, 2 * np.pi, 24, endpoint=False)]
            k = _lp_limit(w, Gw, cols, lim.k, 0.59, args.odd)
            print(f"r={r} a={a}: {2 * r + 1} states per kernel, LP k {k:.4f} (not proven), "
                  f"LP k / limit {k / lim.k:.3f}", flush=True)


if __name__ == "__main__":
    main()
