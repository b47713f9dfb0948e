"""Coverage of the campaign's draws: stratified (current) against hypothesis' uniform floats.

The baseline is the former sampler, run in the same process: ``st.floats(0, k_max)`` for the
stiffness and ``st.floats(xc - |xc|, xc + |xc|)`` for the screen, drawn by hypothesis with
the same seed and number of examples. Reports distinct stiffnesses and (k, xc) pairs, draws
at the end points and within 10 % of the proven bound, and the ratio current / baseline.

    python benchmarks/bench_campaign_coverage.py [--examples 100] [--seed 0]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from hypothesis import HealthCheck, Phase, Verbosity, given, settings
from hypothesis import seed as hseed
from hypothesis import strategies as st

from lurecert.explore.properties import run_campaign
from lurecert.model.case import load_case

ROOT = Path(__file__).resolve().parent.parent


def baseline(k_hi: float, x_lo: float, x_hi: float, n: int, seed: int) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []

    @settings(max_examples=n, database=None, deadline=None, derandomize=False,
              verbosity=Verbosity.quiet, phases=(Phase.generate,),
              suppress_health_check=list(HealthCheck))
    @hseed(seed)
    @given(st.floats(0.0, k_hi, allow_nan=False), st.floats(x_lo, x_hi, allow_nan=False))
    def draw(k: float, xc: float) -> None:
        out.append((k, xc))

    draw()
    return out


def stats(pairs: list[tuple[float, float]], hi: float, x_case: float) -> dict[str, int]:
    ks = [k for k, _ in pairs]
    return {"draws": len(pairs), "distinct k": len(set(ks)), "distinct (k, xc)": len(set(pairs)),
            "k == 0": sum(k == 0 for k in ks), "k == k_max": sum(k == hi for k in ks),
            "xc == 0": sum(x == 0 for _, x in pairs),
            "xc == case xc": sum(x == x_case for _, x in pairs),
            "within 10 % of k_max": sum(k >= 0.9 * hi for k in ks)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--examples", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    case = load_case(ROOT / "cases" / "irb2000_joint1.toml")
    t0 = time.perf_counter()
    res = run_campaign(case, examples=args.examples, seed=args.seed)
    t_new = time.perf_counter() - t0
    hi = res.stiffness_range[1]
    x_lo, x_hi = res.location_range
    new = [(o.draw.stiffness, o.draw.location) for o in res.outcomes]
    old = baseline(hi, x_lo, x_hi, args.examples, args.seed)
    a, b = stats(new, hi, case.contact.location), stats(old, hi, case.contact.location)
    print(f"paper's case, {args.examples} examples, seed {args.seed}; range [0, {hi:.7g}] "
          f"({res.criterion}), campaign {t_new:.1f} s, passed {res.passed}")
    print(f"{'':24s}{'stratified':>12s}{'hyp. floats':>13s}{'ratio':>8s}")
    for key in a:
        r = f"{a[key] / b[key]:.2f}" if b[key] else "-"
        print(f"{key:24s}{a[key]:12d}{b[key]:13d}{r:>8s}")


if __name__ == "__main__":
    main()
