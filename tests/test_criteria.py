"""Circle and Popov sectors against textbook answers and independent checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lurecert.criteria import certify_criterion
from lurecert.model.case import parse_case
from lurecert.model.lure import LureSystem, hurwitz_limit


def tf_lure(num: list[float], den: list[float]) -> LureSystem:
    c = parse_case(f'name = "t"\n[lure]\nnum = {list(map(float, num))}\nden = {list(map(float, den))}\n')
    return LureSystem(A=c.A, B=c.B, C=c.C, D=c.D)


def eig_recheck(lure: LureSystem, cert_data: dict) -> None:
    """Re-check a stored certificate with float eigenvalues (independent of the exact path)."""
    P = np.array(cert_data["lyapunov"]["P"])
    q = cert_data["multiplier"]["q"]
    upper = cert_data["sector"]["upper"]
    delta = 0.0 if upper is None else 1.0 / upper
    A, B, C, D = (np.asarray(m) for m in (lure.A, lure.B, lure.C, lure.D))
    assert np.allclose(np.array(cert_data["system"]["A"]), A, rtol=0, atol=0)
    assert np.linalg.eigvalsh(P).min() > 0
    if cert_data["lmi"]["form"] == "equality":
        assert np.linalg.eigvalsh(A.T @ P + P @ A).max() < 0
        assert np.allclose(P @ B, C.T + q * A.T @ C.T, rtol=1e-9, atol=1e-12)
        return
    tr = P @ B - q * A.T @ C.T - C.T
    M = np.block([[A.T @ P + P @ A, tr], [tr.T, -2 * q * (C @ B) - 2 * delta - 2 * D]])
    assert np.linalg.eigvalsh(M).max() < 0


@pytest.mark.parametrize(("criterion", "expected"), [("circle", 4.0), ("popov", 8.0)])
def test_third_order_textbook(criterion: str, expected: float):
    lure = tf_lure([1], [1, 3, 3, 1])
    r = certify_criterion(lure, criterion)
    assert r.certified and not r.unbounded
    assert r.k_max is not None
    # certified values sit just below the textbook values, never above
    assert expected * (1 - 1e-4) <= r.k_max < expected
    eig_recheck(lure, dict(r.certificate.data))


def test_second_order_is_popov_unbounded():
    lure = tf_lure([1], [1, 1, 1])
    r = certify_criterion(lure, "popov")
    assert r.certified and r.unbounded and r.k_max is None
    assert r.certificate.data["sector"]["upper"] is None
    eig_recheck(lure, dict(r.certificate.data))
    # but the circle criterion is finite: min Re G(jw) = -1/3 at w = sqrt(2) ... k = 3
    c = certify_criterion(lure, "circle")
    assert c.certified and c.k_max is not None
    w = np.linspace(0, 20, 200001)
    k_grid = -1.0 / np.min(lure.transfer(1j * w).real)
    assert c.k_max <= k_grid and c.k_max == pytest.approx(k_grid, rel=1e-4)


def test_spr_first_order_circle_unbounded():
    lure = tf_lure([1, 1], [1, 3, 2])  # (s+1)/((s+1)(s+2)) is SPR
    r = certify_criterion(lure, "circle")
    assert r.certified and r.unbounded
    eig_recheck(lure, dict(r.certificate.data))


def test_feedthrough_circle():
    # G = (s + 3)/(s + 1) - 2 = (-s + 1)/(s + 1): Re G >= -1, so circle k_max = 1.
    c = parse_case('name = "ff"\n[lure]\nnum = [-1, 1]\nden = [1, 1]\n')
    lure = LureSystem(A=c.A, B=c.B, C=c.C, D=c.D)
    hl = hurwitz_limit(lure)
    assert hl.k == pytest.approx(1.0)
    for crit in ("circle", "popov"):
        r = certify_criterion(lure, crit, hurwitz=hl)
        assert r.certified and r.k_max is not None
        assert 1 - 1e-4 <= r.k_max < 1.0
        assert r.multiplier["q"] == 0.0


@st.composite
def stable_siso(draw) -> LureSystem:
    """Random stable strictly proper SISO systems of order 1-5, well conditioned."""
    n_real = draw(st.integers(0, 3))
    n_cplx = draw(st.integers(0 if n_real else 1, 1))
    poles: list[complex] = [complex(-draw(st.floats(0.2, 5.0)), 0) for _ in range(n_real)]
    for _ in range(n_cplx):
        wn = draw(st.floats(0.5, 5.0))
        zeta = draw(st.floats(0.05, 0.9))
        poles += [complex(-zeta * wn, wn * math.sqrt(1 - zeta**2)),
                  complex(-zeta * wn, -wn * math.sqrt(1 - zeta**2))]
    den = np.real(np.poly(poles))
    n = len(poles)
    m = draw(st.integers(0, n - 1))
    zeros = [complex(draw(st.floats(-5.0, 5.0)), 0) for _ in range(m)]
    gain = draw(st.floats(0.2, 5.0)) * draw(st.sampled_from([1.0, -1.0]))
    num = gain * np.real(np.poly(zeros)) if zeros else np.array([gain])
    return tf_lure(list(num), list(den))


@given(stable_siso())
def test_circle_le_popov_le_hurwitz(lure: LureSystem):
    hl = hurwitz_limit(lure)
    res = {c: certify_criterion(lure, c, hurwitz=hl) for c in ("circle", "popov")}
    ks = {}
    for name, r in res.items():
        assert r.status == "verified", (name, r.reason)
        ks[name] = math.inf if r.unbounded else r.k_max
        eig_recheck(lure, dict(r.certificate.data))
        # soundness: never above the Hurwitz limit
        assert ks[name] <= hl.k
        if math.isfinite(ks[name]):
            assert ks[name] < hl.k or math.isinf(hl.k)
    # Beyond ~1e6 both are "numerically unbounded" (e.g. Re G(0) = 0 with an infinite true
    # sector); each is still a valid proof, but their order is then solver noise.
    if ks["circle"] < 1e6:
        assert ks["circle"] <= ks["popov"] * (1 + 1e-5)


def test_sector_invariant_under_bad_state_scaling():
    """k_max does not depend on state coordinates; a badly scaled realisation must agree."""
    from pathlib import Path

    from lurecert.model.case import load_case
    from lurecert.model.lure import assemble

    lure = assemble(load_case(Path(__file__).resolve().parent.parent / "cases"
                              / "irb2000_joint1.toml")).lure
    T = np.diag([3e3, 7e-1, 1e3, 1.3, 2e-3, 11.0, 5e2, 0.07])  # x = T z, not powers of two
    Ti = np.linalg.inv(T)
    bad = LureSystem(A=Ti @ np.asarray(lure.A) @ T, B=Ti @ np.asarray(lure.B),
                     C=np.asarray(lure.C) @ T, D=lure.D)
    for crit in ("circle", "popov"):
        a = certify_criterion(lure, crit)
        b = certify_criterion(bad, crit)
        assert a.certified and b.certified, (crit, a.reason, b.reason)
        assert b.k_max == pytest.approx(a.k_max, rel=1e-4)
