"""Benchmark: exact piecewise-linear integrator vs solve_ivp at equal accuracy; campaigns.

Same process, same draws of the paper's case (stiffness uniform in [1, 1.1 k_H]
so that draws include bouncing beyond the Hurwitz limit, arm start uniform
off the screen, velocities uniform): each draw is simulated with

* ``method="exact"`` (matrix exponentials, switches by root finding), and
* ``method="ivp"`` (Radau, switches as terminal events) at the loosest ``rtol``
  of a ladder whose error against the exact trajectory stays below the target
  ``--accuracy`` (1e-6 in position and force, the tests' agreement bound) on
  every draw of a calibration subset.

The accuracy of both is then checked on every draw, and the ratio of total
times is reported. The campaign throughput is ``lurecert check``'s examples/s
on the paper's case and on the uncertain-plant case.

    python benchmarks/bench_simulate.py [--draws N] [--t-end T] [--examples N]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from lurecert.explore.properties import run_campaign
from lurecert.explore.simulate import simulate
from lurecert.model.case import load_case
from lurecert.model.design import design_controller
from lurecert.model.lure import assemble

ROOT = Path(__file__).resolve().parent.parent
CASE = ROOT / "cases" / "irb2000_joint1.toml"
UNCERTAIN = ROOT / "cases" / "irb2000_uncertain.toml"
RTOLS = (1e-6, 1e-7, 1e-8, 1e-9, 1e-10)


def error(a, b) -> float:  # type: ignore[no-untyped-def]
    return float(max(np.max(np.abs(a.y - b.y)), np.max(np.abs(a.F - b.F))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=200)
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--accuracy", type=float, default=1e-6)
    ap.add_argument("--examples", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    case = load_case(CASE)
    asm = assemble(case)
    design = design_controller(case)
    kh = asm.hurwitz.k
    rng = np.random.default_rng(args.seed)
    draws = []
    for _ in range(args.draws):
        k = float(rng.uniform(1.0, 1.1 * kh))
        x3 = float(rng.uniform(-0.2, -0.06))
        x0 = [x3 + float(rng.uniform(-0.01, 0.01)), float(rng.uniform(-0.5, 0.5)), x3,
              float(rng.uniform(-0.5, 0.5))]
        draws.append((k, x0))

    def run(method: str, k: float, x0: list[float], rtol: float = 1e-10):  # type: ignore[no-untyped-def]
        return simulate(case, stiffness=k, x0=x0, t_end=args.t_end, method=method,  # type: ignore[arg-type]
                        design=design, rtol=rtol, atol=rtol * 1e-3)

    # Calibrate: loosest rtol that meets the accuracy on a subset.
    calib = draws[: max(5, args.draws // 20)]
    ref = [run("exact", k, x0) for k, x0 in calib]
    chosen = RTOLS[-1]
    for rtol in RTOLS:
        if all(error(run("ivp", k, x0, rtol), r) <= 0.1 * args.accuracy
               for (k, x0), r in zip(calib, ref, strict=True)):
            chosen = rtol
            break
    print(f"solve_ivp (Radau) rtol chosen for {args.accuracy:g} accuracy: {chosen:g}")

    t0 = time.perf_counter()
    ex = [run("exact", k, x0) for k, x0 in draws]
    t_exact = time.perf_counter() - t0
    # Time solve_ivp; if any draw misses the accuracy, tighten rtol and time again.
    for rtol in RTOLS[RTOLS.index(chosen):]:
        t0 = time.perf_counter()
        iv = [run("ivp", k, x0, rtol) for k, x0 in draws]
        t_ivp = time.perf_counter() - t0
        errs = [error(a, b) for a, b in zip(ex, iv, strict=True)]
        if max(errs) <= args.accuracy:
            break
        print(f"rtol {rtol:g}: {sum(e > args.accuracy for e in errs)} draws miss the target, "
              "tightening")
    n_sw = sum(len(r.switch_times) for r in ex)
    bouncing = sum(any(t >= 0.75 * args.t_end for t in r.switch_times) for r in ex)
    print(f"{args.draws} draws, t_end {args.t_end:g} s, {n_sw} contact switches, "
          f"{bouncing} still bouncing at the end")
    print(f"exact PWL : {t_exact:8.3f} s  ({1e3 * t_exact / args.draws:.2f} ms/draw)")
    print(f"solve_ivp : {t_ivp:8.3f} s  ({1e3 * t_ivp / args.draws:.2f} ms/draw, rtol {rtol:g})")
    print(f"max |exact - ivp| over all draws: {max(errs):.2e} (target {args.accuracy:g}); "
          f"within target: {sum(e <= args.accuracy for e in errs)}/{len(errs)}")
    print(f"ratio solve_ivp / exact: {t_ivp / t_exact:.1f}x")

    for path in (CASE, UNCERTAIN):
        # the re-certifying campaign (the uncertain case's default is the robust bound)
        res = run_campaign(load_case(path), examples=args.examples, seed=args.seed,
                           stiffness_bound="nominal")
        print(f"campaign {path.name}: {res.examples} examples in {res.seconds:.2f} s = "
              f"{res.examples / res.seconds:.1f} examples/s ({res.certifications} "
              f"certifications, {len(res.violations)} violations)")


if __name__ == "__main__":
    main()
