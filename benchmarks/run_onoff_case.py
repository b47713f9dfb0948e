"""Search and rigorously check one on/off certificate (the runs of docs/design/onoff.md).

    PYTHONPATH=src python benchmarks/run_onoff_case.py cases/irb2000_joint1.toml 1265 \
        [--out DIR] [--probes 8] [--rounds 4]

Prints the SDP status, the sampled margin (not a proof), the wall time and the outcome of
``verify_onoff``; writes the certificate to ``DIR`` only when it passed.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from lurecert.criteria.onoff import attempt_onoff, reduce_case
from lurecert.model.case import load_case


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case")
    ap.add_argument("k", type=float)
    ap.add_argument("--out", default=None)
    ap.add_argument("--cells", type=int, default=60)
    ap.add_argument("--probes", type=int, default=8)
    ap.add_argument("--rounds", type=int, default=4)
    a = ap.parse_args()
    red = reduce_case(load_case(a.case))
    t0 = time.perf_counter()
    att, cert = attempt_onoff(red, a.k, n_cells=a.cells, probes=a.probes, rounds=a.rounds)
    o = att.outcome
    print(f"{a.case} k={a.k:g} sdp={att.sdp_status} sampled_margin={att.sampled_margin:.3g} "
          f"wall={time.perf_counter() - t0:.1f}s")
    if o is not None:
        print(f"  passed={o.passed} cells={o.cells} max_radius={o.max_radius:.3g} "
              f"min_margin={o.min_margin:.3g} {o.reason}")
    if cert is not None and a.out:
        dest = Path(a.out)
        print(f"  wrote {cert.write(dest / cert.filename if dest.is_dir() else dest)}")


if __name__ == "__main__":
    main()
