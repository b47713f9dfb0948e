"""`lurecert certify`: exit codes, JSON keys and certificate files."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from lurecert.cli import app

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "cases" / "irb2000_joint1.toml"
THIRD = ROOT / "cases" / "third_order.toml"


def run(*args: str):
    return CliRunner().invoke(app, list(args))


def test_paper_case_json(tmp_path: Path):
    res = run("certify", str(PAPER), "--json", "--out", str(tmp_path))
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    for key in ("case", "stiffness", "hurwitz_limit", "design", "criteria", "certified"):
        assert key in doc
    assert doc["case"] == "irb2000_joint1" and doc["stiffness"] == 5.0
    assert set(doc["design"]) >= {"L", "Kf"}
    assert len(doc["design"]["L"]) == 4 and doc["design"]["Kf"] == [270, 16700, 78, -1190]
    circle, popov = doc["criteria"]["circle"], doc["criteria"]["popov"]
    for entry in (circle, popov):
        assert set(entry) >= {"k_max", "unbounded", "certificate"}
        assert Path(entry["certificate"]).is_file()
        assert entry["k_max"] < doc["hurwitz_limit"]
    assert "q" in popov and popov["q"] >= 0
    assert circle["k_max"] <= popov["k_max"]
    assert doc["certified"] is True
    cert = json.loads(Path(popov["certificate"]).read_text())
    assert cert["meta"]["format"] == "lurecert-certificate" and cert["meta"]["version"] == 1
    assert cert["case"]["sha256"] == doc["case_sha256"]
    assert cert["sector"]["upper"] == popov["k_max"]
    assert cert["solver"]["status"] == "optimal"
    assert len(cert["system"]["A"]) == 8


def test_exit_3_when_not_certified(tmp_path: Path):
    case = tmp_path / "c.toml"
    case.write_text(THIRD.read_text().replace("stiffness = 6.0", "stiffness = 8.5"))
    res = run("certify", str(case), "--json", "--out", str(tmp_path / "o"))
    assert res.exit_code == 3
    doc = json.loads(res.stdout)
    assert doc["certified"] is False
    assert "design" not in doc
    assert doc["hurwitz_limit"] == pytest.approx(8.0)


def test_circle_only_not_certified_popov_certified(tmp_path: Path):
    res = run("certify", str(THIRD), "--criterion", "circle", "--json", "--out", str(tmp_path))
    assert res.exit_code == 3
    assert list(json.loads(res.stdout)["criteria"]) == ["circle"]
    res = run("certify", str(THIRD), "--criterion", "popov", "--json", "--out", str(tmp_path))
    assert res.exit_code == 0
    assert json.loads(res.stdout)["certified"] is True


def test_no_stiffness_means_nothing_to_check(tmp_path: Path):
    case = tmp_path / "c.toml"
    case.write_text('name = "so"\n[lure]\nnum = [1]\nden = [1, 1, 1]\n')
    res = run("certify", str(case), "--json", "--out", str(tmp_path))
    assert res.exit_code == 0
    doc = json.loads(res.stdout)
    assert doc["certified"] is None
    assert doc["hurwitz_limit"] is None
    assert doc["criteria"]["popov"]["k_max"] is None and doc["criteria"]["popov"]["unbounded"]
    assert doc["criteria"]["circle"]["unbounded"] is False
    assert math.isfinite(doc["criteria"]["circle"]["k_max"])


def test_usage_errors_exit_2(tmp_path: Path):
    assert run("certify").exit_code == 2
    assert run("certify", str(THIRD), "--criterion", "nyquist").exit_code == 2
    assert run("certify", str(THIRD), "--bogus").exit_code == 2


def test_table_output_real_process(tmp_path: Path):
    p = subprocess.run([sys.executable, "-m", "lurecert", "certify", str(THIRD), "--out",
                        str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "Popov" in p.stdout and "circle" in p.stdout and "CERTIFIED" in p.stdout
    assert "time-invariant" in p.stdout  # each criterion's assumption is stated
    assert sorted(f.name for f in tmp_path.iterdir()) == [
        "third_order-circle.json", "third_order-popov.json"]


def test_zames_falb_json_has_frequency_check(tmp_path: Path):
    res = run("certify", str(PAPER), "--criterion", "popov,zames-falb", "--json", "--out",
              str(tmp_path))
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    zf, popov = doc["criteria"]["zames-falb"], doc["criteria"]["popov"]
    assert zf["frequency_check"]["agrees"] is True and zf["frequency_check"]["minimum"] > 0
    # slope-restricted multipliers beat Popov by a wide margin here, and stay below Hurwitz
    assert 2 * popov["k_max"] < zf["k_max"] < doc["hurwitz_limit"]


def test_falsify_flag_sandwich(tmp_path: Path):
    res = run("certify", str(PAPER), "--criterion", "popov", "--falsify", "--json", "--out",
              str(tmp_path))
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    # a falsified stiffness is an upper bound on the true limit: above every proof,
    # below the Hurwitz limit (the bouncing contact fails before the linear loop does)
    assert doc["criteria"]["popov"]["k_max"] < doc["falsified"] < doc["hurwitz_limit"]
    bad = run("certify", str(THIRD), "--falsify", "--out", str(tmp_path / "x"))
    assert bad.exit_code == 1 and "impedance" in bad.stderr
    assert not (tmp_path / "x").exists()


def test_wide_basis_reports_the_proven_class_limit(tmp_path: Path):
    # 1/(s+1)^3: every multiplier class is capped by the Hurwitz limit 8 (textbook), and the
    # dual test must prove a limit just above the certified wide-basis bound
    res = run("certify", str(THIRD), "--criterion", "zames-falb", "--basis", "wide", "--json",
              "--out", str(tmp_path))
    assert res.exit_code == 0, res.output
    zf = json.loads(res.stdout)["criteria"]["zames-falb"]
    lim = zf["zames_falb_limit"]
    assert zf["basis"] == "wide" and zf["status"] == "verified"
    assert lim["status"] == "proven" and zf["k_max"] <= 8.0 <= lim["k"] <= 8.0 * (1 + 1e-4)
    assert run("certify", str(THIRD), "--basis", "widest").exit_code == 2
