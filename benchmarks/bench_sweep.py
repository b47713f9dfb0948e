"""Benchmark: sweeps and campaigns on a Dask LocalCluster of 1 and 2 processes vs a plain loop.

Sweep: 100 Popov points of the paper's case (Qc = diag(Kp, Dp, 0.01, 0.01), 10 x 10).
The baseline is a plain loop in this process over the same points
(``certify_case(parse_case_dict(doc), ("popov",))``, no Dask, no files). Then
``lurecert.explore.sweep.sweep`` on a warm ``LocalCluster`` (started and its workers' imports
done before the clock starts, as with an existing cluster) of 1 and of 2 processes,
writing its JSONL/CSV rows (fsync per row) and no plot. Reported: the wall-time ratio
2 workers / 1 worker (goal <= 0.6 on 2 cores) and the per-point overhead of the
1-worker sweep over the plain loop.

Campaign: 400 Popov examples of ``run_campaign`` on Dask (the same draws and result
whatever the worker count; this case certifies once, then one simulation per example)
against a plain in-process loop of ``evaluate_draw`` over the same draws.

The cluster start-up (processes plus imports) is timed separately. Every row and
campaign result is checked equal across the runs.

    python benchmarks/bench_sweep.py [--points-per-axis 10] [--examples 400] [--repeat 2]
"""

from __future__ import annotations

import os

# Dask's workers run single-threaded BLAS; give the in-process baseline the same.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import logging  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from lurecert.explore.properties import evaluate_draw, prepare_campaign, run_campaign  # noqa: E402
from lurecert.explore.sweep import RUN_COLUMNS, parse_sweep, sweep, sweep_points, warm_worker  # noqa: E402
from lurecert.model.case import load_case, parse_case_dict  # noqa: E402
from lurecert.pipeline import certify_case  # noqa: E402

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
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    from distributed import Client, LocalCluster

    tmp = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    spec = parse_sweep(spec_text(args.points_per_axis), path=str(tmp / "bench.toml"))
    points = sweep_points(spec)
    case = load_case(CASE)
    prepared = prepare_campaign(case, examples=args.examples, seed=0, criteria=("popov",))
    setup, draws = prepared.setup, prepared.draws

    clusters = {}
    start: dict[int, float] = {}
    for n in (1, 2):
        t0 = time.perf_counter()
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
        client = Client(cluster)
        client.run(warm_worker)
        start[n] = time.perf_counter() - t0
        clusters[n] = (cluster, client)

    # Rounds interleave the three ways, and the minimum over rounds is reported: on a shared
    # machine the other users' load only ever adds time.
    times: dict[str, list[float]] = {f"{w}-{n}": [] for w in ("sweep", "check") for n in (0, 1, 2)}
    busy: dict[int, list[float]] = {1: [], 2: []}
    per_point: dict[int, list[float]] = {1: [], 2: []}
    rows_ref = camp_ref = None
    try:
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            for p in points:
                res = certify_case(parse_case_dict(dict(p.doc)), ("popov",))
                assert res.results["popov"].certificate is not None
            times["sweep-0"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            for d in draws:
                evaluate_draw(setup, d)
            times["check-0"].append(time.perf_counter() - t0)
            for n, (_, client) in clusters.items():
                t0 = time.perf_counter()
                res = sweep(spec, client=client, out=tmp / f"w{n}", plot=False)
                wall = time.perf_counter() - t0
                times[f"sweep-{n}"].append(wall)
                busy[n].append(sum(r["seconds"] for r in res.rows) / (n * wall))
                per_point[n].append(sum(r["seconds"] for r in res.rows) / len(res.rows))
                if rows_ref is None:
                    rows_ref = strip(res.rows)
                assert strip(res.rows) == rows_ref and len(res.rows) == len(points)
                t0 = time.perf_counter()
                camp = run_campaign(case, client=client, examples=args.examples, seed=0,
                                    criteria=("popov",))
                times[f"check-{n}"].append(time.perf_counter() - t0)
                if camp_ref is None:
                    camp_ref = campaign_json(camp)
                assert campaign_json(camp) == camp_ref
    finally:
        for cluster, client in clusters.values():
            client.close()
            cluster.close()

    best = {k: min(v) for k, v in times.items()}
    npts, nex = len(points), args.examples
    print(f"sweep: {npts} Popov points of {CASE.name}; check: {nex} examples (seed 0); "
          f"minimum of {args.repeat} interleaved rounds")
    print(f"cluster start-up incl. worker imports: 1 worker {start[1]:.2f} s, "
          f"2 workers {start[2]:.2f} s (not in the times below)")
    print("| | plain loop | 1 worker | 2 workers | ratio 2/1 (goal <= 0.6) | overhead / item (1 worker) |")
    print("|---|---|---|---|---|---|")
    for name, n_items in (("sweep", npts), ("check", nex)):
        base, w1, w2 = best[f"{name}-0"], best[f"{name}-1"], best[f"{name}-2"]
        print(f"| {name} | {base:.2f} s ({1e3 * base / n_items:.1f} ms/item) | {w1:.2f} s | {w2:.2f} s "
              f"| **{w2 / w1:.2f}** | {1e3 * (w1 - base) / n_items:+.1f} ms |")
    print(f"sweep: time inside evaluate_point / (workers x wall): 1 worker "
          f"{max(busy[1]):.2f}, 2 workers {max(busy[2]):.2f} (1.0 = no overhead, no idle worker)")
    print("sweep: mean time inside evaluate_point per point, by round (ms): "
          + "; ".join(f"{n} worker(s) {[round(1e3 * t, 1) for t in per_point[n]]}" for n in (1, 2))
          + " (longer with 2 workers = the two processes got less CPU each, not executor overhead)")
    print("all rounds (s): " + ", ".join(f"{k} {[round(t, 2) for t in v]}" for k, v in times.items()))
    print(f"rows equal for 1 and 2 workers: yes; campaign result equal: yes "
          f"({camp_ref['examples']} examples, {camp_ref['certified']} certified, "
          f"passed={camp_ref['passed']})")


if __name__ == "__main__":
    main()
