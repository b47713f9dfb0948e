"""Benchmark: exact frequency-domain circle/Popov ``k_max`` vs a dense-grid estimate.

Both run in the same process on the paper's 8-state loop. The exact route is
``lurecert.frequency.circle_sector`` / ``popov_sector`` (Hamiltonian level sets,
convex search over ``q``; no grid). The baseline is what one would do with
python-control: ``control.frequency_response`` on 1e5 log-spaced frequencies, then
``min Re G`` for the circle bound and a bounded scalar minimisation over ``q`` of
``max_w [-Re G + q w Im G]`` on the grid for Popov. We report the time ratio and
the grid estimates' relative error (a grid can only overestimate ``k_max``: it
misses the true minimum, which is the unsafe side).

    python benchmarks/bench_frequency.py [--repeat N] [--points N]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import control
import numpy as np
from scipy.optimize import minimize_scalar

from lurecert.frequency import circle_sector, popov_sector
from lurecert.model.case import load_case
from lurecert.model.lure import assemble

CASE = Path(__file__).resolve().parent.parent / "cases" / "irb2000_joint1.toml"


def grid_estimate(sys: control.StateSpace, w: np.ndarray, q_hint: float) -> tuple[float, float]:
    """Circle and Popov ``k_max`` from a frequency grid (python-control)."""
    G = np.asarray(control.frequency_response(sys, w).complex).ravel()
    re, wim = G.real, w * G.imag
    k_circle = -1.0 / float(np.min(re))

    def g(q: float) -> float:
        return float(np.max(-re + q * wim))

    r = minimize_scalar(g, bounds=(0.0, 100.0 * q_hint), method="bounded",
                        options={"xatol": 1e-12})
    return k_circle, 1.0 / float(r.fun)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--points", type=int, default=100_000)
    args = ap.parse_args()
    lure = assemble(load_case(CASE)).lure
    A, B, C, D = (np.asarray(m) for m in (lure.A, lure.B, lure.C, lure.D))
    sys = control.ss(A, B, C, D)
    w = np.logspace(-2, 5, args.points)
    t_exact, t_grid = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        c, p = circle_sector(lure), popov_sector(lure)
        t_exact.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        kc_grid, kp_grid = grid_estimate(sys, w, p.q)
        t_grid.append(time.perf_counter() - t0)
    me, mg = statistics.median(t_exact), statistics.median(t_grid)
    ec = (kc_grid - c.k_max) / c.k_max
    ep = (kp_grid - p.k_max) / p.k_max
    print(f"exact level-set route: {me * 1e3:.1f} ms median; circle k_max = {c.k_max:.9g} "
          f"(w_c = {c.critical_frequency:.6g} rad/s), popov k_max = {p.k_max:.9g} "
          f"(q = {p.q:.6g} s, {p.evaluations} level-set minimisations)")
    print(f"{args.points:.0e}-point grid (control.frequency_response): {mg * 1e3:.1f} ms median; "
          f"circle k = {kc_grid:.9g} (rel. error {ec:+.2e}), popov k = {kp_grid:.9g} "
          f"(rel. error {ep:+.2e})")
    print(f"speed ratio grid / exact = {mg / me:.1f}")


if __name__ == "__main__":
    main()
