"""Proven periodic orbits on the shipped impedance cases (figures of docs/design/orbit.md).

For each case: ``falsify`` (simulated upper end), then the orbit proven at the falsified
stiffness (seeded from the falsify counterexample state), then the continuation downwards
on the Newton system and the proof at its lowest point. Certificates are written to
``--out`` (default: do not write).

    python benchmarks/orbit_cases.py [CASE ...] [--out DIR]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from lurecert.explore.falsify import falsify
from lurecert.kernel.orbit import verify_periodic_orbit
from lurecert.model.case import load_case
from lurecert.orbit import lowest_proven_orbit, prove_periodic_orbit

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = [ROOT / "cases" / f"{n}.toml" for n in ("irb2000_joint1", "irb2000_kp5",
                                                  "irb2000_kp5_dp01")]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("cases", nargs="*", type=Path, default=DEFAULT)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    for path in args.cases:
        case = load_case(path)
        t0 = time.perf_counter()
        fr = falsify(case)
        t_f = time.perf_counter() - t0
        print(f"{case.name}: certified {fr.certified_k_max} ({fr.certified_by}), falsified "
              f"{fr.falsified_k} (simulated, {fr.simulations} simulations, {t_f:.1f} s)")
        if fr.falsified_k is None or fr.counterexample is None:
            continue
        ce = fr.counterexample
        xhat0 = ce.x0 if ce.xhat0 is None else ce.xhat0
        start = np.array([*ce.x0, *xhat0])
        t0 = time.perf_counter()
        r = prove_periodic_orbit(case, stiffness=fr.falsified_k, start=start)
        print(f"  at the falsified k: proven={r.proven} {r.reason} phases={r.orbit.phases} "
              f"period={r.orbit.period * 1e3:.3f} ms contraction={r.contraction:.3g} "
              f"stable={r.stable} ({time.perf_counter() - t0:.1f} s)")
        lo = lowest_proven_orbit(case, stiffness=fr.falsified_k, start=r.orbit)
        res = lo.result
        print(f"  continuation: lowest located {lo.lowest_located:.10g} ({lo.phases} phases, "
              f"grazes at {[round(g, 4) for g in lo.grazes]}, Newton lost at {lo.lost_at}), "
              f"lowest proven {lo.lowest_proven}, {lo.steps} Newton solves, {lo.seconds:.1f} s")
        if res is not None and res.certificate is not None:
            mods = sorted((abs(z) for z in res.floquet_multipliers), reverse=True)
            print(f"    multipliers |.| {[round(m, 4) for m in mods[:4]]}, subdivisions "
                  f"{res.subdivisions}, contraction {res.contraction:.3g}")
            out = verify_periodic_orbit(res.certificate.data)
            print(f"    verify_periodic_orbit: passed={out.passed} k={float(out.k):.10g}")
            if args.out is not None:
                dest = Path(args.out) / res.certificate.filename
                print(f"    wrote {res.certificate.write(dest)}")


if __name__ == "__main__":
    main()
