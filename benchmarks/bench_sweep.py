"""Benchmark: sweeps and campaigns on a Dask LocalCluster of 1 and 2 processes vs a plain loop.

Sweep: 100 Popov points of the paper's case (Qc = diag(Kp, Dp, 0.01, 0.01), 10 x 10).
The baseline is a plain loop in this process over the same points
(``certify_case(parse_case_dict(doc), ("popov",))``, no Dask, no files). Then
``lurecert.sweep.sweep`` on a warm ``LocalCluster`` (started and its workers' imports
done before the clock starts, as with an existing cluster) of 1 and of 2 processes,
writing its JSONL/CSV rows (fsync per row) and no plot. Reported: the wall-time ratio
2 workers / 1 worker (goal <= 0.6 on 2 cores) and the per-point overhead of the
1-worker sweep over the plain loop.

Campaign: 400 examples of ``run_campaign_parallel`` (the same draws whatever the
worker count; this case certifies once, then one simulation per example) against a
plain in-process loop of ``evaluate_draw`` over the same draws.

The cluster start-up (processes plus imports) is timed separately. Every row and
campaign result is checked equal across the runs.

    python benchmarks/bench_sweep.py [--points-per-axis 10] [--examples 400] [--repeat 1]
"""

from __future__ import annotations

import argparse
import logging
import statistics
import tempfile
import time
from pathlib import Path

from lurecert.campaign_parallel import campaign_setup, draw_examples, evaluate_draw, run_campaign_parallel
from lurecert.case import load_case, parse_case_dict
from lurecert.pipeline import certify_case
from lurecert.sweep import RUN_COLUMNS, parse_sweep, sweep, sweep_points, warm_worker

ROOT = Path(__file__).resolve().parent.parent
CASE = ROOT / "cases" / "irb2000_joint1.toml"


def spec_text(n: int) -> str:
    return (f'name = "bench"\ncase = "{CASE}"\ncriteria = ["popov"]\n[axes]\n'
            f'"controller.Q[0]" = {{ linspace = [2, 20], num = {n} }}\n'
            f'"controller.Q[1]" = {{ logspace = [-1, 0.5], num = {n} }}\n')


def strip(rows):  # type: ignore[no-untyped-def]
    return [{k: v for k, v in r.items() if k not in RUN_COLUMNS} for r in rows]


def campaign_json(res):  # type: ignore[no-untyped-def]
    d = res.to_json()
    d.pop("seconds")
    d.pop("examples_per_second")
    return d


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points-per-axis", type=int, default=10)
    ap.add_argument("--examples", type=int, default=400)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    from distributed import Client, LocalCluster

    tmp = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    spec = parse_sweep(spec_text(args.points_per_axis), path=str(tmp / "bench.toml"))
    points = sweep_points(spec)
    case = load_case(CASE)
    setup = campaign_setup(case)
    draws = draw_examples(setup, examples=args.examples, seed=0)

    loop_s, loop_c = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        for p in points:
            res = certify_case(parse_case_dict(dict(p.doc)), ("popov",))
            assert res.results["popov"].certificate is not None
        loop_s.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        for d in draws:
            evaluate_draw(setup, d)
        loop_c.append(time.perf_counter() - t0)

    walls: dict[int, dict[str, float]] = {}
    rows_ref = camp_ref = None
    for n in (1, 2):
        t0 = time.perf_counter()
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
        client = Client(cluster)
        client.run(warm_worker)
        start = time.perf_counter() - t0
        ts, tc = [], []
        try:
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                res = sweep(spec, client=client, out=tmp / f"w{n}", plot=False)
                ts.append(time.perf_counter() - t0)
                if rows_ref is None:
                    rows_ref = strip(res.rows)
                assert strip(res.rows) == rows_ref and len(res.rows) == len(points)
                t0 = time.perf_counter()
                camp = run_campaign_parallel(case, client=client, examples=args.examples, seed=0)
                tc.append(time.perf_counter() - t0)
                if camp_ref is None:
                    camp_ref = campaign_json(camp)
                assert campaign_json(camp) == camp_ref
        finally:
            client.close()
            cluster.close()
        walls[n] = {"start": start, "sweep": statistics.median(ts), "check": statistics.median(tc)}

    npts, nex = len(points), args.examples
    ls, lc = statistics.median(loop_s), statistics.median(loop_c)
    print(f"sweep: {npts} Popov points of {CASE.name}; check: {nex} examples (seed 0)")
    print(f"cluster start-up incl. worker imports: 1 worker {walls[1]['start']:.2f} s, "
          f"2 workers {walls[2]['start']:.2f} s (not in the times below)")
    print("| | plain loop | 1 worker | 2 workers | ratio 2/1 (goal <= 0.6) | overhead / item (1 worker) |")
    print("|---|---|---|---|---|---|")
    for name, base, n_items in (("sweep", ls, npts), ("check", lc, nex)):
        w1, w2 = walls[1][name], walls[2][name]
        print(f"| {name} | {base:.2f} s ({1e3 * base / n_items:.1f} ms/item) | {w1:.2f} s | {w2:.2f} s "
              f"| **{w2 / w1:.2f}** | {1e3 * (w1 - base) / n_items:+.1f} ms |")
    print(f"rows equal for 1 and 2 workers: yes; campaign result equal: yes "
          f"({camp_ref['examples']} examples, {camp_ref['certified']} certified, "
          f"passed={camp_ref['passed']})")


if __name__ == "__main__":
    main()
