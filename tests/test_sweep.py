"""Sweeps and parallel campaigns on a real dask.distributed LocalCluster (2 processes)."""

from __future__ import annotations

import json
import logging
from fractions import Fraction
from pathlib import Path

import pytest
from typer.testing import CliRunner

from lurecert.cli import app
from lurecert.explore.properties import run_campaign
from lurecert.explore.sweep import (
    RUN_COLUMNS,
    SweepError,
    load_sweep,
    parse_axis_key,
    parse_sweep,
    sweep,
    sweep_map,
    sweep_plot,
    sweep_points,
)
from lurecert.model.case import load_case
from lurecert.pipeline import certify_case

distributed = pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parent.parent
CASES = ROOT / "cases"
CERTS = ROOT / "certificates"
PAPER = CASES / "irb2000_joint1.toml"

# The paper's three designs of Figs. 3-4 and (10, 0.1): Qc = diag(Kp, Dp, 0.01, 0.01).
SMALL = f"""
name = "small"
case = "{PAPER}"
criteria = ["popov"]
[axes]
"controller.Q[0]" = [5, 10]
"controller.Q[1]" = [0.1, 1]
"""
SHIPPED = {(5, 0.1): "irb2000_kp5_dp01", (5, 1): "irb2000_kp5", (10, 1): "irb2000_joint1"}


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=":0", silence_logs=logging.ERROR)
    cl = distributed.Client(cluster)
    yield cl
    cl.close()
    cluster.close()


@pytest.fixture(scope="module")
def small_rows(client, tmp_path_factory):
    out = tmp_path_factory.mktemp("small")
    spec = parse_sweep(SMALL, path=str(out / "small.toml"))
    return sweep(spec, client=client, out=out)


def _strip(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in RUN_COLUMNS}


def test_axis_keys():
    assert parse_axis_key("controller.Q[0]") == ("controller", "Q", 0)
    assert parse_axis_key("observer.butterworth.radius") == ("observer", "butterworth", "radius")
    assert parse_axis_key('uncertainty."A[1][0]"') == ("uncertainty", "A[1][0]")
    assert parse_axis_key("plant.A[1][0]") == ("plant", "A", 1, 0)
    for bad in ("controller..Q", "controller.Q[x]", "controller.Q[0]x", ""):
        with pytest.raises(SweepError):
            parse_axis_key(bad)


def test_grid_values_and_validation(tmp_path: Path):
    spec = parse_sweep(f"""
case = "{PAPER}"
[axes]
"controller.Q[1]" = {{ logspace = [-1, 1], num = 3 }}
"contact.location" = {{ linspace = [-0.06, -0.04], num = 3 }}
"contact.stiffness" = [1, 2]
""", path=str(tmp_path / "g.toml"))
    assert spec.name == "g" and spec.size == 18 and spec.criteria == ("circle", "popov")
    assert spec.axes[0].values == pytest.approx((0.1, 1.0, 10.0))
    pts = sweep_points(spec)
    assert [p.index for p in pts] == list(range(18))
    assert pts[-1].doc["controller"]["Q"] == [10, pytest.approx(10.0), 0.01, 0.01]
    assert pts[1].doc["contact"]["stiffness"] == 2
    assert pts[2].doc["contact"]["location"] == pytest.approx(-0.05)
    # the base document is not edited
    assert spec.base["controller"]["Q"] == [10, 1, 0.01, 0.01]

    # the first bad point is named, before any work
    bad = parse_sweep(f"""
case = "{PAPER}"
[axes]
"controller.Q[1]" = [1, 2]
"controller.Q[0]" = [5, -1, -2]
""", path="bad.toml")
    with pytest.raises(SweepError, match=r"point 1 \(controller.Q\[1\]=1, controller.Q\[0\]=-1\): "
                       r"controller.Q: must be positive semidefinite"):
        sweep_points(bad)
    with pytest.raises(SweepError, match=r"axes.controller.Q\[7\]: index 7 out of range"):
        sweep_points(parse_sweep(f'case = "{PAPER}"\n[axes]\n"controller.Q[7]" = [1]\n'))
    with pytest.raises(SweepError, match="point 0 .*controller.gain: unknown key"):
        sweep_points(parse_sweep(f'case = "{PAPER}"\n[axes]\n"controller.gain" = [1]\n'))
    for text, msg in [
        (f'case = "{PAPER}"\n[axes]\n', "axes: missing or empty"),
        (f'case = "{PAPER}"\ncriteria = ["nyquist"]\n[axes]\n"contact.stiffness" = [1]\n', "criteria"),
        (f'case = "{PAPER}"\n[axes]\n"contact.stiffness" = {{ linspace = [0, 1] }}\n', r"num=None"),
        (f'case = "{PAPER}"\nworkers = 2\n[axes]\n"contact.stiffness" = [1]\n', "workers: unknown key"),
        ('case = "nope.toml"\n[axes]\n"contact.stiffness" = [1]\n', "cannot read base case"),
    ]:
        with pytest.raises(SweepError, match=msg):
            parse_sweep(text, path=str(tmp_path / "x.toml"))


