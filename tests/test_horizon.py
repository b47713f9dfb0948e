"""``simulate``'s horizon rule: at least 14 time constants of the slower linear mode.

A case whose ``[simulation] t_end`` is too short for its slowest mode would label a
certified, converging loop as failing; the rule (the campaign's) extends it and says so.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from lurecert.cli import main
from lurecert.explore.simulate import simulate
from lurecert.model.case import load_case
from lurecert.model.lure import assemble

ROOT = Path(__file__).resolve().parent.parent
PAPER_TEXT = (ROOT / "cases" / "irb2000_joint1.toml").read_text()


@pytest.fixture
def short_case(write_case):
    text, n = re.subn(r"^t_end = 5\.0", "t_end = 0.5", PAPER_TEXT, flags=re.M)
    assert n == 1
    return write_case(text)


def test_short_horizon_is_extended_to_14_time_constants(short_case):
    c = load_case(short_case)
    lure = assemble(c).lure
    k = c.contact.stiffness
    A, B, C = (np.asarray(m) for m in (lure.A, lure.B, lure.C))
    # slowest decay rate of the free loop and of the loop in permanent contact
    sigma = min(-np.linalg.eigvals(A).real.max(), -np.linalg.eigvals(A - k * B @ C).real.max())
    fixed = simulate(c, t_end=0.5)
    assert not fixed.converged  # 0.5 s is too short: the fixed horizon calls it failing
    r = simulate(c)
    assert r.horizon_extended and r.requested_t_end == 0.5
    assert r.t[-1] == pytest.approx(14.0 / sigma, abs=2e-3)  # output grid of 1 ms
    assert r.converged
    assert r.to_json()["horizon_extended"] is True


def test_given_t_end_is_kept_and_cli_says_when_extended(short_case, capsys):
    c = load_case(short_case)
    assert not simulate(c, t_end=0.5).horizon_extended
    with pytest.raises(SystemExit) as exc:
        main(["simulate", str(short_case)])
    out = capsys.readouterr().out
    assert exc.value.code == 0
    assert "horizon extended from 0.5 s to 5.27" in out and "CONVERGED" in out
    with pytest.raises(SystemExit) as exc:
        main(["simulate", str(short_case), "--t-end", "0.5"])
    out = capsys.readouterr().out
    assert exc.value.code == 3 and "horizon extended" not in out
