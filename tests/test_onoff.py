"""On/off (impact-map) certificates: a rigorous pass, failures where stability is false,
and tampered files rejected."""

from __future__ import annotations

import copy
import json
from fractions import Fraction

import numpy as np
import pytest

from lurecert.case import load_case
from lurecert.criteria.onoff import attempt_onoff, certify_onoff, reduce_case
from lurecert.kernel.errors import CaseError, VerificationError
from lurecert.kernel.onoff import ASSUMPTION, CRITERION, verify_onoff
from lurecert.lure import LureSystem

# x'' + 0.5 x' + x = -F, F = k max(0, x - xc): the energy
# V = v^2/2 + x^2/2 + (k/2) max(0, x - xc)^2 has V' = -0.5 v^2, so by LaSalle the
# in-contact equilibrium is globally asymptotically stable for EVERY k > 0 (exact limit inf).
OSC = LureSystem(A=np.array([[0.0, 1.0], [-1.0, -0.5]]), B=np.array([[0.0], [1.0]]),
                 C=np.array([[1.0, 0.0]]), D=np.zeros((1, 1)), name="osc2")


@pytest.fixture(scope="module")
def osc_doc() -> dict:
    red = reduce_case(OSC, location=-0.5)
    att, cert = attempt_onoff(red, 1.0, n_cells=40, t_max=60.0, max_depth=10, rounds=0)
    assert cert is not None, att
    return json.loads(cert.to_json())


def test_oscillator_certificate_verifies(osc_doc: dict) -> None:
    out = verify_onoff(osc_doc)
    assert out.passed, out.reason
    assert out.k == Fraction(1)
    assert out.criterion == CRITERION == "on-off"
    assert out.assumption == ASSUMPTION
    assert out.cells > 40  # the cover was refined beyond the SDP's cells


def test_gap_in_cover_rejected(osc_doc: dict) -> None:
    doc = copy.deepcopy(osc_doc)
    cells = doc["cover"]["free"]["cells"]
    del cells[1]  # cells[0].hi != cells[1].lo now
    out = verify_onoff(doc)
    assert not out.passed and "gap" in out.reason


def test_short_t_max_rejected(osc_doc: dict) -> None:
    doc = copy.deepcopy(osc_doc)
    doc["cover"]["contact"]["t_max"] = "1"
    out = verify_onoff(doc)
    assert not out.passed


def test_raised_stiffness_rejected(osc_doc: dict) -> None:
    doc = copy.deepcopy(osc_doc)
    doc["sector"]["upper_exact"] = "40"
    assert not verify_onoff(doc).passed


def test_edited_lyapunov_rejected(osc_doc: dict) -> None:
    doc = copy.deepcopy(osc_doc)
    doc["lyapunov"]["P_plus"][0][0] = "-1"
    assert not verify_onoff(doc).passed


def test_negative_multiplier_rejected(osc_doc: dict) -> None:
    doc = copy.deepcopy(osc_doc)
    doc["cover"]["free"]["cells"][0][2] = ["-1", "0", "0"]
    assert not verify_onoff(doc).passed


@pytest.mark.parametrize("path", ["lyapunov.mu", "cover.free", "chart.X", "scaling.time",
                                  "sector.upper_exact"])
def test_missing_field_is_a_clean_error(osc_doc: dict, path: str) -> None:
    doc = copy.deepcopy(osc_doc)
    head, _, last = path.rpartition(".")
    del doc[head][last]
    with pytest.raises(VerificationError, match=last):
        verify_onoff(doc)


def test_huge_number_is_a_clean_error(osc_doc: dict) -> None:
    doc = copy.deepcopy(osc_doc)
    doc["sector"]["upper_exact"] = "9" * 5000
    with pytest.raises(VerificationError, match="upper_exact"):
        verify_onoff(doc)


def test_options_validated() -> None:
    with pytest.raises(CaseError, match="k_hi"):
        certify_onoff(OSC, k_lo=2.0, k_hi=1.0, location=-0.5)
    with pytest.raises(CaseError, match="location"):
        certify_onoff(OSC, k_lo=1.0, k_hi=2.0, location=0.5)