def test_uncertainty_axis_creates_the_table():
    spec = parse_sweep(f'case = "{PAPER}"\n[axes]\n"uncertainty.J2" = [0.1, 0.2]\n')
    pts = sweep_points(spec)
    assert pts[1].doc["uncertainty"] == {"J2": 0.2} and "uncertainty" not in spec.base


def test_spot_checks_against_shipped_certificates(small_rows):
    """The paper's designs equal the shipped certificates (independent artifacts) and certify."""
    rows = {(r["controller.Q[0]"], r["controller.Q[1]"]): r for r in small_rows.rows}
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows.values())
    for design, name in SHIPPED.items():
        cert = json.loads((CERTS / f"{name}-popov.json").read_text())
        r = rows[design]
        assert Fraction(r["popov.k_exact"]) == Fraction(cert["sector"]["upper_exact"])
        assert r["popov.k_max"] == cert["sector"]["upper"]
        res = certify_case(load_case(CASES / f"{name}.toml"), ("popov",))
        assert r["hurwitz_limit"] == res.assembly.hurwitz.k
        assert r["popov.k_max"] == res.results["popov"].k_max
    # the paper: Kp = 10 certifies a stiffer screen than Kp = 5, Dp = 1 than Dp = 0.1
    assert rows[(10, 1)]["popov.k_max"] > rows[(5, 1)]["popov.k_max"] > rows[(5, 0.1)]["popov.k_max"]
    assert small_rows.best()["point"] == 3
    # each row was computed on a Dask worker of the cluster
    assert all(r["worker"].startswith("tcp://") for r in small_rows.rows)


