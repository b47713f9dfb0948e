"""Benchmark: proving the paper's bouncing periodic orbit vs the simulations it replaces.

All in one process on the same machine:

- ``locate``: seed by simulation plus float Newton (:func:`lurecert.orbit.locate_periodic_orbit`,
  from a state on the cycle, as ``falsify`` leaves it);
- ``prove``: the interval proof from the located orbit (polish in ``arb``, Krawczyk,
  cell checks; :func:`lurecert.orbit.prove_periodic_orbit` minus locating);
- ``verify``: :func:`lurecert.kernel.orbit.verify_periodic_orbit` of the certificate (the whole
  proof redone from the file);
- baselines: one ``simulate`` of the loop over ``falsify``'s 5 s horizon (exact integrator; the
  falsification needs dozens of them and proves nothing), and one float matrix exponential of
  the 9 x 9 augmented contact matrix (``lurecert.explore.simulate.expm_small``, the exact
  integrator's Pade-13; ``scipy.linalg.expm`` is printed too, but its BLAS threads make it
  vary 50x on a loaded machine, so it is no yardstick).

    python benchmarks/bench_orbit.py [--repeat N]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from lurecert.explore.simulate import expm_small, simulate
from lurecert.kernel.orbit import verify_periodic_orbit
from lurecert.model.case import load_case
from lurecert.model.lure import assemble
from lurecert.orbit import locate_periodic_orbit, prove_periodic_orbit

ROOT = Path(__file__).resolve().parent.parent
CASE = ROOT / "cases" / "irb2000_joint1.toml"
K = 1326.4


def median_seconds(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    case = load_case(CASE)
    lure = assemble(case).lure
    first = prove_periodic_orbit(case, stiffness=K)  # seeds by simulation
    if not first.proven or first.certificate is None:
        raise SystemExit(f"the orbit was not proven: {first.reason}")
    orbit = first.orbit
    start = np.asarray(orbit.switching_point) * (1 + 1e-3)  # near the cycle, not on it
    doc = json.loads(first.certificate.to_json())

    t_locate = median_seconds(lambda: locate_periodic_orbit(
        case, stiffness=K, location=orbit.location, start=start), args.repeat)
    t_prove = median_seconds(lambda: prove_periodic_orbit(
        case, stiffness=K, start=orbit), args.repeat)
    t_verify = median_seconds(lambda: verify_periodic_orbit(doc), args.repeat)
    z0 = np.asarray(orbit.switching_point)
    t_sim = median_seconds(lambda: simulate(case, stiffness=K, location=orbit.location,
                                            x0=list(z0[:4]), xhat0=list(z0[4:]), t_end=5.0),
                           args.repeat)
    A, B, C = (np.asarray(m) for m in (lure.A, lure.B, lure.C))
    aug = np.zeros((9, 9))
    aug[:8, :8] = A - K * B @ C
    aug[:8, 8] = K * orbit.location * B[:, 0]
    T0 = orbit.durations[0]
    t_expm = median_seconds(lambda: [expm_small(aug * T0) for _ in range(100)],
                            args.repeat) / 100
    t_scipy = median_seconds(lambda: [sla.expm(aug * T0) for _ in range(20)], args.repeat) / 20

    print(f"paper case, k = {K} N/rad: orbit proven, period {orbit.period * 1e3:.2f} ms, "
          f"Krawczyk contraction {first.contraction:.3f}, subdivisions {first.subdivisions}, "
          f"precision {first.precision} bits")
    rows = [("locate (Newton from a nearby state)", t_locate),
            ("prove (polish + Krawczyk + cell checks)", t_prove),
            ("verify_periodic_orbit (from the file)", t_verify),
            ("baseline: one 5 s simulate (exact integrator)", t_sim),
            ("baseline: one float expm_small of the 9x9 augmented matrix", t_expm),
            ("  (scipy.linalg.expm of the same, for reference)", t_scipy)]
    for name, t in rows:
        print(f"  {name:55s} {t * 1e3:10.2f} ms")
    print(f"  ratio prove / one simulate: {t_prove / t_sim:.2f}x; verify / one simulate: "
          f"{t_verify / t_sim:.2f}x; verify / one float expm: {t_verify / t_expm:.0f}x")


if __name__ == "__main__":
    main()
