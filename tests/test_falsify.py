"""Falsification: a bouncing limit cycle bounds the true stability limit from above."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from lurecert.cli import app
from lurecert.explore.falsify import decay_ratio, falsify, is_falsifying
from lurecert.explore.simulate import simulate
from lurecert.model.case import load_case
from lurecert.model.lure import assemble

PAPER = Path(__file__).resolve().parent.parent / "cases" / "irb2000_joint1.toml"


@pytest.fixture(scope="module")
def paper():
    return load_case(PAPER)


@pytest.fixture(scope="module")
def result(paper):
    return falsify(paper, rtol=2e-3)


def test_sandwich_on_paper_case(paper, result):
    kh = assemble(paper).hurwitz.k
    assert result.hurwitz_limit == pytest.approx(kh)
    assert result.falsified_k is not None
    below = result.not_falsified_below
    assert result.certified_k_max <= below < result.falsified_k <= kh
    assert result.falsified_k - below <= 2 * 2e-3 * result.falsified_k
    s = result.sandwich()
    upper = "proven periodic orbit" if result.proven else "falsified"
    assert s.index("certified") < s.index("true limit") < s.index(upper) < s.index("Hurwitz")
    assert result.confirmed


def test_the_bouncing_cycle_is_proven_and_reverifies(result):
    # the simulated cycle becomes a theorem: a periodic orbit proven in interval arithmetic,
    # re-checked here from its certificate document alone by the trusted verifier
    import json

    from lurecert.kernel.verify import verify_certificate

    assert result.proven and result.orbit.certificate is not None
    out = verify_certificate(json.loads(result.orbit.certificate.to_json()))
    assert out.passed and float(out.k) == pytest.approx(result.falsified_k, rel=1e-12)
    assert result.to_json()["proven"] is True


def test_counterexample_replays_as_sustained_bouncing(paper, result):
    # Independent of the search: replay over a long horizon and look at the contact.
    cx = result.counterexample
    kw = dict(stiffness=result.falsified_k, location=cx.location, x0=list(cx.x0),
              xhat0=list(cx.xhat0) if cx.xhat0 is not None else None)
    sim = simulate(paper, t_end=12.0, **kw)
    assert not sim.converged
    late = sim.t > 11.0
    switches = [t for t in sim.switch_times if t > 11.0]
    assert len(switches) >= 6  # it keeps leaving and hitting the screen
    assert sim.F[late].min() == 0.0 and sim.F[late].max() > 2 * sim.equilibrium.force
    # and it is not a linear instability: the in-contact mode is Hurwitz there
    M = assemble(paper).lure.closed_loop_matrix(result.falsified_k)
    assert np.max(np.linalg.eigvals(M).real) < 0
    assert result.linear_unstable is False
    # solve_ivp (an independent integrator) sees the same bouncing
    iv = simulate(paper, t_end=1.0, method="ivp", **kw)
    ex = simulate(paper, t_end=1.0, **kw)
    assert len(iv.switch_times) == len(ex.switch_times) >= 6
    assert np.max(np.abs(iv.F - ex.F)) < 1e-6


def test_below_the_falsified_stiffness_the_cycle_start_decays(paper, result):
    cx = result.counterexample
    sim = simulate(paper, stiffness=result.not_falsified_below, location=cx.location,
                   x0=list(cx.x0), xhat0=list(cx.xhat0) if cx.xhat0 is not None else None)
    assert not is_falsifying(sim)


def test_decay_ratio_distinguishes_decay_from_sustained(paper):
    kh = assemble(paper).hurwitz.k
    grow = simulate(paper, stiffness=1.05 * kh, t_end=8.0)
    assert is_falsifying(grow) and decay_ratio(grow) >= 0.999
    slow = simulate(paper, stiffness=0.9 * kh, t_end=0.8)  # not converged yet, but decaying
    assert not slow.converged and not is_falsifying(slow)


def test_cli_falsify_json(tmp_path):
    r = CliRunner().invoke(app, ["falsify", str(PAPER), "--stiffness-range", "1400", "1700",
                                 "--rtol", "0.01", "--json", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    for key in ("certified_k_max", "hurwitz_limit", "falsified", "counterexample", "sandwich"):
        assert key in doc
    assert 1400 <= doc["falsified"] <= doc["hurwitz_limit"]
    if doc["proven"]:  # the orbit certificate goes to --out, never into the source tree
        assert Path(doc["certificate"]).parent == tmp_path
    assert set(doc["counterexample"]) >= {"stiffness", "location", "x0", "xhat0", "t_end",
                                          "replay"}
    r = CliRunner().invoke(app, ["falsify", str(PAPER), "--stiffness-range", "5", "1"])
    assert r.exit_code == 2
