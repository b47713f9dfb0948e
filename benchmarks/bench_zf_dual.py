"""Benchmark: time of the Zames-Falb dual test (the limit), and optionally the wide basis.

Baseline, timed in the same run on the same machine: the default-basis Zames-Falb
certification (`certify_zames_falb`, KYP SDP bisection + exact check). Each row gives the
proven limit, the default `k_max`, and the time of `zames_falb_limit` (float search +
exact rational check; the exact check alone is timed again on the found witness) as a
ratio to the baseline. `--wide` also runs
`certify_zames_falb_wide` (slow: several minutes per loop on a loaded machine).

    python benchmarks/bench_zf_dual.py [--repeat N] [--wide] [--order N]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np

from lurecert.criteria.zames_falb import certify_zames_falb, certify_zames_falb_wide
from lurecert.criteria.zf_dual import check_dual, zames_falb_limit
from lurecert.model.case import load_case, parse_case
from lurecert.model.lure import LureSystem, assemble, hurwitz_limit

CASES = Path(__file__).resolve().parent.parent / "cases"


def _fitts(odd: bool) -> LureSystem:
    den = np.polymul([1, 0.2, 0.82], [1, 0.2, 1.22])
    c = parse_case(f'name = "fitts"\n[lure]\nnum = [1.0, 0.0, 0.0]\nden = {[float(x) for x in den]}\n')
    return LureSystem(A=c.A, B=c.B, C=c.C, D=c.D, name="fitts", odd=odd)


def _loops() -> list[tuple[str, LureSystem, bool]]:
    out = []
    for name in ("irb2000_joint1", "irb2000_kp5", "irb2000_kp5_dp01"):
        out.append((name, assemble(load_case(CASES / f"{name}.toml")).lure, False))
    out.append(("fitts", _fitts(False), False))
    out.append(("fitts (odd)", _fitts(True), True))
    return out


def _timed(fn, repeat: int):  # type: ignore[no-untyped-def]
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.7g}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=1, help="runs per row (median time)")
    ap.add_argument("--wide", action="store_true", help="also run the wide basis (slow)")
    ap.add_argument("--order", type=int, default=16, help="wide basis: terms per side")
    args = ap.parse_args()
    head = ("| loop | default ZF k_max | time [s] | ZF limit (dual) | harmonics | w0 [rad/s] "
            "| time [s] | of it exact check [s] | limit time / default |")
    if args.wide:
        head += " wide k_max | LP estimate | wide / limit | time [s] |"
    print(head)
    print("|---" * (head.count("|") - 1) + "|")
    for name, lure, odd in _loops():
        hl = hurwitz_limit(lure)
        d, td = _timed(lambda lure=lure, hl=hl, odd=odd: certify_zames_falb(
            lure, hurwitz=hl, odd=odd), args.repeat)
        lim, tl = _timed(lambda lure=lure, odd=odd: zames_falb_limit(lure, odd=odd),
                         args.repeat)
        tc = math.nan
        if lim.proven:
            _, tc = _timed(lambda lure=lure, lim=lim: check_dual(
                lure, k=lim.k_exact, w0=lim.w0_exact, harmonics=lim.harmonics,
                weights=lim.weights, odd=lim.odd), args.repeat)
        row = (f"| {name} | {_fmt(d.k_max)} | {td:.2f} | {_fmt(lim.k)} | "
               f"{','.join(map(str, lim.harmonics))} | {_fmt(lim.w0)} | {tl:.2f} | "
               f"{tc:.3f} | {tl / td:.2f} |")
        if args.wide:
            t0 = time.perf_counter()
            w = certify_zames_falb_wide(lure, hurwitz=hl, odd=odd, default=d, limit=lim,
                                        order=args.order)
            tw = time.perf_counter() - t0
            ratio = (w.k_max / lim.k) if (w.k_max and lim.k) else None
            row += (f" {_fmt(w.k_max)} ({w.multiplier.get('basis')}: poles "
                    f"{w.multiplier.get('poles')}, order {w.multiplier.get('order')}) | "
                    f"{_fmt(w.multiplier.get('k_lp'))} | {_fmt(ratio)} | {tw:.1f} |")
        print(row, flush=True)


if __name__ == "__main__":
    main()
