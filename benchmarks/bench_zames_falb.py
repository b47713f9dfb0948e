"""Benchmark: Zames-Falb k_max and solve time against basis size on the paper's case.

The baseline is the Popov criterion (`certify_criterion(lure, "popov")`) timed in the
same run on the same machine; each row reports the certified (exactly verified)
Zames-Falb bound and its time, also as ratios to Popov. The poles follow the default
rule (`default_basis`: geometric from the fastest mode r = max |eig(A)| to 4 r).

    python benchmarks/bench_zames_falb.py [--repeat N] [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from lurecert.criteria import certify_criterion
from lurecert.criteria.zames_falb import certify_zames_falb, default_basis
from lurecert.model.case import load_case
from lurecert.model.lure import assemble

CASE = Path(__file__).resolve().parent.parent / "cases" / "irb2000_joint1.toml"
#: (number of poles, chain order); basis size per side = product.
BASES = ((1, 1), (2, 1), (1, 2), (2, 2), (3, 2), (2, 3), (4, 2), (3, 3))


def _timed(fn, repeat: int):  # type: ignore[no-untyped-def]
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=1, help="runs per row (median time)")
    ap.add_argument("--quick", action="store_true", help="only the first four bases")
    args = ap.parse_args()
    asm = assemble(load_case(CASE))
    lure, hl = asm.lure, asm.hurwitz
    popov, t_popov = _timed(lambda: certify_criterion(lure, "popov", hurwitz=hl), args.repeat)
    assert popov.certified and popov.k_max is not None
    print(f"case {asm.case.name}: Hurwitz limit {hl.k:.7g}, Popov k_max {popov.k_max:.7g} "
          f"in {t_popov:.2f} s (baseline)")
    print()
    print("| poles x order | basis size (per side) | poles [rad/s] | ZF k_max [N/rad] | "
          "ZF / Popov | solve time [s] | time / Popov |")
    print("|---|---|---|---|---|---|---|")
    for n_poles, order in BASES[:4] if args.quick else BASES:
        basis = default_basis(lure, n_poles=n_poles, order=order)
        res, t = _timed(lambda n=n_poles, o=order: certify_zames_falb(
            lure, hurwitz=hl, n_poles=n, order=o), args.repeat)
        k = f"{res.k_max:.7g}" if res.certified and res.k_max is not None else "failed"
        ratio = f"{res.k_max / popov.k_max:.2f}" if res.certified and res.k_max else "-"
        poles = ", ".join(f"{p:g}" for p in basis.poles)
        print(f"| {n_poles} x {order} | {basis.size} | {poles} | {k} | {ratio} | {t:.2f} | "
              f"{t / t_popov:.1f} |")


if __name__ == "__main__":
    main()
