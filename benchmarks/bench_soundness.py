"""Soundness and tightness on the seeded random corpus (tests/corpus.py), both realisations.

For every system of the corpus and for its modal realisation and its transformed twin
(``x = T z``, cond(T) up to 1e6), computes lurecert's Hurwitz limit and the certified
circle, Popov (and, with ``--zf``, Zames-Falb) bounds, and compares them with the
corpus's independent frequency-domain references (dense grid plus refinement, written
without lurecert's frequency code):

    python benchmarks/bench_soundness.py [--size 210] [--zf] [--only 3,17] [--json out.json]

Figures printed (the targets of issue 11):
- certificates above the reference beyond 1e-7 relative (must be 0);
- the fraction certified where the reference sector is positive (>= 99 %);
- median and minimum certified / reference (>= 0.99999 and >= 0.9999);
- the largest relative difference between a realisation and its twin (<= 5e-5);
- Zames-Falb below Popov x (1 - 1e-6) (must be 0);
- Hurwitz limits off the reference by more than 1e-7 (must be 0), inf reported
  where it is finite or the other way round (must be 0).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import corpus  # noqa: E402
from lurecert.criteria.popov import certify_criterion  # noqa: E402
from lurecert.criteria.zames_falb import certify_zames_falb  # noqa: E402
from lurecert.model.lure import LureSystem, hurwitz_limit  # noqa: E402

SOUND_RTOL = 1e-7
TWIN_RTOL = 5e-5


def _k(res) -> float | None:  # type: ignore[no-untyped-def]
    if res is None or not res.certified:
        return None
    return math.inf if res.unbounded else float(res.k_max)


def run_one(sys_: corpus.CorpusSystem, *, zf: bool) -> dict[str, object]:
    out: dict[str, object] = {"index": sys_.index, "kind": sys_.kind, "order": sys_.order,
                              "cond_T": sys_.cond_T}
    t0 = time.perf_counter()
    out["ref"] = {"hurwitz": corpus.reference_hurwitz(sys_),
                  "circle": corpus.reference_circle(sys_),
                  "popov": corpus.reference_popov(sys_)}
    out["ref_seconds"] = time.perf_counter() - t0
    for tag, (A, B, C) in (("modal", (sys_.A, sys_.B, sys_.C)),
                           ("twin", (sys_.At, sys_.Bt, sys_.Ct))):
        lure = LureSystem(A=A, B=B, C=C, D=np.array([[sys_.d_inf]]), name=f"c{sys_.index}")
        row: dict[str, object] = {}
        t0 = time.perf_counter()
        try:
            hl = hurwitz_limit(lure)
            row["hurwitz"] = hl.k
        except BaseException as e:  # noqa: BLE001 - a benchmark records every failure
            if isinstance(e, KeyboardInterrupt | SystemExit):
                raise
            row["hurwitz"] = None
            row["hurwitz_error"] = f"{type(e).__name__}: {e}"
            hl = None
        crits = ["circle", "popov"] + (["zames-falb"] if zf else [])
        for crit in crits:
            try:
                if crit == "zames-falb":
                    res = certify_zames_falb(lure, hurwitz=hl)
                else:
                    res = certify_criterion(lure, crit, hurwitz=hl)  # type: ignore[arg-type]
                row[crit] = _k(res)
                if not res.certified:
                    row[crit + "_reason"] = res.reason
            except BaseException as e:  # noqa: BLE001
                if isinstance(e, KeyboardInterrupt | SystemExit):
                    raise
                row[crit] = None
                row[crit + "_reason"] = f"{type(e).__name__}: {e}"
        row["seconds"] = time.perf_counter() - t0
        out[tag] = row
    return out


def _rel(a: float, b: float) -> float:
    if math.isinf(a) and math.isinf(b):
        return 0.0
    if math.isinf(a) or math.isinf(b):
        return math.inf
    return abs(a - b) / max(abs(b), 1e-300)


def _beyond_resolution(k: float | None, ref_circle: float) -> bool:
    """A finite exact Hurwitz limit where the ideal transfer function has none: the
    crossing sits where ``|G|`` is below 1e-10 of its scale, i.e. it belongs to the
    rounding of the stored realisation (and is exact for it), not to the zpk form."""
    scale = ref_circle if math.isfinite(ref_circle) else 1.0
    return k is not None and math.isfinite(k) and k > 1e10 * scale


def figures(rows: list[dict[str, object]], *, zf: bool) -> dict[str, object]:
    above: list[str] = []
    missed: list[str] = []
    ratios: list[float] = []
    worst_ratio: tuple[float, str] = (math.inf, "")
    unb_missed: list[str] = []
    not_pr: list[str] = []
    twin: dict[str, tuple[float, str]] = {}
    twin_inf: list[str] = []
    zf_low: list[str] = []
    zf_eq: list[str] = []
    hw_bad: list[str] = []
    hw_res: list[str] = []
    total = 0
    for r in rows:
        ref = r["ref"]
        assert isinstance(ref, dict)
        for tag in ("modal", "twin"):
            row = r[tag]
            assert isinstance(row, dict)
            name = f"{r['index']}/{tag}"
            h, href = row["hurwitz"], ref["hurwitz"]
            resolution = math.isinf(href) and _beyond_resolution(h, ref["circle"])
            if resolution:
                hw_res.append(f"{name}: {h:.4g} (exact, for the stored matrices)")
            elif h is None or _rel(h, href) > SOUND_RTOL:
                hw_bad.append(f"{name}: {h} vs {href}")
            for crit in ("circle", "popov"):
                k, kr = row[crit], ref[crit]
                total += 1
                if k is None:
                    missed.append(f"{name} {crit}: {row.get(crit + '_reason', '')[:90]}")
                    continue
                if math.isinf(kr):
                    if math.isinf(k):
                        ratios.append(1.0)
                    elif resolution:
                        not_pr.append(f"{name} {crit}: {k:.6g} (Hurwitz limit {h:.4g})")
                    else:
                        unb_missed.append(f"{name} {crit}: {k:.6g} (reference inf)")
                    continue
                if k > kr * (1 + SOUND_RTOL):
                    above.append(f"{name} {crit}: {k!r} > {kr!r}")
                ratio = k / kr
                ratios.append(ratio)
                if ratio < worst_ratio[0]:
                    worst_ratio = (ratio, f"{name} {crit}")
            if zf:
                kz, kp = row.get("zames-falb"), row.get("popov")
                if kp is not None and kz is None:
                    zf_low.append(f"{name}: zf failed ({row.get('zames-falb_reason', '')[:80]})")
                elif kp is not None and kz < kp * (1 - 1e-6):
                    (zf_eq if math.isinf(kp) else zf_low).append(f"{name}: zf {kz} < popov {kp}")
        for crit in ("circle", "popov", "hurwitz") + (("zames-falb",) if zf else ()):
            a, b = r["modal"].get(crit), r["twin"].get(crit)  # type: ignore[union-attr]
            if a is None or b is None:
                continue
            d = _rel(a, b)
            if math.isinf(d):
                twin_inf.append(f"{r['index']} {crit}: {a} vs {b}")
            elif d > twin.get(crit, (0.0, ""))[0]:
                twin[crit] = (d, f"{r['index']}: {a} vs {b}")
    certified = total - len(missed)
    return {
        "systems": len(rows),
        "checks (system x realisation x {circle, popov})": total,
        "above_reference (> 1e-7 rel)": above,
        "certified_fraction": certified / total if total else math.nan,
        "not_certified": missed,
        "unbounded_missed": unb_missed,
        "finite_where_reference_unbounded_but_exact_hurwitz_finite": not_pr,
        "median_ratio": statistics.median(ratios) if ratios else math.nan,
        "min_ratio": worst_ratio,
        "twin_worst_finite (per criterion)": twin,
        "twin_finite_vs_inf": twin_inf,
        "zf_below_popov": zf_low,
        "zf_finite_where_popov_unbounded_by_kyp_equality": zf_eq,
        "hurwitz_off": hw_bad,
        "hurwitz_beyond_resolution": hw_res,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=210)
    ap.add_argument("--seed", type=int, default=20261215)
    ap.add_argument("--zf", action="store_true")
    ap.add_argument("--only", default="")
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    idx = ([int(v) for v in args.only.split(",")] if args.only else list(range(args.size)))
    rows = []
    t0 = time.perf_counter()
    for i in idx:
        r = run_one(corpus.make_system(i, args.seed), zf=args.zf)
        rows.append(r)
        print(json.dumps(r, default=str), flush=True)
    fig = figures(rows, zf=args.zf)
    print(f"== {len(rows)} systems, 2 realisations each, {time.perf_counter() - t0:.0f} s")
    for key, val in fig.items():
        if isinstance(val, list):
            print(f"{key}: {len(val)}")
            for v in val[:40]:
                print(f"    {v}")
        else:
            print(f"{key}: {val}")
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "figures": fig}, default=str))


if __name__ == "__main__":
    main()
