"""Benchmark: proven sectors against their optima as a pole slows down (issue 21 item 10).

Fetzer & Scherer (IJRNC 2017), Ex. 5.7: ``G(s) = 40 / ((s + a)(s + 1)(s^2 + 0.8 s + 16))``
in negative feedback, the slow pole ``-a`` swept from 1e-2 to 1e-6 (the fastest pole has
``|s| = 4``). ``a = 0`` is not meaningful: ``A`` is then not Hurwitz and no sector
criterion applies (the loop is not asymptotically stable at ``k = 0``).

For each ``a``, in one process:

* circle and Popov: the proven ``k`` of the SDP route alone (what lurecert proved before
  the Riccati route), the proven ``k`` of ``certify_criterion`` (SDP, then the
  frequency-domain optimum proven through the Riccati equation), and the frequency-domain
  optimum computed here from the polynomials on a dense grid with local refinement
  (independent of lurecert's frequency route);
* Zames-Falb, default basis: the SDP search alone, and with the gridded LP of the basis
  proven by Riccati (the default); its LP estimate and the Hurwitz limit (an upper bound
  of every criterion). A Zames-Falb class optimum has no closed frequency-domain form, so
  the LP estimate of the same basis stands in for it. ``--wide`` adds ``--basis wide``
  (about 30 s per point for its LP basis selection).

    nice python benchmarks/bench_slow_poles.py [--wide] [--poles 1e-2,1e-3,...]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from corpus import circle_optimum, fs57, popov_optimum  # noqa: E402
from lurecert.api import as_lure_system  # noqa: E402
from lurecert.criteria import zf_wide  # noqa: E402
from lurecert.criteria.popov import _certify_lmi, certify_criterion  # noqa: E402
from lurecert.criteria.zames_falb import certify_zames_falb, default_basis  # noqa: E402
from lurecert.model.lure import hurwitz_limit  # noqa: E402

POLES = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
def _k(r) -> float:  # type: ignore[no-untyped-def]
    if not r.certified:
        return math.nan
    return math.inf if r.unbounded else float(r.k_max)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--wide", action="store_true", help="also run --basis wide (slow)")
    ap.add_argument("--poles", default=",".join(f"{a:g}" for a in POLES))
    args = ap.parse_args()
    poles = [float(x) for x in args.poles.split(",")]
    print("| a | criterion | SDP alone | proven | optimum | proven/optimum - 1 | status | s |")
    print("|---|---|---|---|---|---|---|---|")
    for a in poles:
        num, den = fs57(a)
        lure = as_lure_system((num, den))
        hl = hurwitz_limit(lure)
        for name, opt in (("circle", circle_optimum(num, den)),
                          ("popov", popov_optimum(num, den))):
            sdp = _certify_lmi(lure, name, hurwitz=hl)  # type: ignore[arg-type]
            t0 = time.perf_counter()
            r = certify_criterion(lure, name, hurwitz=hl)  # type: ignore[arg-type]
            dt = time.perf_counter() - t0
            print(f"| {a:g} | {name} | {_k(sdp):.7g} | {_k(r):.7g} | {opt:.7g} | "
                  f"{_k(r) / opt - 1:+.2e} | {r.status} | {dt:.2f} |")
        seed = certify_criterion(lure, "popov", hurwitz=hl)
        zf0 = certify_zames_falb(lure, hurwitz=hl, seed=seed, lp=None)
        t0 = time.perf_counter()
        zf = certify_zames_falb(lure, hurwitz=hl, seed=seed)
        dt = time.perf_counter() - t0
        b = default_basis(lure)
        lp = zf_wide.LPRoute(lure, b.poles, b.order, odd=False, use_q=True,
                         w=zf_wide.frequency_grid(lure))
        est = lp.limit(hl.k, float(seed.k_max)).k or math.nan
        print(f"| {a:g} | zames-falb (default basis) | {_k(zf0):.7g} | {_k(zf):.7g} | "
              f"LP {est:.7g} (Hurwitz {hl.k:.7g}) | {_k(zf) / est - 1:+.2e} | {zf.status} | "
              f"{dt:.2f} |")
        if args.wide:
            from lurecert.criteria.zames_falb import certify_zames_falb_basis

            t0 = time.perf_counter()
            w = certify_zames_falb_basis(lure, basis="wide", hurwitz=hl)
            dt = time.perf_counter() - t0
            k_lp = w.multiplier.get("k_lp") or math.nan
            print(f"| {a:g} | zames-falb (--basis wide, {w.multiplier.get('basis')}) | - | "
                  f"{_k(w):.7g} | LP {k_lp:.7g} | {_k(w) / k_lp - 1:+.2e} | {w.status} | "
                  f"{dt:.2f} |")


if __name__ == "__main__":
    main()
