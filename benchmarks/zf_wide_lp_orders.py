"""Measurement (not a proof): LP estimate of single repeated-pole chains vs chain order.

For each chain order J, the best of 16 candidate poles (`candidate_poles(lure, n=16)`)
by the gridded LP of `lurecert.criteria.zf_wide`, as a ratio to the proven Zames-Falb limit
(`zames_falb_limit`) of the same loop. Shows how far chains can go before the KYP proof.

    python benchmarks/zf_wide_lp_orders.py [fitts|fitts-odd|CASE.toml] [--orders 8,16,32]
"""

from __future__ import annotations

import argparse

import numpy as np

from lurecert.criteria.zames_falb import certify_zames_falb
from lurecert.criteria.zf_dual import zames_falb_limit
from lurecert.criteria.zf_wide import LPRoute, candidate_poles, frequency_grid
from lurecert.model.case import load_case, parse_case
from lurecert.model.lure import LureSystem, assemble


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("loop", help="fitts, fitts-odd or a case file")
    ap.add_argument("--orders", default="8,16,24,32,48,64,96")
    args = ap.parse_args()
    if args.loop.startswith("fitts"):
        den = [float(x) for x in np.polymul([1, 0.2, 0.82], [1, 0.2, 1.22])]
        c = parse_case(f'name = "fitts"\n[lure]\nnum = [1.0, 0.0, 0.0]\nden = {den}\n')
        lure = LureSystem(A=c.A, B=c.B, C=c.C, D=c.D, odd=args.loop == "fitts-odd")
    else:
        lure = assemble(load_case(args.loop)).lure
    lim = zames_falb_limit(lure)
    base = certify_zames_falb(lure)
    assert lim.proven and lim.k is not None and base.k_max is not None
    print(f"{args.loop}: default k_max {base.k_max:.7g}, proven limit {lim.k:.7g}")
    w = frequency_grid(lure)
    for J in (int(x) for x in args.orders.split(",")):
        est = [(LPRoute(lure, [p], J, odd=lure.odd, use_q=lure.strictly_proper, w=w)
                .limit(lim.k, base.k_max).k or 0.0, p) for p in candidate_poles(lure, n=16)]
        k, p = max(est)
        print(f"J={J}: best pole {p:g}, LP k {k:.6g} (not proven), LP k / limit {k / lim.k:.3f}",
              flush=True)


if __name__ == "__main__":
    main()
