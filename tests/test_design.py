"""Reproduce the paper's design: eq. (10) and eq. (11), and Molander-Willems."""

from __future__ import annotations

import numpy as np
import pytest

from lurecert.criteria import certify_criterion
from lurecert.model.case import load_case, parse_case
from lurecert.model.design import (
    butterworth_poles,
    design_controller,
    molander_willems_gain,
    observer_gain,
)
from lurecert.model.lure import LureSystem, assemble
from lurecert.model.plant import Plant

# The paper's printed numbers.
L_EQ10 = np.array([-0.0795, 0.0191, 0.1796, 0.0054])
KF_EQ11 = np.array([270, 16700, 78, -1190])


def _sig3(x: np.ndarray) -> np.ndarray:
    return np.array([float(f"{v:.3g}") for v in x])


def test_lqr_gain_reproduces_eq10(paper_case_path):
    d = design_controller(load_case(paper_case_path))
    L = np.asarray(d.L).ravel()
    # The paper prints four decimals; every entry agrees to 3 significant digits.
    assert np.array_equal(np.round(L, 4), L_EQ10)
    assert np.all(np.abs(L - L_EQ10) <= 5e-3 * np.abs(L_EQ10))
    assert np.array_equal(_sig3(L[:3]), _sig3(L_EQ10[:3]))
    assert d.riccati is not None
    Pc = np.asarray(d.riccati)
    assert np.all(np.linalg.eigvalsh(0.5 * (Pc + Pc.T)) > 0)


def test_butterworth_pattern_reproduces_eq11(paper_case_path):
    case = load_case(paper_case_path)
    Kf = np.asarray(observer_gain(case.plant, butterworth_poles(4, 110.0))).ravel()
    assert np.all(np.abs(Kf - KF_EQ11) <= 0.01 * np.abs(KF_EQ11))


def test_butterworth_poles_are_the_pattern():
    p = butterworth_poles(4, 110.0)
    assert np.allclose(np.abs(p), 110.0)
    assert np.all(p.real < 0)
    # angles 45 +- 22.5 degrees from the negative real axis
    ang = np.sort(np.degrees(np.abs(np.angle(-p))))
    assert np.allclose(ang, [22.5, 22.5, 67.5, 67.5])


def test_poles_from_case_file_are_placed(paper_case_path):
    text = paper_case_path.read_text().replace(
        "Kf = [270, 16700, 78, -1190]         # eq. (11)",
        "poles = [[-40, 100], [-100, 40]]",
    )
    d = design_controller(parse_case(text))
    got = np.sort_complex(d.observer_poles)
    want = np.sort_complex(np.array([-40 + 100j, -40 - 100j, -100 + 40j, -100 - 40j]))
    assert np.allclose(got, want, rtol=1e-8)


@pytest.mark.parametrize("K1", [0.5, 2.0])
def test_molander_willems_defining_property(paper_case_path, K1):
    """L (sI - A + K1 B L)^-1 B is SPR: the circle criterion proves [K1, inf)."""
    plant = load_case(paper_case_path).plant
    Q = np.diag([10.0, 1.0, 0.01, 0.01])
    L, P = molander_willems_gain(plant, Q, K1)
    A, B = np.asarray(plant.A), np.asarray(plant.B)
    L = np.asarray(L)
    # Riccati residual with the sign restored: PA + A'P - 2 K1 PBB'P + Q = 0
    res = P @ A + A.T @ P - 2 * K1 * P @ B @ B.T @ P + Q
    assert np.max(np.abs(res)) < 1e-8 * max(1.0, np.max(np.abs(P @ A)))
    # Loop transformation f = K1 + f~, f~ in [0, inf): A - K1 B L with output L x.
    lure = LureSystem(A=A - K1 * B @ L, B=B, C=L, D=np.zeros((1, 1)))
    res_c = certify_criterion(lure, "circle")
    assert res_c.certified and res_c.unbounded
    # Independent check on a dense grid: Re G(jw) > 0.
    w = np.concatenate([[0.0], np.logspace(-3, 5, 4000)])
    G = lure.transfer(1j * w)
    assert np.all(G.real > 0)


def test_molander_willems_case_key(paper_case_path):
    text = paper_case_path.read_text().replace("R = 1000", 'design = "molander-willems"\nK1 = 1.0')
    text = text.replace("Q = [10, 1, 0.01, 0.01]", "Q = [10, 1, 0.1, 0.1]")
    asm = assemble(parse_case(text))
    assert asm.design is not None and asm.design.method == "molander-willems"
    B = np.asarray(load_case(paper_case_path).plant.B)
    assert np.allclose(np.asarray(asm.design.L), B.T @ np.asarray(asm.design.riccati))


def test_plant_validation():
    with pytest.raises(ValueError):
        Plant(np.eye(2), np.ones((3, 1)), np.ones((1, 2)))