@pytest.mark.slow
def test_above_the_bouncing_cycle_never_verifies() -> None:
    # lurecert falsify finds a bouncing limit cycle at 1326.4 N/rad on the paper's case, so
    # the in-contact equilibrium is not globally attractive at 1400: no certificate may pass.
    red = reduce_case(load_case("cases/irb2000_joint1.toml"))
    att, cert = attempt_onoff(red, 1400.0, n_cells=40, rounds=0, max_depth=4)
    assert cert is None
    assert att.outcome is None or not att.outcome.passed


def _jets_at(doc: dict, j: int, t: Fraction):
    from flint import arb, ctx, fmpq

    from lurecert.kernel.onoff import _rhat_jet, prepare_maps

    mds, n = prepare_maps(doc)
    old = ctx.prec
    ctx.prec = 128
    try:
        tq = fmpq(t.numerator, t.denominator)
        J, _ = _rhat_jet(mds[j], arb(tq), tq, tq, [fmpq(0)] * 3, n)
        return [[[float(M[r, c].mid()) for c in range(M.ncols())] for r in range(M.nrows())]
                for M in (J.a, J.b, J.c)]
    finally:
        ctx.prec = old


@pytest.mark.parametrize("j", [0, 1])
@pytest.mark.parametrize("t", [Fraction(1, 8), Fraction(3, 2)])
def test_jet_derivatives_match_finite_differences(osc_doc: dict, j: int, t: Fraction) -> None:
    # The cell proof uses Rhat' and an enclosure of Rhat''; check both against central
    # differences of the jet's own value (an independent route to the derivatives).
    d = Fraction(1, 2 ** 12)
    f0, f1, f2 = (np.array(m) for m in _jets_at(osc_doc, j, t))
    fp = np.array(_jets_at(osc_doc, j, t + d)[0])
    fm = np.array(_jets_at(osc_doc, j, t - d)[0])
    dd = float(d)
    assert np.allclose(f1, (fp - fm) / (2 * dd), rtol=1e-4, atol=1e-6)
    assert np.allclose(f2, (fp - 2 * f0 + fm) / dd ** 2, rtol=1e-3, atol=1e-4)


PAPER_CERT = "notes/onoff_certificates/irb2000_joint1-1265.json"


@pytest.mark.parametrize("k", ["1400", "1266"])
def test_paper_certificate_with_raised_stiffness_rejected(k: str) -> None:
    # The shipped certificate passed verify_onoff at 1265 N/rad (15997 cells, minutes);
    # raising the claim, even by 1 N/rad, must fail (it does within the first cells).
    with open(PAPER_CERT) as fh:
        doc = json.load(fh)
    doc["sector"]["upper_exact"] = k
    out = verify_onoff(doc)
    assert not out.passed and "not proven" in out.reason


def test_paper_certificate_gap_rejected() -> None:
    with open(PAPER_CERT) as fh:
        doc = json.load(fh)
    del doc["cover"]["free"]["cells"][3]
    out = verify_onoff(doc)
    assert not out.passed and "gap" in out.reason


def test_cascade_consequences_hold_at_the_proven_stiffness() -> None:
    """The cascade argument of :mod:`lurecert.criteria.onoff` says a passing certificate
    also proves (1) the un-preloaded loop (``xc = 0``) GES and (2) the full 8-state loop
    convergent from every ``xhat(0) != x(0)``. Simulated at the stiffness of the shipped
    paper certificate (``notes/onoff_certificates``), from large observer errors."""
    from pathlib import Path

    from lurecert.simulate import simulate

    note = (Path(__file__).resolve().parent.parent / "notes" / "onoff_certificates"
            / "irb2000_joint1-1265.json")
    k = float(Fraction(json.loads(note.read_text())["sector"]["upper_exact"]))
    case = load_case(Path(__file__).resolve().parent.parent / "cases" / "irb2000_joint1.toml")
    rng = np.random.default_rng(20261217)
    for location in (None, 0.0):  # the case's preload, and none (the homogeneous limit)
        for _ in range(3):
            x0 = rng.standard_normal(4) * np.array([0.05, 0.5, 0.05, 0.5])
            res = simulate(case, stiffness=k, location=location, x0=x0, xhat0=-x0, t_end=30.0)
            assert res.converged, (location, x0)
