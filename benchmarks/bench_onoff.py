"""Benchmark: the on/off certificate's interval cover -- time and radius vs cell count.

For a fixed SDP solution (the paper's case at ``--k`` and the 2-state oscillator of
``tests/test_onoff.py`` at k = 1) one flight-time window ``[0, --window]`` of each impact
map is cut into ``N`` equal cells, and every cell's enclosure of ``Rhat(t)`` is built and
tested, S-procedure multipliers set to 0, by the zeroth-order wrapping test
(``check_cell``) and by the second-order test the checker uses (``check_cell_taylor``).
Reported per ``N``: seconds, seconds per cell, the largest radius bound met and the
worst ``lambda_min(mid) - radius`` (the proof
needs it > 0 on every cell). Baseline (same run): one float evaluation of ``Rhat`` per
cell with numpy (proves nothing), so the ratio is the price of the rigour.

    python benchmarks/bench_onoff.py [--k 500] [--window 1.0] [--cells 4,16,64,256]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from flint import ctx, fmpq

from lurecert.case import load_case
from lurecert.criteria import onoff
from lurecert.kernel.onoff import check_cell, check_cell_taylor, prepare_maps
from lurecert.lure import LureSystem


def _doc(red: onoff.ReducedLoop, k: float, n_cells: int) -> tuple[dict, onoff._Setup]:
    S = onoff._setup(red, k)
    grid = onoff._grid(S, n_cells, onoff.DEFAULT_T_MAX)
    sol = onoff._solve_sdp(S, grid, onoff.DEFAULT_T_MAX)
    cells = {"free": onoff._cells(grid, sol.taus[0], 1),
             "contact": onoff._cells(grid, sol.taus[1], 1)}
    doc = onoff._document(red, S, sol, cells, grid[-1], onoff.Fraction(k), 128)
    return doc, S


def run(label: str, red: onoff.ReducedLoop, k: float, window: float, counts: list[int]) -> None:
    doc, S = _doc(red, k, 60)
    print(f"{label}: k = {k}, sampled SDP margin {doc['sdp']['sampled_margin']:.3g}")
    mds, n = prepare_maps(doc)
    ctx.prec = 128
    w = fmpq(onoff.Fraction(window).limit_denominator(1 << 20).numerator,
             onoff.Fraction(window).limit_denominator(1 << 20).denominator)
    for j, nm in enumerate(("free", "contact")):
        tau = [fmpq(0)] * 3
        for N in counts:
            t1 = time.perf_counter()
            for i in range(N):
                onoff._pieces(S, j, float(window) * (i + 0.5) / N)
            base = time.perf_counter() - t1
            for method, fn in (("wrap", check_cell), ("taylor2", check_cell_taylor)):
                t0 = time.perf_counter()
                worst_r, worst_m = 0.0, np.inf
                for i in range(N):
                    _, _, r, m = fn(mds[j], w * i / N, w * (i + 1) / N, tau, n)
                    worst_r, worst_m = max(worst_r, r), min(worst_m, m)
                dt = time.perf_counter() - t0
                print(f"  {nm:7s} {method:7s} N={N:5d}  {dt:7.3f} s  {1e3 * dt / N:6.2f} ms/cell"
                      f"  {dt / max(base, 1e-9):6.1f}x float  max radius {worst_r:9.3g}  "
                      f"worst margin {worst_m:9.3g}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", type=float, default=500.0)
    ap.add_argument("--window", type=float, default=1.0)
    ap.add_argument("--cells", default="4,16,64,256")
    a = ap.parse_args()
    counts = [int(x) for x in a.cells.split(",")]
    osc = LureSystem(A=np.array([[0.0, 1.0], [-1.0, -0.5]]), B=np.array([[0.0], [1.0]]),
                     C=np.array([[1.0, 0.0]]), D=np.zeros((1, 1)), name="osc2")
    run("oscillator", onoff.reduce_case(osc, location=-0.5), 1.0, a.window, counts)
    run("irb2000_joint1", onoff.reduce_case(load_case("cases/irb2000_joint1.toml")), a.k,
        a.window, counts)


if __name__ == "__main__":
    main()