def test_resume_runs_only_the_missing_points(client, small_rows, tmp_path: Path):
    spec = parse_sweep(SMALL, path=str(tmp_path / "small.toml"))
    jsonl, csv_path = tmp_path / "small.jsonl", tmp_path / "small.csv"
    lines = small_rows.files["jsonl"].read_text().splitlines(keepends=True)
    # a run killed while writing its third row: two whole lines, half of the third
    jsonl.write_text(lines[0] + lines[1] + lines[2][: len(lines[2]) // 2])
    csv_path.write_text("point,garbage\n0,1")
    seen: list[int] = []
    res = sweep(spec, client=client, out=tmp_path, resume=True,
                progress=lambda done, total: seen.append(done))
    assert res.resumed == 2 and seen[0] == 2 and seen[-1] == 4
    assert [r["point"] for r in res.rows] == [0, 1, 2, 3]
    # the two finished rows are kept as they were (their timings too), the others re-run
    assert res.rows[0] == json.loads(lines[0]) and res.rows[1] == json.loads(lines[1])
    assert [_strip(r) for r in res.rows] == [_strip(r) for r in small_rows.rows]
    assert len(jsonl.read_text().splitlines()) == 4
    header, *body = csv_path.read_text().splitlines()
    assert header.split(",") == list(spec.columns())
    assert [b.split(",")[0] for b in body] == ["0", "1", "2", "3"]
    # a resume with everything done runs nothing (no cluster needed)
    again = sweep(spec, out=tmp_path, resume=True)
    assert again.resumed == 4 and again.workers == 0
    # rows of another sweep are refused
    other = parse_sweep(SMALL.replace("[5, 10]", "[6, 10]"), path=str(tmp_path / "small.toml"))
    with pytest.raises(SweepError, match="other axis values"):
        sweep(other, out=tmp_path, resume=True)


def test_a_failing_point_is_a_row(client, tmp_path: Path):
    spec = parse_sweep(f"""
case = "{PAPER}"
criteria = ["popov"]
[axes]
"observer.Kf[0]" = [270, -1000]
""", path=str(tmp_path / "kf.toml"))
    res = sweep(spec, client=client, out=tmp_path)
    ok, bad = res.rows
    assert ok["status"] == "ok" and ok["popov.k_max"] == 209.3122
    assert bad["status"] == "error" and "unstable at k = 0" in bad["reason"]
    assert bad["popov.k_max"] is None and bad["best_k_max"] is None
    assert res.errors == (bad,) and (tmp_path / "kf.png").is_file()


def test_cli_on_an_existing_scheduler(client, tmp_path: Path):
    spec = tmp_path / "s.toml"
    spec.write_text(SMALL.replace('"controller.Q[1]" = [0.1, 1]\n', ""))
    res = CliRunner().invoke(app, ["sweep", str(spec), "--scheduler", client.scheduler.address,
                                   "--out", str(tmp_path / "o"), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["finished"] == 2 and doc["best"]["controller.Q[0]"] == 10
    assert doc["best"]["popov.k_max"] == 209.3122 and Path(doc["files"]["plot"]).is_file()
    text = CliRunner().invoke(app, ["sweep", str(spec), "--scheduler", client.scheduler.address,
                                    "--out", str(tmp_path / "o"), "--resume"])
    assert text.exit_code == 0 and "best point 1: controller.Q[0] = 10: popov k_max = 209.3122" in text.stdout
    usage = CliRunner().invoke(app, ["sweep", str(spec), "--workers", "2", "--scheduler", "tcp://x:1"])
    assert usage.exit_code == 2
    spec.write_text(SMALL.replace("[5, 10]", "[5, -10]"))
    bad = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "b")])
    assert bad.exit_code == 1 and "point 2" in bad.output and not (tmp_path / "b").exists()


def test_plots(small_rows, tmp_path: Path):
    two = sweep_plot(small_rows)
    assert len(two.axes) == 1 and two.axes[0].get_xlabel() == "controller.Q[0]"
    # the same map from the JSONL file alone (what a report gets)
    from_file = sweep_map(small_rows.files["jsonl"])
    assert from_file.axes[0].get_ylabel() == "controller.Q[1]"
    img_a, img_b = (h.axes[0].images[0].get_array() for h in (two, from_file))
    assert img_a.tolist() == img_b.tolist()
    assert sorted(v for v in img_a.compressed().tolist()) == sorted(
        r["popov.k_max"] for r in small_rows.rows)
    one = parse_sweep(SMALL.replace('"controller.Q[1]" = [0.1, 1]\n', ""), path="one.toml")
    three = parse_sweep(SMALL + '"controller.c" = [0.01, 0.02]\n', path="three.toml")
    for spec, panels in ((one, 1), (three, 2)):
        from lurecert.explore.sweep import SweepResult, evaluate_point

        rows = tuple(evaluate_point(p.doc, index=p.index, values=p.values,
                                    axis_keys=[a.key for a in spec.axes], criteria=spec.criteria)
                     for p in sweep_points(spec)[:3])
        handle = sweep_plot(SweepResult(spec=spec, rows=rows))
        assert len(handle.axes) == panels


CAMPAIGN = dict(examples=6, seed=7, tail_tolerance=1e-15, shrink_budget=12, criteria=("popov",))


def _campaign_json(res) -> dict:
    d = res.to_json()
    d.pop("seconds")
    d.pop("examples_per_second")
    return d


@pytest.fixture(scope="module")
def violated(client):
    # an impossible tail tolerance makes every certified draw a violation: exercises shrinking
    return run_campaign(load_case(PAPER), client=client, chunk_size=1, **CAMPAIGN)


def test_campaign_violation_is_shrunk_the_same_for_any_chunking(client, violated):
    b = run_campaign(load_case(PAPER), client=client, chunk_size=4, **CAMPAIGN)
    assert _campaign_json(violated) == _campaign_json(b)
    a = violated
    assert not a.passed and a.examples == 1 and a.violations[0].draw == a.outcomes[0].draw
    cx = a.counterexample.draw
    # shrunk towards the simplest draw: lower stiffness, the case's screen and state
    assert cx.stiffness <= a.outcomes[0].draw.stiffness
    assert abs(cx.location + 0.05) <= abs(a.outcomes[0].draw.location + 0.05)
    assert a.counterexample.violation


def test_campaign_passes_and_has_the_json_of_check(client):
    case = load_case(PAPER)
    # one engine: the Dask executor gives the serial campaign, draw for draw
    par = run_campaign(case, client=client, examples=8, seed=1, criteria=("popov",))
    ser = run_campaign(case, examples=8, seed=1, criteria=("popov",))
    assert par.passed and par.examples == 8 and par.certified == 8
    assert _campaign_json(par) == _campaign_json(ser)
    assert par.to_json()["nominal_k_max"] == 209.3122  # the paper case's Popov bound
    with pytest.raises(ValueError, match="seed=-1"):
        run_campaign(case, client=client, examples=2, seed=-1)


def test_robust_campaign_stays_serial(client):
    """The robust bound's exact sub-box certificates do not travel to workers: refused
    before any work, naming the option."""
    uncertain = load_case(ROOT / "cases" / "irb2000_uncertain.toml")
    with pytest.raises(ValueError, match="stiffness_bound='nominal'"):
        run_campaign(uncertain, examples=2, client=client)


def test_check_cli_on_an_existing_scheduler(client):
    args = ["check", str(PAPER), "-n", "4", "--seed", "2", "--scheduler", client.scheduler.address, "--json"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["examples"] == 4 and doc["passed"] and doc["seed"] == 2 and doc["counterexample"] is None
    viol = CliRunner().invoke(app, args + ["--tail-tolerance", "1e-15"])
    assert viol.exit_code == 3
    cx = json.loads(viol.stdout)["counterexample"]
    assert cx["replay"].startswith("lurecert simulate ") and "--tail-tolerance 1e-15" in cx["replay"]
    assert CliRunner().invoke(app, args + ["--workers", "2"]).exit_code == 2


def test_shipped_sweep_file_contains_the_paper_designs():
    spec = load_sweep(ROOT / "sweeps" / "kp_dp.toml")
    grid = {tuple(p.doc["controller"]["Q"]) for p in sweep_points(spec)}
    for kp, dp in SHIPPED:
        assert (kp, dp, 0.01, 0.01) in grid


def test_one_worker_gives_the_same_rows_and_campaign(client, small_rows, violated, tmp_path: Path):
    """Last in the file: retires one of the two workers (a warm one stays)."""
    client.retire_workers(n=1)
    client.wait_for_workers(1)
    assert len(client.nthreads()) == 1
    one = sweep(small_rows.spec, client=client, out=tmp_path, plot=False, chunk_size=3)
    assert one.workers == 1 and small_rows.workers == 2
    assert [_strip(r) for r in one.rows] == [_strip(r) for r in small_rows.rows]
    # the files are rewritten in point order at the end: equal up to the run columns
    a = [_strip(json.loads(x)) for x in small_rows.files["jsonl"].read_text().splitlines()]
    b = [_strip(json.loads(x)) for x in (tmp_path / "small.jsonl").read_text().splitlines()]
    assert a == b == [_strip(r) for r in one.rows]
    c1 = run_campaign(load_case(PAPER), client=client, chunk_size=2, **CAMPAIGN)
    assert _campaign_json(c1) == _campaign_json(violated)


@pytest.mark.slow
def test_interrupted_cli_run_loses_no_row_and_resumes(tmp_path: Path):
    """Ctrl-C (SIGINT) a real `lurecert sweep --workers 1`, then --resume finishes the rest."""
    import os
    import signal
    import subprocess
    import sys
    import time

    spec = tmp_path / "k.toml"
    spec.write_text(f'case = "{PAPER}"\ncriteria = ["popov"]\n[axes]\n'
                    '"controller.Q[0]" = {{ linspace = [4, 15], num = 12 }}\n'.replace("{{", "{")
                    .replace("}}", "}"))
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "lurecert", "sweep", str(spec), "--workers", "1", "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    jsonl = out / "k.jsonl"
    deadline = time.monotonic() + 50
    while time.monotonic() < deadline and proc.poll() is None:
        if jsonl.exists() and jsonl.read_text().count("\n") >= 1:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=50)
    kept = [json.loads(x) for x in jsonl.read_text().splitlines() if x.endswith("}")]
    if proc.returncode == 0:
        pytest.skip("the sweep finished before it could be interrupted")
    assert proc.returncode in (1, 130), err  # 130: click reports the KeyboardInterrupt itself
    assert 1 <= len(kept) < 12
    done = subprocess.run(cmd + ["--resume", "--json"], env=env, capture_output=True, timeout=120)
    assert done.returncode == 0, done.stderr
    doc = json.loads(done.stdout)
    assert doc["resumed"] == len(kept) and doc["finished"] == 12
    rows = {r["point"]: r for r in doc["rows"]}
    for r in kept:  # the finished rows are kept as they were, timing and worker included
        assert rows[r["point"]] == r
