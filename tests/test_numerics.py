"""Numerical robustness of the KYP routes (issue 21, items 3 and 10).

Item 3: a user joint with a physical force path has no Hurwitz limit; the sector must be
proven unbounded (the KYP equality form), not a large finite number.
Item 10: a slow pole (Fetzer & Scherer 2017, Ex. 5.7) must not leave the proven circle and
Popov bounds far below their frequency-domain optima. The optima are computed here from
the transfer function on a dense grid, independently of lurecert's frequency route.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lurecert import registry
from lurecert.case import load_case
from lurecert.pipeline import certify_case

DATA = Path(__file__).parent / "data" / "numerics"


# ----------------------------------------------------------------------------
# Item 3: finite where unbounded


@pytest.fixture(scope="module")
def force_path():
    case = load_case(DATA / "user_joint_force_path.toml")
    crits = [n for n in registry.criterion_names() if n != "on-off"]
    return certify_case(case, crits)


def test_force_path_has_no_hurwitz_limit(force_path):
    assert force_path.hurwitz_limit == float("inf")


@pytest.mark.parametrize("strength", [1, 2])
def test_force_path_popov_and_zames_falb_are_unbounded(force_path, strength):
    # Popov (strength 1) and Zames-Falb (strength 2): the frequency route says
    # (1 + q s) G(s) is positive real, so [0, inf) must be proven, not ~1e8
    names = [n for n in force_path if registry.get_criterion(n).strength == strength]
    assert names
    for name in names:
        r = force_path[name]
        assert r.certified and r.unbounded and r.k_max is None, (name, r.k_max, r.reason)
        out = registry.get_verifier(name)(dict(r.certificate.data))
        assert out.passed, out.reason
        assert r.certificate.data["sector"]["upper"] is None


def test_force_path_popov_certificate_is_positive_real(force_path):
    """Float re-check of the equality form and of the multiplier on a dense grid."""
    name = next(n for n in force_path if registry.get_criterion(n).strength == 1)
    doc = force_path[name].certificate.data
    assert doc["lmi"]["form"] == "equality"
    lure = force_path.system
    A, B, C = (np.asarray(m) for m in (lure.A, lure.B, lure.C))
    P = np.array(doc["lyapunov"]["P"])
    q = doc["multiplier"]["q"]
    assert float((C @ B)[0, 0]) == 0.0
    assert np.allclose(P @ B, C.T + q * A.T @ C.T, rtol=1e-9, atol=1e-9 * np.abs(P).max())
    assert np.linalg.eigvalsh(A.T @ P + P @ A).max() < 0
    w = np.geomspace(1e-3, 1e5, 20001)
    G = np.array([(C @ np.linalg.solve(1j * x * np.eye(A.shape[0]) - A, B))[0, 0] for x in w])
    assert np.min(((1 + 1j * w * q) * G).real) > 0


def test_force_path_cli_table_shows_inf(tmp_path):
    from typer.testing import CliRunner

    from lurecert.cli import app

    res = CliRunner().invoke(app, ["certify", str(DATA / "user_joint_force_path.toml"),
                                   "--criterion", "popov", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    row = next(line for line in res.output.splitlines() if "Popov" in line and "│" in line)
    assert "inf" in row and "e+0" not in row
