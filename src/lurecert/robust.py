"""Robust certificates: one proof of a sector for every plant in the uncertainty box.

Multi-affine parametrisation
----------------------------
The ``[uncertainty]`` table gives relative half-ranges ``h_i``; a plant of the box
has relative changes ``r_i`` in ``[-h_i, h_i]``. :func:`multi_affine_loop` writes the
8-state loop of :func:`lurecert.model.lure.impedance_lure` (true plant perturbed,
controller and observer designed on the nominal model) as

    A(theta) = sum_S A_S prod_{i in S} theta_i,   B(theta) likewise,  C, D constant,

with every monomial a set of *distinct* parameters (multi-affine), built with exact
rational arithmetic from the case's floats (each double is a dyadic rational):

* ``theta = 1/(1 + r)`` for ``J1`` and ``J2`` (map ``"inverse"``): eq. (14) has the
  inertias only as ``1/J1`` (row 1 of ``A`` and ``B``) and ``1/J2`` (row 3);
* ``theta = 1 + r`` for ``k12, d12, D1, D2`` (map ``"linear"``). As in
  :func:`lurecert.model.uncertainty.perturbed_plant`, each entry of (15) is scaled by the
  factor of the matching entry of (14): ``A[1][0], A[1][2]`` by ``k12 / J1``,
  ``A[1][3]`` by ``d12 / J1``, ``A[1][1]`` by ``(D1 + d12) / J1``, i.e. by
  ``theta_J1 ((1 - u1) theta_D1 + u1 theta_d12)`` with the exact weight
  ``u1 = d12 / (D1 + d12) = -A[1][3] / A[1][1]``; row 3 likewise with ``J2``, ``D2``
  and ``u3 = d12 / (D2 + d12) = A[1][3] A[3][0] / (A[3][3] A[1][0])``. Every entry is
  a sum of products of distinct parameters: multi-affine, exactly, with no
  over-bounding needed. ``B[1][0] = theta_J1 / J1``; the loop is affine in the
  plant's ``(A, B)`` (``B L`` and ``B c`` are linear in ``B``), so it stays multi-affine;
* matrix entries ``"A[i][j]"`` are affine already: ``theta = 1 + r`` multiplies one entry.

Both maps are monotone, so the box in ``r`` is exactly a box in ``theta``. The
construction refuses (``ValueError``) a product of two terms sharing a parameter,
so nothing that is not multi-affine can slip through.

Why vertices suffice (see also :mod:`lurecert.kernel.robust`)
------------------------------------------------------------
For fixed ``(P, q, delta)`` the Popov KYP matrix ``M`` is affine in ``(A, B)``,
hence multi-affine in ``theta``; ``lambda_max`` of an affine matrix function is
convex, so along each coordinate the maximum is at an end point, and over a box at
one of its ``2^p`` vertices. ``M < 0`` at the vertices (checked exactly) proves it on
the box.

Branch and bound versus a common certificate
--------------------------------------------
One ``(P, q)`` for the whole box (the ``quadstab`` idea) is what the root of the
search proves (:attr:`RobustBound.common_k`). The resonance of the loop moves
with ``J2`` and ``k12``, and one ``P`` cannot follow it, so the search splits the
sub-box with the worst bound at the middle of its widest coordinate (relative to the
box) and certifies each half on its own vertices, until the worst sub-box is
within ``tolerance`` of the smallest per-plant bound seen (the per-plant SDP optimum
at every vertex visited, an upper bound on what the criterion can prove on the box).
The parameter-dependent alternative ``P(theta) = P0 + sum theta_i P_i`` with the
multi-convexity conditions of Gahinet, Apkarian & Chilali (1996) is
:func:`parameter_dependent_bound`.
"""

from __future__ import annotations

import heapq
import math
import time
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from itertools import product
from typing import Any

import cvxpy as cp
import numpy as np
from flint import fmpq, fmpq_mat

from lurecert.criteria.popov import (
    BACKOFFS,
    DELTA_FLOOR,
    certify_criterion,
    exact_lyapunov,
    exact_q,
    popov_matrix_value,
    round_down_sig,
    sym_upper,
)
from lurecert.criteria.scaling import Conditioning, Scaling, choose_conditioning, choose_scaling
from lurecert.frequency import FrequencyError, frequency_sector
from lurecert.kernel import exact
from lurecert.kernel import robust as cr
from lurecert.kernel.errors import CaseError
from lurecert.model.case import ImpedanceCase
from lurecert.model.design import Design, design_controller
from lurecert.model.lure import LureSystem, hurwitz_limit, impedance_lure
from lurecert.model.uncertainty import PHYSICAL_NAMES, parameter_ranges, physical_parameters

#: Criteria with a robust (vertex) form.
ROBUST_CRITERIA = ("circle", "popov")
#: Default relative tolerance of the branch and bound against the per-plant bound.
DEFAULT_TOLERANCE = 0.01
#: Default budget of sub-boxes of one search.
DEFAULT_MAX_SUB_BOXES = 128
#: Largest relative change ``rho h`` a box-scale search goes to (``1 + r`` stays positive).
MAX_RELATIVE_CHANGE = Fraction(9, 10)

#: Clarabel settings of the sub-box SDPs (one attempt each).
SOLVER_SETTINGS: dict[str, float | int] = {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9,
                                            "tol_feas": 1e-9, "max_iter": 200}
#: Clarabel settings of the affine-P sub-box SDPs: a looser tolerance (fewer iterations;
#: the exact check alone proves) and no chordal decomposition (the 9x9 blocks are dense).
AFFINE_SOLVER_SETTINGS: dict[str, float | int | bool] = {
    "tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8, "tol_feas": 1e-8, "max_iter": 200,
    "chordal_decomposition_enable": False}
#: Solver statuses whose solution is used: to locate an optimum, or as a candidate that the
#: exact check then proves or rejects (a status never proves anything).
LOCATOR_STATUSES = ("optimal", "optimal_inaccurate")
#: Relative resolution of the margin bisection of a sub-box whose optimum SDP failed.
SUB_BOX_BISECT_RTOL = 1e-2
#: Lyapunov matrix of a sub-box: one constant ``P``, or ``P(theta)`` affine in the parameters.
LYAPUNOV_FORMS = ("constant", "affine")

Box = tuple[tuple[Fraction, ...], tuple[Fraction, ...]]


# ----------------------------------------------------------------------------
# Multi-affine polynomials (exact)
# ----------------------------------------------------------------------------

Poly = dict[frozenset[int], Fraction]


def _const(c: Fraction | int) -> Poly:
    return {frozenset(): Fraction(c)} if c else {}


def _var(i: int) -> Poly:
    return {frozenset({i}): Fraction(1)}


def _padd(*ps: Poly) -> Poly:
    out: Poly = {}
    for p in ps:
        for m, c in p.items():
            out[m] = out.get(m, Fraction(0)) + c
    return {m: c for m, c in out.items() if c}


def _pmul(*ps: Poly) -> Poly:
    out: Poly = {frozenset(): Fraction(1)}
    for p in ps:
        nxt: Poly = {}
        for m1, c1 in out.items():
            for m2, c2 in p.items():
                if m1 & m2:
                    raise ValueError(f"the product of monomials {sorted(m1)} and {sorted(m2)} is "
                                     "not multi-affine")
                m = m1 | m2
                nxt[m] = nxt.get(m, Fraction(0)) + c1 * c2
        out = nxt
    return {m: c for m, c in out.items() if c}


def _pscale(p: Poly, c: Fraction) -> Poly:
    return {m: v * c for m, v in p.items() if v * c}


# ----------------------------------------------------------------------------
# The parametrised loop
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class UncertainParameter:
    """One parameter of the box: ``r`` in ``[-half_range, half_range]``.

    Attributes
    ----------
    name : str
    mapping : {"linear", "inverse"}
        ``theta = 1 + r`` or ``theta = 1/(1 + r)``.
    half_range : Fraction
        The relative half-range, read as the decimal the case file wrote (``0.1`` is
        ``1/10``) or the exact double, whichever is larger.
    """

    name: str
    mapping: str
    half_range: Fraction


@dataclass(frozen=True)
class MultiAffineLoop:
    """The loop matrices as exact multi-affine functions of the parameters.

    Attributes
    ----------
    parameters : tuple of UncertainParameter
    terms : tuple of (frozenset, fmpq_mat, fmpq_mat)
        ``(S, A_S, B_S)``.
    C, D : fmpq_mat
    scaling : Scaling
        Power-of-two scaling of the nominal loop, used for every SDP.
    nominal : LureSystem
        The nominal loop (floats, as :func:`lurecert.model.lure.impedance_lure` builds it).
    """

    parameters: tuple[UncertainParameter, ...]
    terms: tuple[tuple[frozenset[int], fmpq_mat, fmpq_mat], ...]
    C: fmpq_mat
    D: fmpq_mat
    scaling: Scaling
    nominal: LureSystem
    case_name: str = ""
    _float_terms: tuple[tuple[tuple[int, ...], np.ndarray, np.ndarray], ...] = field(
        default=(), repr=False)

    @property
    def n_parameters(self) -> int:
        return len(self.parameters)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def box(self, rho: Fraction | int = 1) -> Box:
        r = Fraction(rho)
        return (tuple(-r * p.half_range for p in self.parameters),
                tuple(r * p.half_range for p in self.parameters))

    def theta(self, r: Sequence[float]) -> np.ndarray:
        out = np.empty(len(r))
        for i, (p, v) in enumerate(zip(self.parameters, r, strict=True)):
            out[i] = 1.0 / (1.0 + v) if p.mapping == "inverse" else 1.0 + v
        return out

    def matrices(self, r: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Float ``A, B`` at relative changes ``r``."""
        th = self.theta(r)
        A = np.zeros_like(self._float_terms[0][1])
        B = np.zeros_like(self._float_terms[0][2])
        for mono, As, Bs in self._float_terms:
            c = float(np.prod(th[list(mono)])) if mono else 1.0
            A += c * As
            B += c * Bs
        return A, B

    def lure_at(self, r: Sequence[float]) -> LureSystem:
        A, B = self.matrices(r)
        nom = self.nominal
        return LureSystem(A=A, B=B, C=nom.C, D=nom.D, name=nom.name, kind=nom.kind,
                          state_names=nom.state_names, unit=nom.unit)

    def exact_matrices(self, r: Sequence[Fraction]) -> tuple[fmpq_mat, fmpq_mat]:
        theta = [cr.theta_of(Fraction(v), p.mapping) for v, p in zip(r, self.parameters,
                                                                    strict=True)]
        return cr.evaluate_terms(self.terms, theta)


def _half_range(rel: float) -> Fraction:
    dec = Fraction(repr(float(rel)))
    return max(dec, Fraction(float(rel)))


def multi_affine_loop(case: ImpedanceCase, *, design: Design | None = None,
                      parameters: Sequence[str] | None = None,
                      half_ranges: Mapping[str, float] | None = None) -> MultiAffineLoop:
    """Parametrise the loop of an uncertain impedance case exactly (see the module doc).

    Parameters
    ----------
    case : ImpedanceCase
        With a non-empty ``[uncertainty]`` table.
    design : Design, optional
        Controller and observer (default: designed on the nominal model).
    parameters : sequence of str, optional
        Keep only these parameters of the table (benchmarks); default all with a
        non-zero half-range.
    half_ranges : mapping, optional
        Override half-ranges (a name may also be physical and absent from the table).

    Raises
    ------
    CaseError
        If the case has no uncertainty or the plant lacks the structure of eq. (14).
    """
    if not isinstance(case, ImpedanceCase):
        raise CaseError("lure", "robust certificates need an impedance-control case")
    spec = case.uncertainty
    ranges = dict(parameter_ranges(spec))
    for name, v in (half_ranges or {}).items():
        if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
            raise ValueError(f"half_ranges[{name!r}]={v!r} must be a finite number >= 0")
        if spec.physical and name not in PHYSICAL_NAMES:
            raise ValueError(f"half_ranges: {name!r} must be one of {', '.join(PHYSICAL_NAMES)}")
        ranges[name] = float(v)
    if parameters is not None:
        unknown = [p for p in parameters if p not in ranges]
        if unknown:
            raise ValueError(f"parameters={list(parameters)!r}: {unknown[0]!r} is not in the "
                             "uncertainty table")
        ranges = {p: ranges[p] for p in parameters}
    ranges = {k: v for k, v in ranges.items() if v > 0}
    if not ranges:
        raise CaseError("uncertainty", "robust certificates need an [uncertainty] table with a "
                        "non-zero half-range")
    physical = bool(spec.physical) or all(n in PHYSICAL_NAMES for n in ranges)
    params = []
    for name, rel in ranges.items():
        mapping = "inverse" if physical and name in ("J1", "J2") else "linear"
        h = _half_range(rel)
        if mapping == "inverse" and h >= 1:
            raise CaseError(f"uncertainty.{name}", f"half-range {rel!r} must be < 1")
        params.append(UncertainParameter(name, mapping, h))
    idx = {p.name: i for i, p in enumerate(params)}
    plant = case.plant
    a = [[Fraction(float(v)) for v in row] for row in np.asarray(plant.A)]
    b = [[Fraction(float(v)) for v in row] for row in np.asarray(plant.B)]
    n, m = len(a), len(b[0])
    At: list[list[Poly]] = [[_const(a[i][j]) for j in range(n)] for i in range(n)]
    Bt: list[list[Poly]] = [[_const(b[i][j]) for j in range(m)] for i in range(n)]

    def factor(name: str) -> Poly:
        return _var(idx[name]) if name in idx else _const(1)

    if physical:
        physical_parameters(plant)  # validates the structure of eq. (14)
        g1, g2, fk, fd = factor("J1"), factor("J2"), factor("k12"), factor("d12")
        fD1, fD2 = factor("D1"), factor("D2")
        u1 = -a[1][3] / a[1][1]
        u3 = a[1][3] * a[3][0] / (a[3][3] * a[1][0])
        At[1][0] = _pscale(_pmul(fk, g1), a[1][0])
        At[1][2] = _pscale(_pmul(fk, g1), a[1][2])
        At[1][3] = _pscale(_pmul(fd, g1), a[1][3])
        At[1][1] = _pscale(_pmul(g1, _padd(_pscale(fD1, 1 - u1), _pscale(fd, u1))), a[1][1])
        At[3][0] = _pscale(_pmul(fk, g2), a[3][0])
        At[3][2] = _pscale(_pmul(fk, g2), a[3][2])
        At[3][1] = _pscale(_pmul(fd, g2), a[3][1])
        At[3][3] = _pscale(_pmul(g2, _padd(_pscale(fD2, 1 - u3), _pscale(fd, u3))), a[3][3])
        Bt[1][0] = _pscale(g1, b[1][0])
    else:
        for name in ranges:
            mat, rest = name[0], name[1:]
            i, j = (int(s) for s in rest.strip("[]").split("]["))
            tgt = At if mat == "A" else Bt
            tgt[i][j] = _pscale(factor(name), (a if mat == "A" else b)[i][j])

    design = design if design is not None else design_controller(case)
    nominal = impedance_lure(plant, plant, design, case.contact, name=case.name)
    R = exact.rational_matrix
    L, Kf = R(np.asarray(design.L)), R(np.asarray(design.Kf))
    c = R(np.asarray(design.c).reshape(-1, 1))
    Bf = R(np.asarray(case.contact.input).reshape(-1, 1))
    Ad, Bd, Cd = R(np.asarray(plant.A)), R(np.asarray(plant.B)), R(np.asarray(plant.C))
    Cc = R(np.asarray(case.contact.output).reshape(1, n))
    monos = sorted({mo for row in At + Bt for p in row for mo in p}, key=lambda s: (len(s),
                                                                                    sorted(s)))
    terms = []
    for mono in monos:
        AtS = fmpq_mat([[_fq(At[i][j].get(mono, 0)) for j in range(n)] for i in range(n)])
        BtS = fmpq_mat([[_fq(Bt[i][j].get(mono, 0)) for j in range(m)] for i in range(n)])
        top_right = BtS * L * fmpq(-1)
        if mono:
            bottom = fmpq_mat(n, 2 * n)
            Bb = fmpq_mat(n, 1)
            Bl = BtS * c
        else:
            bottom = _hcat(Kf * Cd, Ad - Bd * L - Kf * Cd)
            Bb = Bd * c
            Bl = BtS * c - Bf
        AS = _vcat(_hcat(AtS, top_right), bottom)
        BS = _vcat(Bl, Bb)
        if AS == fmpq_mat(2 * n, 2 * n) and BS == fmpq_mat(2 * n, 1):
            continue
        terms.append((mono, AS, BS))
    if not any(not mo for mo, _, _ in terms):
        terms.insert(0, (frozenset(), fmpq_mat(2 * n, 2 * n), fmpq_mat(2 * n, 1)))
    C = _hcat(Cc, fmpq_mat(1, n))
    D = fmpq_mat(1, 1)
    float_terms = tuple((tuple(sorted(mo)), _to_float(AS), _to_float(BS)) for mo, AS, BS in terms)
    return MultiAffineLoop(parameters=tuple(params), terms=tuple(terms), C=C, D=D,
                           scaling=choose_scaling(nominal), nominal=nominal, case_name=case.name,
                           _float_terms=float_terms)


def multi_affine_from_terms(
    terms: Sequence[tuple[Iterable[int], np.ndarray | Sequence[Sequence[Any]],
                          np.ndarray | Sequence[Sequence[Any]]]],
    C: np.ndarray | Sequence[Sequence[Any]], D: np.ndarray | Sequence[Sequence[Any]], *,
    parameters: Sequence[UncertainParameter], name: str = "", unit: str = "",
) -> MultiAffineLoop:
    """A multi-affine loop from explicit terms ``(monomial, A_S, B_S)`` (a plain Lur'e
    system with uncertain coefficients; numbers are taken exactly).

    Raises
    ------
    ValueError
        If a monomial repeats an index or names no parameter, or the shapes disagree.
    """
    p = len(parameters)
    if p < 1:
        raise ValueError("parameters must not be empty")
    out = []
    seen: set[frozenset[int]] = set()
    for mono, A, B in terms:
        idx = list(mono)
        key = frozenset(idx)
        if len(key) != len(idx) or not all(0 <= i < p for i in idx) or key in seen:
            raise ValueError(f"monomial {idx!r} must list distinct indices in 0..{p - 1}, once")
        seen.add(key)
        out.append((key, exact.rational_matrix(np.asarray(A, dtype=object)),
                    exact.rational_matrix(np.asarray(B, dtype=object))))
    if frozenset() not in seen:
        raise ValueError("terms need the constant term (monomial [])")
    Cq, Dq = exact.rational_matrix(np.asarray(C, dtype=object)), exact.rational_matrix(
        np.asarray(D, dtype=object))
    float_terms = tuple((tuple(sorted(mo)), _to_float(A), _to_float(B)) for mo, A, B in out)
    ones = {}
    for mo, A, B in float_terms:
        ones[mo] = (A, B)
    # The nominal loop: every theta = 1.
    An = sum(A for A, _ in ones.values())
    Bn = sum(B for _, B in ones.values())
    nominal = LureSystem(A=An, B=Bn, C=_to_float(Cq), D=_to_float(Dq), name=name, unit=unit)
    return MultiAffineLoop(parameters=tuple(parameters), terms=tuple(out), C=Cq, D=Dq,
                           scaling=choose_scaling(nominal), nominal=nominal, case_name=name,
                           _float_terms=float_terms)


def _fq(x: Fraction | int) -> fmpq:
    return cr.fq(x)


def _hcat(X: fmpq_mat, Y: fmpq_mat) -> fmpq_mat:
    return fmpq_mat([[X[i, j] for j in range(X.ncols())] + [Y[i, j] for j in range(Y.ncols())]
                     for i in range(X.nrows())])


def _vcat(X: fmpq_mat, Y: fmpq_mat) -> fmpq_mat:
    return fmpq_mat([[M[i, j] for j in range(M.ncols())] for M in (X, Y)
                     for i in range(M.nrows())])


def _to_float(M: fmpq_mat) -> np.ndarray:
    return np.array([[float(cr.to_fraction(M[i, j])) for j in range(M.ncols())]
                     for i in range(M.nrows())], dtype=float)


def corners(box: Box) -> list[tuple[Fraction, ...]]:
    lo, hi = box
    return [tuple(v) for v in product(*[(a, b) for a, b in zip(lo, hi, strict=True)])]


# ----------------------------------------------------------------------------
# Vertex SDPs
# ----------------------------------------------------------------------------


class _VertexProblems:
    """The min-delta and margin SDPs over ``nv`` vertices, with the vertex matrices as
    DPP parameters so one compilation serves every sub-box of the same dimension."""

    def __init__(self, n: int, nv: int, C: np.ndarray, D: np.ndarray, *, use_q: bool) -> None:
        self.A = [cp.Parameter((n, n)) for _ in range(nv)]
        self.B = [cp.Parameter((n, 1)) for _ in range(nv)]
        eye_n, eye_m = np.eye(n), np.eye(n + 1)
        self.P1 = cp.Variable((n, n), symmetric=True)
        self.q1 = cp.Variable(nonneg=True) if use_q else None
        self.delta = cp.Variable(nonneg=True)
        cons = [self.P1 >> 0]
        for A, B in zip(self.A, self.B, strict=True):
            cons.append(_popov_expr(A, B, C, D, self.P1, self.q1, self.delta) << 0)
        self.min_delta = cp.Problem(cp.Minimize(self.delta), cons)
        self.P2 = cp.Variable((n, n), symmetric=True)
        self.q2 = cp.Variable(nonneg=True) if use_q else None
        self.t = cp.Variable()
        self.dpar = cp.Parameter(nonneg=True)
        cons2 = [self.P2 >> self.t * eye_n, self.t <= 1.0]
        for A, B in zip(self.A, self.B, strict=True):
            cons2.append(_popov_expr(A, B, C, D, self.P2, self.q2, self.dpar) << -self.t * eye_m)
        self.margin = cp.Problem(cp.Maximize(self.t), cons2)

    def set(self, verts: Sequence[tuple[np.ndarray, np.ndarray]]) -> None:
        for (A, B), pa, pb in zip(verts, self.A, self.B, strict=True):
            pa.value, pb.value = A, B


def _popov_expr(A: Any, B: Any, C: np.ndarray, D: np.ndarray, P: Any, q: Any, delta: Any) -> Any:
    top_left = A.T @ P + P @ A
    qq = 0.0 if q is None else q
    top_right = P @ B - qq * (A.T @ C.T) - C.T
    corner = cp.reshape(-2 * qq * (C @ B) - 2 * delta - 2 * float(D[0, 0]), (1, 1), order="C")
    M = cp.bmat([[top_left, top_right], [top_right.T, corner]])
    return 0.5 * (M + M.T)


@dataclass(frozen=True)
class SubBoxCertificate:
    """One sub-box with its own exactly verified certificate.

    Attributes
    ----------
    lo, hi : tuple of Fraction
        Relative changes ``r`` of the sub-box's corners.
    k : Fraction
        The sector ``[0, k]`` proven on the sub-box.
    P : fmpq_mat
    q : fmpq
    vertices : tuple of (r, A, B)
        The exact loop matrices at the ``2^p`` corners.
    k_optimum : float or None
        The sub-box SDP optimum (not proven; information).
    """

    lo: tuple[Fraction, ...]
    hi: tuple[Fraction, ...]
    k: Fraction
    P: fmpq_mat = field(repr=False)
    q: fmpq = field(repr=False)
    vertices: tuple[tuple[tuple[Fraction, ...], fmpq_mat, fmpq_mat], ...] = field(repr=False)
    k_optimum: float | None = None
    #: ``(i, P_i)``: a parameter-dependent ``P(theta) = P + sum theta_i P_i`` (empty: constant)
    P_terms: tuple[tuple[int, fmpq_mat], ...] = field(default=(), repr=False)
    #: ``(i, W_i)``: slacks of the relaxed multi-convexity condition (see
    #: :func:`lurecert.kernel.robust.sub_box_failure`; empty: exact multi-convexity)
    slacks: tuple[tuple[int, fmpq_mat], ...] = field(default=(), repr=False)

    def lyapunov_at(self, theta: Sequence[float]) -> np.ndarray:
        """``P(theta)`` as floats (the plant's own Lyapunov matrix of this certificate)."""
        P = _to_float(self.P)
        for i, Pi in self.P_terms:
            P = P + float(theta[i]) * _to_float(Pi)
        return P

    def contains(self, r: Sequence[float]) -> bool:
        return all(float(a) <= v <= float(b) for a, v, b in zip(self.lo, r, self.hi, strict=True))


class _Engine:
    """Shared state of the searches of one loop and criterion: compiled SDPs, exact
    vertex systems and per-plant bounds (cached by vertex)."""

    def __init__(self, model: MultiAffineLoop, criterion: str) -> None:
        if criterion not in ROBUST_CRITERIA:
            raise ValueError(f"criterion={criterion!r} must be one of "
                             f"{', '.join(ROBUST_CRITERIA)}")
        self.model, self.criterion = model, criterion
        self.use_q = criterion == "popov" and model.nominal.strictly_proper
        nom = model.nominal
        # The affine and parameter-dependent searches use the model's diagonal scaling.
        _, _, self.Cs, self.Ds = model.scaling.apply(nom)
        # The constant-P vertex SDPs use the nominal loop's conditioning similarity (the
        # one lurecert.certify uses): with only a diagonal scaling, a lightly damped
        # observer-based loop can make every vertex SDP fail, which read as "no
        # certificate" (issue 21). P maps back exactly, so only the floats change.
        self.cond: Conditioning = choose_conditioning(nom)
        self._T = _to_float(self.cond.conditioned.T)  # type: ignore[arg-type]
        self._Ti = _to_float(self.cond.conditioned.T_inv)  # type: ignore[arg-type]
        self.Cc = np.asarray(nom.C) @ self._T
        self.Dc = self.cond.g * np.asarray(nom.D)
        self._problems: dict[int, _VertexProblems] = {}
        self._affine: dict[tuple[int, ...], _AffineProblems] = {}
        self._exact: dict[tuple[Fraction, ...], tuple[fmpq_mat, fmpq_mat]] = {}
        self._plant: dict[tuple[float, ...], float] = {}
        self._plant_P: dict[tuple[float, ...], np.ndarray] = {}
        self.sdp_solves = 0
        #: whether the last optimum SDP of :meth:`_targets` gave no usable optimum
        self.locator_failed = False

    def problems(self, nv: int) -> _VertexProblems:
        if nv not in self._problems:
            self._problems[nv] = _VertexProblems(self.model.nominal.n_states, nv, self.Cc,
                                                 self.Dc, use_q=self.use_q)
        return self._problems[nv]

    def scaled(self, r: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        As, Bs, _, _ = self.model.scaling.apply(self.model.lure_at(r))
        return As, Bs

    def conditioned(self, r: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """``(T^-1 A T / omega, g T^-1 B / omega)`` of the plant at ``r``: the data of the
        constant-P vertex SDPs."""
        lure = self.model.lure_at(r)
        c = self.cond
        A = self._Ti @ np.asarray(lure.A) @ self._T / c.omega
        B = c.g * (self._Ti @ np.asarray(lure.B)) / c.omega
        return A, B

    def exact_vertex(self, r: tuple[Fraction, ...]) -> tuple[fmpq_mat, fmpq_mat]:
        if r not in self._exact:
            self._exact[r] = self.model.exact_matrices(r)
        return self._exact[r]

    def plant_bound(self, r: Sequence[float]) -> float:
        """Per-plant SDP optimum of the criterion (not proven: an upper bound on what the
        criterion can prove for this plant).

        0 only when no sector exists (the loop is unstable at ``k = 0`` or the SDP is
        infeasible). A solve that fails is not "no certificate": the criterion's
        frequency-domain bound is used instead, and ``inf`` (no information) if that
        fails too.
        """
        key = tuple(float(v) for v in r)
        if key not in self._plant:
            self._plant[key] = self._plant_bound(key)
        return self._plant[key]

    def _plant_bound(self, key: tuple[float, ...]) -> float:
        lure = self.model.lure_at(key)
        if not lure.is_stable(0.0):
            return 0.0
        pr = self.problems(1)
        pr.set([self.conditioned(key)])
        st = self._solve(pr.min_delta)
        if st in ("infeasible", "infeasible_inaccurate"):
            return 0.0
        if st in LOCATOR_STATUSES and pr.delta.value is not None:
            k = self.cond.g / max(float(pr.delta.value), DELTA_FLOOR)
            if math.isfinite(k) and k > 0:
                P = np.asarray(pr.P1.value)
                self._plant_P[key] = P / max(float(np.linalg.norm(P)), 1e-300)
                return k
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                k = float(frequency_sector(lure, self.criterion).k_max)
        except (FrequencyError, ValueError, ArithmeticError, np.linalg.LinAlgError):
            return math.inf
        return k if k >= 0 and not math.isnan(k) else math.inf

    def plant_lyapunov(self, r: Sequence[float]) -> np.ndarray | None:
        """The per-plant optimum's ``P`` (scaled, unit Frobenius norm), if it was solved."""
        key = tuple(float(v) for v in r)
        self.plant_bound(key)
        return self._plant_P.get(key)

    def _solve(self, prob: cp.Problem, settings: Mapping[str, Any] | None = None) -> str:
        """One Clarabel solve, no retry (a retry recompiles the problem, which costs more
        than the solve; a failed sub-box is split instead)."""
        self.sdp_solves += 1
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            try:
                prob.solve(solver=cp.CLARABEL, **(settings or SOLVER_SETTINGS))
            except cp.error.SolverError:
                return "solver_error"
        return str(prob.status)

    def certify_bisect(self, box: Box, *, k_hi: float, rel_tol: float = 1e-3,
                       lyapunov: str = "constant", affine: Sequence[int] | None = None,
                       ) -> SubBoxCertificate | None:
        """The largest proven ``k`` below ``k_hi`` by bisection on the margin SDP (for
        boxes whose optimum SDP fails, e.g. the common certificate of a wide box)."""
        best: SubBoxCertificate | None = None
        if not (math.isfinite(k_hi) and k_hi > 0):
            return None
        lo, hi = 0.0, float(k_hi)
        floor = float(k_hi) * 1e-6  # below this the common certificate is worthless
        while best is None or hi > lo * (1 + rel_tol):
            mid = math.sqrt(lo * hi) if lo > 0 else hi / 8
            if mid < floor:
                break
            cert = self.certify_with(box, k_fixed=round_down_sig(mid), lyapunov=lyapunov,
                                     affine=affine)
            if cert is None:
                hi = mid
            else:
                best, lo = cert, float(cert.k)
        return best

    def _targets(self, pr: Any, k_fixed: Fraction | None, backoffs: Sequence[float],
                 settings: Mapping[str, Any] | None = None, *, g: float,
                 ) -> tuple[float | None, list[Fraction]] | None:
        """``(k_opt, the k to try)``: ``k_fixed`` alone, or the back-offs below the optimum
        of ``pr.min_delta`` (``None`` when it gives none). The optimum only locates the
        back-offs (the proof is the exact check), so an inaccurate optimum is good enough."""
        if k_fixed is not None:
            return None, [Fraction(k_fixed)]
        st = self._solve(pr.min_delta, settings)
        if st not in LOCATOR_STATUSES or pr.delta.value is None:
            self.locator_failed = True
            return None
        k_opt = g / max(float(pr.delta.value), DELTA_FLOOR)
        if not (math.isfinite(k_opt) and k_opt > 0):
            self.locator_failed = True
            return None
        return k_opt, [round_down_sig(k_opt / (1.0 + b)) for b in backoffs]

    def certify(self, box: Box, *, k_fixed: Fraction | None = None) -> SubBoxCertificate | None:
        """The best exactly verified certificate of one sub-box (at ``k_fixed`` if given)."""
        rs = corners(box)
        pr = self.problems(len(rs))
        pr.set([self.conditioned([float(v) for v in r]) for r in rs])
        g = self.cond.g
        targets = self._targets(pr, k_fixed, BACKOFFS, g=g)
        if targets is None:
            return None
        k_opt, tries = targets
        for k_c in tries:
            if k_c <= 0:
                continue
            pr.dpar.value = g / float(k_c)
            st = self._solve(pr.margin)
            # Any candidate goes to the exact check, which alone proves; the status only
            # filters out solves that returned nothing usable.
            if (st not in LOCATOR_STATUSES or pr.t.value is None or pr.P2.value is None
                    or float(pr.t.value) <= 0):
                continue
            Ps = sym_upper(np.asarray(pr.P2.value))
            q_s = None if pr.q2 is None else max(0.0, float(pr.q2.value))
            tv = float(pr.t.value)
            if np.linalg.eigvalsh(Ps).min() < 0.5 * tv:
                continue
            ok = True
            for A, B in zip(pr.A, pr.B, strict=True):
                Mv = popov_matrix_value(A.value, B.value, self.Cc, self.Dc, Ps, q_s or 0.0,
                                        g / float(k_c))
                if np.linalg.eigvalsh(Mv).max() > -0.5 * tv:
                    ok = False
                    break
            if not ok:
                continue
            cert = self._exact_check(box, rs, Ps, q_s, k_c, k_opt)
            if cert is not None:
                return cert
        return None

    def certify_with(self, box: Box, *, k_fixed: Fraction | None = None,
                     lyapunov: str = "constant", affine: Sequence[int] | None = None,
                     ) -> SubBoxCertificate | None:
        """:meth:`certify` (``lyapunov="constant"``) or :meth:`certify_affine`
        (``"affine"``).

        When the optimum SDP that locates the back-offs fails (it sits on the boundary of
        the feasible set: a nearly lossless loop makes it fail where the margin SDP at a
        fixed ``k`` still solves), the sub-box is bisected on the margin SDP below its
        corners' smallest per-plant bound instead of being given up.
        """
        self.locator_failed = False
        if lyapunov == "affine":
            cert = self.certify_affine(box, k_fixed=k_fixed, affine=affine)
        else:
            cert = self.certify(box, k_fixed=k_fixed)
        if cert is None and k_fixed is None and self.locator_failed:
            k_hi = min(self.plant_bound([float(v) for v in r]) for r in corners(box))
            cert = self.certify_bisect(box, k_hi=k_hi, rel_tol=SUB_BOX_BISECT_RTOL,
                                       lyapunov=lyapunov, affine=affine)
            self.locator_failed = True  # of this box (the bisection's solves reset it)
        return cert

    def affine_problems(self, affine: tuple[int, ...]) -> _AffineProblems:
        if affine not in self._affine:
            self._affine[affine] = _AffineProblems(
                self.model.nominal.n_states, self.model.n_parameters, affine, self.Cc, self.Dc,
                use_q=self.use_q)
        return self._affine[affine]

    def certify_affine(self, box: Box, *, k_fixed: Fraction | None = None,
                       affine: Sequence[int] | None = None,
                       backoffs: Sequence[float] = (1e-3, 1e-2, 5e-2),
                       ) -> SubBoxCertificate | None:
        """The best exactly verified certificate of one sub-box with ``P`` affine in the
        parameters ``affine`` (default all) and relaxed multi-convexity."""
        p = self.model.n_parameters
        aff = tuple(sorted(set(range(p) if affine is None else affine)))
        rs = corners(box)
        pr = self.affine_problems(aff)
        pr.set([self.conditioned([float(v) for v in r]) for r in rs])
        g = self.cond.g
        targets = self._targets(pr, k_fixed, backoffs, AFFINE_SOLVER_SETTINGS, g=g)
        if targets is None:
            return None
        k_opt, tries = targets
        for k_c in tries:
            if k_c <= 0:
                continue
            pr.dpar.value = g / float(k_c)
            st = self._solve(pr.margin, AFFINE_SOLVER_SETTINGS)
            if (st not in LOCATOR_STATUSES or pr.t.value is None or pr.P0.value is None
                    or float(pr.t.value) <= 0):
                continue
            cert = self._affine_exact_check(box, rs, pr, k_c, k_opt)
            if cert is not None:
                return cert
        return None

    def _affine_exact_check(self, box: Box, rs: list[tuple[Fraction, ...]],
                            pr: _AffineProblems, k_c: Fraction, k_opt: float | None,
                            ) -> SubBoxCertificate | None:
        """Round the solution, map it to ``theta`` and original coordinates exactly
        (``P_i^theta = P_i^s / h_i``, ``P0^theta = P0^s - sum c_i P_i^s / h_i``,
        ``W_i^theta = W_i^s / h_i^2``) and check it with the trusted checker."""
        sc = self.cond
        params = self.model.parameters
        th_lo = [cr.theta_of(v, m.mapping) for v, m in zip(box[0], params, strict=True)]
        th_hi = [cr.theta_of(v, m.mapping) for v, m in zip(box[1], params, strict=True)]
        P0 = sc.lyapunov_to_original(sym_upper(np.asarray(pr.P0.value)))
        Pterms, slacks = [], []
        for i in pr.affine:
            h = (th_hi[i] - th_lo[i]) / 2
            c = (th_hi[i] + th_lo[i]) / 2
            Pis = sc.lyapunov_to_original(sym_upper(np.asarray(pr.Pi[i].value)))
            Pth = Pis * cr.fq(1 / h)
            P0 = P0 - Pth * cr.fq(c)
            Pterms.append((i, Pth))
            slacks.append((i, _slack_to_original(np.asarray(pr.W[i].value), sc)
                           * cr.fq(1 / (h * h))))
        q = exact_q(None if pr.q is None else float(pr.q.value), sc)  # type: ignore[arg-type]
        kq = cr.fq(k_c)
        systems = {r: self.exact_vertex(r) for r in rs}
        why = cr.sub_box_failure(systems, self.model.C, self.model.D, box[0], box[1],
                                 [m.mapping for m in params], P0, Pterms, slacks, q, kq,
                                 circle=self.criterion == "circle")
        if why:
            return None
        return SubBoxCertificate(lo=box[0], hi=box[1], k=k_c, P=P0, q=q,
                                 vertices=tuple((r, *systems[r]) for r in rs), k_optimum=k_opt,
                                 P_terms=tuple(Pterms), slacks=tuple(slacks))

    def _exact_check(self, box: Box, rs: list[tuple[Fraction, ...]], Ps: np.ndarray,
                     q_s: float | None, k_c: Fraction, k_opt: float | None,
                     ) -> SubBoxCertificate | None:
        P = self.cond.lyapunov_to_original(sym_upper(Ps))
        q = exact_q(q_s, self.cond)  # type: ignore[arg-type]  # uses omega only
        kq = cr.fq(k_c)
        if cr.lyapunov_failure(P, q, kq, circle=self.criterion == "circle"):
            return None
        verts = []
        for r in rs:
            A, B = self.exact_vertex(r)
            if cr.vertex_lmi_failure(A, B, self.model.C, self.model.D, P, q, kq):
                return None
            verts.append((r, A, B))
        return SubBoxCertificate(lo=box[0], hi=box[1], k=k_c, P=P, q=q, vertices=tuple(verts),
                                 k_optimum=k_opt)


class _AffineProblems:
    """The SDPs of one sub-box with a parameter-dependent ``P(s) = P0 + sum s_i P_i`` in
    the sub-box's normalised coordinates ``s_i in [-1, 1]`` (``theta_i = c_i + h_i s_i``),
    relaxed multi-convexity with slacks ``W_i``:

        M(v) + sum_i W_i < 0 at the vertices (s_i = +-1, so (s_i - 0)^2 = 1),
        N_i + W_i >= 0 at the vertices of the other coordinates, W_i >= 0, P(v) > 0,

    with ``N_i = [[dA_i'P_i + P_i dA_i, P_i dB_i], [dB_i'P_i, 0]]`` and ``dA_i`` half the
    difference of the vertex matrices along ``s_i`` (the ``s_i`` coefficient). The
    vertex matrices are DPP parameters (``dA_i`` are differences of them), so one
    compilation serves every sub-box of one dimension. ``affine`` lists the parameters
    that ``P`` depends on (the others get neither ``P_i`` nor ``W_i``)."""

    def __init__(self, n: int, p: int, affine: Sequence[int], C: np.ndarray, D: np.ndarray, *,
                 use_q: bool) -> None:
        self.signs = list(product((-1, 1), repeat=p))  # the order of corners()
        nv = len(self.signs)
        index = {sg: v for v, sg in enumerate(self.signs)}
        self.affine = tuple(affine)
        self.A = [cp.Parameter((n, n)) for _ in range(nv)]
        self.B = [cp.Parameter((n, 1)) for _ in range(nv)]
        eye_n, eye_m = np.eye(n), np.eye(n + 1)
        self.P0 = cp.Variable((n, n), symmetric=True)
        self.Pi = {i: cp.Variable((n, n), symmetric=True) for i in self.affine}
        self.W = {i: cp.Variable((n + 1, n + 1), symmetric=True) for i in self.affine}
        self.q = cp.Variable(nonneg=True) if use_q else None
        self.delta = cp.Variable(nonneg=True)
        self.dpar = cp.Parameter(nonneg=True)
        self.t = cp.Variable()
        # (i, lower vertex, upper vertex) along s_i
        self.pairs = [(i, v, index[sg[:i] + (1,) + sg[i + 1:]])
                      for i in self.affine for v, sg in enumerate(self.signs) if sg[i] == -1]

        def constraints(dl: Any, margin: Any) -> list[Any]:
            cons = []
            wsum = sum(self.W.values()) if self.W else 0.0
            for v, sg in enumerate(self.signs):
                Pv = self.P0 + sum(sg[i] * self.Pi[i] for i in self.affine)
                cons.append(Pv >> margin * eye_n)
                M = _popov_expr(self.A[v], self.B[v], C, D, Pv, self.q, dl)
                cons.append(M + wsum << -margin * eye_m)
            for i in self.affine:
                cons.append(self.W[i] >> margin * eye_m)
            for i, lo, hi in self.pairs:
                dA = 0.5 * (self.A[hi] - self.A[lo])
                dB = 0.5 * (self.B[hi] - self.B[lo])
                Pi = self.Pi[i]
                tl = dA.T @ Pi + Pi @ dA
                tr = Pi @ dB
                N = cp.bmat([[tl, tr], [tr.T, np.zeros((1, 1))]])
                cons.append(0.5 * (N + N.T) + self.W[i] >> margin * eye_m)
            return cons

        self.min_delta = cp.Problem(cp.Minimize(self.delta), constraints(self.delta, 0.0))
        self.margin = cp.Problem(cp.Maximize(self.t), [self.t <= 1.0]
                                 + constraints(self.dpar, self.t))

    def set(self, verts: Sequence[tuple[np.ndarray, np.ndarray]]) -> None:
        for (A, B), pa, pb in zip(verts, self.A, self.B, strict=True):
            pa.value, pb.value = A, B


def _slack_to_original(Ws: np.ndarray, sc: Conditioning) -> fmpq_mat:
    """A conditioned KYP-space matrix to original coordinates, exactly: the conditioned
    KYP matrix is ``M_s = g S^-T M S^-1`` with ``S = diag(g T^-1, 1)`` (``T`` the
    conditioning similarity), so ``W = S' W_s S / g`` over the rationals."""
    Ti = sc.conditioned.T_inv
    n = Ti.nrows()  # type: ignore[attr-defined]
    g = exact.to_rational(sc.g)
    rows = [[fmpq(0)] * (n + 1) for _ in range(n + 1)]
    for i in range(n):
        for j in range(n):
            rows[i][j] = Ti[i, j] * g  # type: ignore[index]
    rows[n][n] = fmpq(1)
    S = fmpq_mat(rows)
    R = S.transpose() * exact.rational_matrix(sym_upper(Ws)) * S * (fmpq(1) / g)
    return exact.symmetrize(R)


SPLIT_RULES = ("sensitivity", "lyapunov", "widest")


def _split(box: Box, full: Box, bound: Callable[[tuple[Fraction, ...]], Any] | None = None,
           ) -> tuple[Box, Box]:
    """Halve ``box``. Rule ``"widest"``: the coordinate widest relative to the full box.
    With ``bound`` (per-plant bound at a corner): the coordinate along which the
    per-plant bound varies most between opposite corners, times its relative width
    (the resonance moves with J2 and k12, not with the dampings)."""
    lo, hi = box
    d = len(lo)
    widths = [float((hi[i] - lo[i]) / (full[1][i] - full[0][i])) for i in range(d)]
    score = list(widths)
    if bound is not None and d > 1:
        cs = corners(box)
        vals = {r: bound(r) for r in cs}
        var = []
        for i in range(d):
            diffs = [_distance(vals[r[:i] + (hi[i],) + r[i + 1:]], vals[r]) for r in cs
                     if r[i] == lo[i]]
            var.append(sum(diffs) / len(diffs))
        top = max(var)
        if top > 0:
            score = [widths[i] * (var[i] / top + 0.05) for i in range(d)]
    i = max(range(d), key=lambda j: score[j])
    mid = (lo[i] + hi[i]) / 2
    return ((lo, hi[:i] + (mid,) + hi[i + 1:]), (lo[:i] + (mid,) + lo[i + 1:], hi))


# ----------------------------------------------------------------------------
# k_max: branch and bound
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class SearchStep:
    """One step of a branch and bound (for benchmarks and plots)."""

    sub_boxes: int
    k_max: float
    plant_bound: float
    seconds: float


@dataclass(frozen=True)
class RobustBound:
    """The robust sector of one criterion on a box.

    Attributes
    ----------
    criterion : str
    rho : Fraction
        The box is ``rho x`` the case's box.
    k_max : Fraction or None
        ``min`` of the sub-boxes' proven bounds; ``None`` when some sub-box has no proof.
    sub_boxes : tuple of SubBoxCertificate
        A partition of the box (only when ``k_max`` is proven).
    common_k : Fraction or None
        What one common ``(P, q)`` for the whole box proves (the root of the search).
    plant_bound : float
        The smallest per-plant SDP optimum seen (unproven upper bound of ``k_max``).
    converged : bool
        Whether ``k_max >= plant_bound / (1 + tolerance)``.
    reason : str
    steps : tuple of SearchStep
    seconds : float
    sdp_solves : int
    """

    criterion: str
    rho: Fraction
    k_max: Fraction | None
    sub_boxes: tuple[SubBoxCertificate, ...]
    common_k: Fraction | None
    plant_bound: float
    converged: bool
    tolerance: float
    reason: str = ""
    steps: tuple[SearchStep, ...] = ()
    seconds: float = 0.0
    sdp_solves: int = 0


def _distance(a: Any, b: Any) -> float:
    if a is None or b is None:
        return 0.0
    if isinstance(a, np.ndarray):
        return float(np.linalg.norm(a - b))
    return abs(float(a) - float(b))


def _bound_fn(eng: _Engine, split: str) -> Callable[[tuple[Fraction, ...]], Any] | None:
    """What the split rule compares between opposite corners: the per-plant bound
    (``"sensitivity"``) or the per-plant optimum's normalised ``P`` (``"lyapunov"``: how
    much the certificate has to change along each coordinate)."""
    if split not in SPLIT_RULES:
        raise ValueError(f"split={split!r} must be one of {', '.join(SPLIT_RULES)}")
    if split == "widest":
        return None
    if split == "lyapunov":
        return lambda r: eng.plant_lyapunov([float(v) for v in r])
    return lambda r: eng.plant_bound([float(v) for v in r])


def _check_options(tolerance: float, max_sub_boxes: int) -> None:
    if not (isinstance(tolerance, int | float) and math.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance={tolerance!r} must be a finite number > 0")
    if not (isinstance(max_sub_boxes, int) and max_sub_boxes >= 1):
        raise ValueError(f"max_sub_boxes={max_sub_boxes!r} must be a positive integer")


def _check_lyapunov(model: MultiAffineLoop, lyapunov: str, affine: Sequence[int] | None,
                    ) -> None:
    if lyapunov not in LYAPUNOV_FORMS:
        raise ValueError(f"lyapunov={lyapunov!r} must be one of {', '.join(LYAPUNOV_FORMS)}")
    if affine is not None:
        p = model.n_parameters
        if not all(isinstance(i, int) and 0 <= i < p for i in affine):
            raise ValueError(f"affine={list(affine)!r} must list parameter indices in 0..{p - 1}")


def _check_rho(model: MultiAffineLoop, rho: Fraction) -> None:
    if not rho > 0:
        raise ValueError(f"rho={rho!r} must be > 0")
    for p in model.parameters:
        if p.mapping == "inverse" and rho * p.half_range >= 1:
            raise ValueError(f"rho={float(rho)!r} makes the relative change of {p.name} "
                             "reach -1")


def robust_k_max(model: MultiAffineLoop, *, criterion: str = "popov",
                 tolerance: float = DEFAULT_TOLERANCE,
                 max_sub_boxes: int = DEFAULT_MAX_SUB_BOXES, rho: Fraction | int = 1,
                 plant_bound: float | None = None, engine: _Engine | None = None,
                 split: str = "sensitivity", lyapunov: str = "constant",
                 affine: Sequence[int] | None = None,
                 progress: Callable[[SearchStep], None] | None = None) -> RobustBound:
    """Largest sector proven for every plant of ``rho x`` the box, by branch and bound.

    Parameters
    ----------
    model : MultiAffineLoop
    criterion : {"circle", "popov"}
    tolerance : float
        Stop when the worst sub-box is within this relative distance of the
        smallest per-plant bound seen.
    max_sub_boxes : int
        Budget; the result then says ``converged=False``.
    rho : Fraction
    plant_bound : float, optional
        A per-plant bound found elsewhere (e.g. by :func:`worst_plant`).
    split : {"sensitivity", "lyapunov", "widest"}
        Which coordinate of the worst sub-box is halved.
    lyapunov : {"constant", "affine"}
        One constant ``(P, q)`` per sub-box, or ``P(theta)`` affine in the parameters
        ``affine`` (default all) with relaxed multi-convexity on each sub-box.
    affine : sequence of int, optional
    progress : callable, optional
        Called with each :class:`SearchStep`.

    Returns
    -------
    RobustBound
    """
    _check_options(tolerance, max_sub_boxes)
    _check_lyapunov(model, lyapunov, affine)
    rho = Fraction(rho)
    _check_rho(model, rho)
    t0 = time.perf_counter()
    eng = engine if engine is not None else _Engine(model, criterion)
    s0 = eng.sdp_solves
    full = model.box(rho)
    U = math.inf if plant_bound is None else float(plant_bound)

    def bound_at(box: Box) -> float:
        return min(eng.plant_bound([float(v) for v in r]) for r in corners(box))

    heap: list[tuple[float, int, Box, SubBoxCertificate | None]] = []
    counter = 0

    def push(box: Box) -> None:
        nonlocal counter, U
        U = min(U, bound_at(box))
        cert = eng.certify_with(box, lyapunov=lyapunov, affine=affine)
        key = 0.0 if cert is None else float(cert.k)
        heapq.heappush(heap, (key, counter, box, cert))
        counter += 1

    push(full)
    common = heap[0][3] if lyapunov == "constant" else None
    if common is None:
        # The optimum SDP of a wide box often fails; the common certificate's value is
        # then found by bisection (it is reported, not used by the search).
        common = eng.certify_bisect(full, k_hi=U if math.isfinite(U) else 1e6) \
            if lyapunov == "constant" else None
    steps = []
    reason = ""
    converged = False
    while True:
        kmin = heap[0][0]
        steps.append(SearchStep(len(heap), kmin, U, time.perf_counter() - t0))
        if progress is not None:
            progress(steps[-1])
        if U <= 0:
            reason = "some plant of the box has no certificate of this criterion"
            break
        if kmin > 0 and kmin * (1 + tolerance) >= U:
            converged = True
            break
        if len(heap) + 1 > max_sub_boxes:
            reason = f"sub-box budget {max_sub_boxes} reached"
            break
        _, _, box, _ = heapq.heappop(heap)
        for child in _split(box, full, _bound_fn(eng, split)):
            push(child)
    certs = [c for _, _, _, c in heap]
    proven = all(c is not None for c in certs)
    k = min(c.k for c in certs if c is not None) if proven else None
    if not proven and not reason:
        reason = "a sub-box has no certificate"
    return RobustBound(
        criterion=criterion, rho=rho, k_max=k,
        sub_boxes=tuple(c for c in certs if c is not None) if proven else (),
        common_k=None if common is None else common.k, plant_bound=U,
        converged=converged and proven, tolerance=float(tolerance), reason=reason,
        steps=tuple(steps), seconds=time.perf_counter() - t0, sdp_solves=eng.sdp_solves - s0)


# ----------------------------------------------------------------------------
# box_scale: the largest box on which a stiffness is proven
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class BoxProof:
    """A partition of ``rho x`` the box proving the sector ``[0, k]``."""

    rho: Fraction
    k: Fraction
    sub_boxes: tuple[SubBoxCertificate, ...]


@dataclass(frozen=True)
class BoxScale:
    """The largest proven ``rho`` for a stiffness.

    Attributes
    ----------
    rho : Fraction or None
        ``None`` when not even a tiny box is proven.
    capped : bool
        ``rho`` reached the search's cap (``1 + r`` kept positive): the true
        ``box_scale`` may be larger.
    rho_unproven : Fraction or None
        The smallest ``rho`` tried that was not proven.
    proof : BoxProof or None
    """

    k: Fraction
    rho: Fraction | None
    capped: bool
    rho_unproven: Fraction | None
    proof: BoxProof | None
    seconds: float = 0.0
    reason: str = ""


def prove_on_box(model: MultiAffineLoop, k: Fraction, *, criterion: str = "popov",
                 rho: Fraction | int = 1, max_sub_boxes: int = DEFAULT_MAX_SUB_BOXES,
                 engine: _Engine | None = None, split: str = "sensitivity",
                 lyapunov: str = "constant", affine: Sequence[int] | None = None,
                 ) -> BoxProof | None:
    """Prove the sector ``[0, k]`` on ``rho x`` the box by splitting until every sub-box
    has a certificate; ``None`` when impossible (some vertex plant's own bound is below
    ``k``) or over budget (see :func:`box_attempt` for which)."""
    return box_attempt(model, k, criterion=criterion, rho=rho, max_sub_boxes=max_sub_boxes,
                       engine=engine, split=split, lyapunov=lyapunov, affine=affine).proof


@dataclass(frozen=True)
class BoxAttempt:
    """The outcome of :func:`box_attempt`: a proof, or why there is none."""

    proof: BoxProof | None
    reason: str = ""


def box_attempt(model: MultiAffineLoop, k: Fraction, *, criterion: str = "popov",
                rho: Fraction | int = 1, max_sub_boxes: int = DEFAULT_MAX_SUB_BOXES,
                engine: _Engine | None = None, split: str = "sensitivity",
                lyapunov: str = "constant", affine: Sequence[int] | None = None,
                progress: Callable[[Box, SubBoxCertificate | None], None] | None = None,
                ) -> BoxAttempt:
    """:func:`prove_on_box` with the reason of a failure (``progress`` is called with each
    sub-box tried and its certificate or ``None``)."""
    rho = Fraction(rho)
    _check_rho(model, rho)
    _check_lyapunov(model, lyapunov, affine)
    eng = engine if engine is not None else _Engine(model, criterion)
    full = model.box(rho)
    todo: list[Box] = [full]
    done: list[SubBoxCertificate] = []
    while todo:
        box = todo.pop()
        for r in corners(box):
            pb = eng.plant_bound([float(v) for v in r])
            if pb < float(k):
                return BoxAttempt(None, f"the plant at r = {[round(float(v), 6) for v in r]} "
                                  f"has its own {criterion} optimum {pb:.6g} < {float(k):g}")
        cert = eng.certify_with(box, k_fixed=Fraction(k), lyapunov=lyapunov, affine=affine)
        if progress is not None:
            progress(box, cert)
        if cert is not None:
            done.append(cert)
            continue
        if len(done) + len(todo) + 2 > max_sub_boxes:
            return BoxAttempt(None, f"sub-box budget {max_sub_boxes} reached")
        todo.extend(_split(box, full, _bound_fn(eng, split)))
    return BoxAttempt(BoxProof(rho=rho, k=Fraction(k), sub_boxes=tuple(done)))


def robust_box_scale(model: MultiAffineLoop, k: float | Fraction, *, criterion: str = "popov",
                     tolerance: float = DEFAULT_TOLERANCE,
                     max_sub_boxes: int = DEFAULT_MAX_SUB_BOXES,
                     rho_max: Fraction | None = None, engine: _Engine | None = None,
                     lyapunov: str = "constant", affine: Sequence[int] | None = None,
                     ) -> BoxScale:
    """Largest ``rho`` (to relative ``tolerance``) with ``[0, k]`` proven on ``rho x`` the box.

    The search doubles ``rho`` from 1 while proven (up to ``rho_max``, by default
    where some relative change reaches ``MAX_RELATIVE_CHANGE``), then bisects.
    ``lyapunov``, ``affine`` as for :func:`robust_k_max`.
    """
    _check_options(tolerance, max_sub_boxes)
    kq = Fraction(k)
    if not kq > 0:
        raise ValueError(f"k={k!r} must be > 0")
    t0 = time.perf_counter()
    eng = engine if engine is not None else _Engine(model, criterion)
    cap = rho_max if rho_max is not None else min(MAX_RELATIVE_CHANGE / p.half_range
                                                  for p in model.parameters)
    cap = Fraction(cap)

    why: dict[Fraction, str] = {}

    def attempt(rho: Fraction) -> BoxProof | None:
        res = box_attempt(model, kq, criterion=criterion, rho=rho,
                          max_sub_boxes=max_sub_boxes, engine=eng, lyapunov=lyapunov,
                          affine=affine)
        why[rho] = res.reason
        return res.proof

    lo: Fraction | None = None
    lo_proof: BoxProof | None = None
    hi: Fraction | None = None
    rho = min(Fraction(1), cap)
    while True:
        pr = attempt(rho)
        if pr is None:
            hi = rho
            break
        lo, lo_proof = rho, pr
        if rho >= cap:
            break
        rho = min(2 * rho, cap)
    if lo is None:
        lo_try = Fraction(0)
    else:
        lo_try = lo
    assert hi is not None or lo == cap
    if hi is not None:
        while hi - lo_try > tolerance * hi:
            mid = _nice((lo_try + hi) / 2, hi - lo_try)
            if lo is None and mid < Fraction(1, 1024):
                break
            pr = attempt(mid)
            if pr is None:
                hi = mid
            else:
                lo = lo_try = mid
                lo_proof = pr
    capped = lo is not None and lo >= cap
    return BoxScale(k=kq, rho=lo, capped=capped, rho_unproven=hi, proof=lo_proof,
                    seconds=time.perf_counter() - t0,
                    reason=(f"at rho = {float(hi):.6g}: {why.get(hi, '')}" if hi is not None
                            else ""))


def _nice(x: Fraction, width: Fraction) -> Fraction:
    """A short rational near ``x`` (within ``width / 8``)."""
    den = 1
    while Fraction(1, den) > width / 8:
        den *= 2
    return Fraction(math.floor(x * den), den) if math.floor(x * den) > 0 else x


# ----------------------------------------------------------------------------
# The other side of the sandwich: the worst plant
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class WorstPlant:
    """The plants of the box with the smallest bounds (searched, not proven minimal).

    Attributes
    ----------
    parameters : dict
        Relative changes of the plant with the smallest per-plant criterion bound.
    popov : float or None
        Its own exactly verified bound (``certify_criterion``).
    popov_optimum : float
        Its SDP optimum.
    hurwitz_limit : float
        Its Hurwitz limit.
    min_hurwitz : float
        The smallest Hurwitz limit found in the box, at ``min_hurwitz_parameters``.
    evaluations : int
    """

    parameters: dict[str, float]
    popov: float | None
    popov_optimum: float
    hurwitz_limit: float
    min_hurwitz: float
    min_hurwitz_parameters: dict[str, float]
    criterion: str
    evaluations: int
    seconds: float


def _not_nan(v: float) -> float:
    return math.inf if math.isnan(v) else float(v)


def _pattern_search(f: Callable[[np.ndarray], float], starts: Iterable[np.ndarray],
                    lo: np.ndarray, hi: np.ndarray, *, budget: int) -> tuple[np.ndarray, float, int]:
    best_x: np.ndarray | None = None
    best_f = math.inf
    evals = 0
    for x0 in starts:
        fx = _not_nan(f(x0))
        evals += 1
        # the first start is kept even when every value is +inf (an infinite Hurwitz limit)
        if best_x is None or fx < best_f:
            best_x, best_f = x0, fx
    if best_x is None:
        raise ValueError("starts must not be empty")
    x, fx = best_x.copy(), best_f
    step = (hi - lo) / 4
    while evals < budget and np.max(step / np.maximum(hi - lo, 1e-300)) > 1 / 128:
        improved = False
        for i in range(len(x)):
            for sgn in (1, -1):
                y = x.copy()
                y[i] = min(hi[i], max(lo[i], x[i] + sgn * step[i]))
                if y[i] == x[i]:
                    continue
                fy = _not_nan(f(y))
                evals += 1
                if fy < fx:
                    x, fx, improved = y, fy, True
                    break
        if not improved:
            step = step / 2
    return x, fx, evals


def worst_plant(model: MultiAffineLoop, *, criterion: str = "popov", rho: Fraction | int = 1,
                budget: int = 60, engine: _Engine | None = None) -> WorstPlant:
    """Search the box for the plant with the smallest own bound (and Hurwitz limit).

    Starts at every vertex and the centre, then a coordinate pattern search with
    halving steps. The result bounds the robust ``k_max`` from above (numerically:
    the SDP optimum of one plant); its exactly verified own bound is reported too.
    """
    if not (isinstance(budget, int) and budget >= 1):
        raise ValueError(f"budget={budget!r} must be a positive integer")
    _check_rho(model, Fraction(rho))
    t0 = time.perf_counter()
    eng = engine if engine is not None else _Engine(model, criterion)
    lo_f = np.array([float(v) for v in model.box(rho)[0]])
    hi_f = -lo_f
    starts = [np.array([float(v) for v in r]) for r in corners(model.box(rho))]
    starts.append(np.zeros(len(lo_f)))
    x, fx, ev = _pattern_search(lambda r: eng.plant_bound(r), starts, lo_f, hi_f, budget=budget)

    def hl(r: np.ndarray) -> float:
        lure = model.lure_at(r)
        if not lure.is_stable(0.0):
            return 0.0
        return float(hurwitz_limit(lure).k)

    xh, fh, ev2 = _pattern_search(hl, starts, lo_f, hi_f, budget=budget)
    lure = model.lure_at(x)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        own = certify_criterion(lure, "popov" if criterion == "popov" else "circle") \
            if lure.is_stable(0.0) else None
    names = model.names
    return WorstPlant(
        parameters={n: float(v) for n, v in zip(names, x, strict=True)},
        popov=None if own is None else own.k_max, popov_optimum=float(fx),
        hurwitz_limit=hl(x), min_hurwitz=float(fh),
        min_hurwitz_parameters={n: float(v) for n, v in zip(names, xh, strict=True)},
        criterion=criterion, evaluations=ev + ev2, seconds=time.perf_counter() - t0)


# ----------------------------------------------------------------------------
# Parameter-dependent Lyapunov matrix (Gahinet, Apkarian & Chilali 1996)
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class ParameterDependentBound:
    """A single parameter-dependent certificate ``P(theta) = P0 + sum theta_i P_i``.

    ``k`` is proven exactly: ``P(v) > 0`` and ``M(v) < 0`` at every vertex, and the
    ``theta_i^2`` coefficient of ``M`` is positive semidefinite at every vertex of the
    other coordinates (multi-convexity), so ``M(theta)`` is convex along each
    coordinate and its maximum over the box is at a vertex.
    """

    criterion: str
    k: Fraction | None
    k_optimum: float | None
    seconds: float
    reason: str = ""
    certificate: SubBoxCertificate | None = field(default=None, repr=False)


def parameter_dependent_bound(model: MultiAffineLoop, *, criterion: str = "popov",
                              rho: Fraction | int = 1) -> ParameterDependentBound:
    """Best sector proven on the box with an affine ``P(theta)`` and multi-convexity."""
    t0 = time.perf_counter()
    eng = _Engine(model, criterion)
    rho = Fraction(rho)
    _check_rho(model, rho)
    box = model.box(rho)
    rs = corners(box)
    p = model.n_parameters
    n = model.nominal.n_states
    sc = model.scaling
    th_lo = [cr.theta_of(v, m.mapping) for v, m in zip(box[0], model.parameters, strict=True)]
    th_hi = [cr.theta_of(v, m.mapping) for v, m in zip(box[1], model.parameters, strict=True)]
    thetas = [[cr.theta_of(v, m.mapping) for v, m in zip(r, model.parameters, strict=True)]
              for r in rs]
    scaled = {r: eng.scaled([float(v) for v in r]) for r in rs}
    Cs, Ds = eng.Cs, eng.Ds

    def partner(r: tuple[Fraction, ...], i: int, val: Fraction) -> tuple[Fraction, ...]:
        return r[:i] + (val,) + r[i + 1:]

    # The theta_i coefficient of (A, B) at a vertex of the other coordinates.
    def deriv_float(r: tuple[Fraction, ...], i: int) -> tuple[np.ndarray, np.ndarray]:
        Ah, Bh = scaled[partner(r, i, box[1][i])]
        Al, Bl = scaled[partner(r, i, box[0][i])]
        dth = float(th_hi[i] - th_lo[i])
        return (Ah - Al) / dth, (Bh - Bl) / dth

    P0 = cp.Variable((n, n), symmetric=True)
    Pi = [cp.Variable((n, n), symmetric=True) for _ in range(p)]
    use_q = eng.use_q
    q = cp.Variable(nonneg=True) if use_q else None
    dpar = cp.Parameter(nonneg=True)
    delta = cp.Variable(nonneg=True)
    t = cp.Variable()
    eye_n, eye_m = np.eye(n), np.eye(n + 1)

    # The theta_i^2 coefficient of M is N_i = [[dA'P_i + P_i dA, P_i dB], [dB'P_i, 0]]
    # (dA, dB: the theta_i coefficients of A, B at a vertex of the other coordinates).
    # With R_i the rows that dA or dB touch at some vertex, P_i e_j = 0 for j in R_i makes
    # P_i dA = 0 and P_i dB = 0, so N_i = 0: multi-convex exactly, and P_i stays free on
    # the other rows and columns. When dB = 0 and dA = e_j a' with one positive direction a
    # at every vertex, P_i e_j = c a (c >= 0) is allowed instead: N_i = [[2 c a a', 0], 0].
    structure: list[tuple[tuple[int, ...], np.ndarray | None]] = []
    for i in range(p):
        ds = [deriv_float(r, i) for r in rs if r[i] == box[0][i]]
        rows = sorted({int(j) for dA, dB in ds
                       for j in np.flatnonzero(np.any(dA != 0, axis=1) | np.any(dB != 0, axis=1))})
        a0: np.ndarray | None = None
        if len(rows) == 1 and all(not np.any(dB != 0) for _, dB in ds):
            a0 = ds[0][0][rows[0]]
            for dA, _ in ds:
                aj = dA[rows[0]]
                if (aj @ a0) < (1 - 1e-12) * np.linalg.norm(aj) * np.linalg.norm(a0):
                    a0 = None  # not one positive direction at every vertex
                    break
        structure.append((tuple(rows), a0))
    cvec = [cp.Variable(nonneg=True) for _ in range(p)]

    def constraints(dl: Any, margin: Any) -> list[Any]:
        cons = [t <= 1.0]
        for r, th in zip(rs, thetas, strict=True):
            Pv = P0 + sum(float(th[i]) * Pi[i] for i in range(p))
            A, B = scaled[r]
            cons.append(Pv >> margin * eye_n)
            cons.append(_popov_expr(A, B, Cs, Ds, Pv, q, dl) << -margin * eye_m)
        for i in range(p):
            rows_i, a0 = structure[i]
            for j in rows_i:
                cons.append(Pi[i][:, j] == (cvec[i] * a0 if a0 is not None else 0))
        return cons

    opt = cp.Problem(cp.Minimize(delta), constraints(delta, 0.0))
    st = eng._solve(opt)
    if st not in LOCATOR_STATUSES or delta.value is None:
        return ParameterDependentBound(criterion, None, None, time.perf_counter() - t0,
                                       f"SDP status {st!r}")
    k_opt = sc.g / max(float(delta.value), DELTA_FLOOR)
    if not (math.isfinite(k_opt) and k_opt > 0):
        return ParameterDependentBound(criterion, None, None, time.perf_counter() - t0,
                                       f"no positive optimum ({k_opt!r})")
    marg = cp.Problem(cp.Maximize(t), constraints(dpar, t))
    for b in BACKOFFS:
        k_c = round_down_sig(k_opt / (1 + b))
        if k_c <= 0:
            continue
        dpar.value = sc.g / float(k_c)
        st = eng._solve(marg)
        if st not in LOCATOR_STATUSES or t.value is None or float(t.value) <= 0:
            continue
        P0x = exact_lyapunov(np.asarray(P0.value), sc)
        Pix = [_structured(model, eng, box, rs, structure[i], i, np.asarray(v.value), sc)
               for i, v in enumerate(Pi)]
        qx = exact_q(None if q is None else float(q.value), sc)
        if _pd_exact_check(model, eng, box, rs, thetas, P0x, Pix, qx, cr.fq(k_c)):
            cert = SubBoxCertificate(
                lo=box[0], hi=box[1], k=k_c, P=P0x, q=qx,
                vertices=tuple((r, *eng.exact_vertex(r)) for r in rs), k_optimum=k_opt,
                P_terms=tuple((i, Pix[i]) for i in range(p) if Pix[i] != fmpq_mat(n, n)))
            return ParameterDependentBound(criterion, k_c, k_opt, time.perf_counter() - t0,
                                           certificate=cert)
    return ParameterDependentBound(criterion, None, k_opt, time.perf_counter() - t0,
                                   "no back-off verified exactly")


def _structured(model: MultiAffineLoop, eng: _Engine, box: Box, rs: list[tuple[Fraction, ...]],
                st: tuple[tuple[int, ...], np.ndarray | None], i: int, Ps: np.ndarray,
                sc: Scaling) -> fmpq_mat:
    """Exact ``P_i`` (original coordinates) with the structure imposed exactly: columns
    (and rows) ``j`` in ``R_i`` zero, or, in the one-direction case, ``c a`` (``c >= 0``)."""
    n = model.nominal.n_states
    rows_i, a0 = st
    P = exact_lyapunov(Ps, sc)
    rows = [[P[x, y] for y in range(n)] for x in range(n)]
    if a0 is None:
        for j in rows_i:
            for m in range(n):
                rows[m][j] = rows[j][m] = fmpq(0)
        return fmpq_mat(rows)
    j = rows_i[0]
    r = next(r for r in rs if r[i] == box[0][i])
    Ah, _ = eng.exact_vertex(r[:i] + (box[1][i],) + r[i + 1:])
    Al, _ = eng.exact_vertex(r)
    a = [Ah[j, m] - Al[j, m] for m in range(n)]
    aa = sum((x * x for x in a), fmpq(0))
    c = sum((P[m, j] * a[m] for m in range(n)), fmpq(0)) / aa
    c = max(c, fmpq(0))
    for m in range(n):
        rows[m][j] = rows[j][m] = c * a[m]
    return fmpq_mat(rows)


def _pd_exact_check(model: MultiAffineLoop, eng: _Engine, box: Box,
                    rs: list[tuple[Fraction, ...]], thetas: list[list[Fraction]],
                    P0: fmpq_mat, Pi: list[fmpq_mat], q: fmpq, k: fmpq) -> bool:
    p = model.n_parameters
    circle = eng.criterion == "circle"
    for r, th in zip(rs, thetas, strict=True):
        Pv = P0
        for i in range(p):
            Pv = Pv + Pi[i] * cr.fq(th[i])
        if cr.lyapunov_failure(Pv, q, k, circle=circle):
            return False
        A, B = eng.exact_vertex(r)
        if cr.vertex_lmi_failure(A, B, model.C, model.D, Pv, q, k):
            return False
    for i in range(p):
        lo_i, hi_i = box[0][i], box[1][i]
        dth = cr.fq(cr.theta_of(hi_i, model.parameters[i].mapping)
                    - cr.theta_of(lo_i, model.parameters[i].mapping))
        for r in rs:
            if r[i] != lo_i:
                continue
            Ah, Bh = eng.exact_vertex(r[:i] + (hi_i,) + r[i + 1:])
            Al, Bl = eng.exact_vertex(r)
            dA, dB = (Ah - Al) / dth, (Bh - Bl) / dth
            tl = dA.transpose() * Pi[i] + Pi[i] * dA
            tr = Pi[i] * dB
            nn = tl.nrows()
            N = fmpq_mat([[tl[a, b] for b in range(nn)] + [tr[a, 0]] for a in range(nn)]
                         + [[tr[b, 0] for b in range(nn)] + [fmpq(0)]])
            if not cr.positive_semidefinite(N):
                return False
    return True


# ----------------------------------------------------------------------------
# Trade-off curve
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Tradeoff:
    """Robust ``k_max`` against the box scale ``rho``."""

    criterion: str
    rho: tuple[float, ...]
    k_max: tuple[float | None, ...]
    plant_bound: tuple[float, ...]


def robust_tradeoff(model: MultiAffineLoop, rhos: Sequence[float | Fraction], *,
                    criterion: str = "popov", tolerance: float = DEFAULT_TOLERANCE,
                    max_sub_boxes: int = DEFAULT_MAX_SUB_BOXES) -> Tradeoff:
    """Robust ``k_max`` at each ``rho`` (sharing one engine, so vertex bounds are reused)."""
    eng = _Engine(model, criterion)
    ks, us = [], []
    for rho in rhos:
        res = robust_k_max(model, criterion=criterion, tolerance=tolerance,
                           max_sub_boxes=max_sub_boxes, rho=Fraction(rho), engine=eng)
        ks.append(None if res.k_max is None else float(res.k_max))
        us.append(res.plant_bound)
    return Tradeoff(criterion, tuple(float(r) for r in rhos), tuple(ks), tuple(us))


@dataclass(frozen=True)
class TradeoffPlot:
    figure: Any
    ax: Any
    lines: tuple[Any, ...]


def robust_tradeoff_plot(tradeoff: Tradeoff, *, stiffness: float | None = None,
                         unit: str = "N/rad", ax: Any = None) -> TradeoffPlot:
    """Plot robust ``k_max`` and the per-plant bound against ``rho``; returns handles."""
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(5, 3.2))
    else:
        fig = ax.figure
    x = np.asarray(tradeoff.rho)
    k = np.array([np.nan if v is None else v for v in tradeoff.k_max])
    lines = [ax.plot(x, k, "o-", label=f"robust {tradeoff.criterion} k_max (proven)")[0],
             ax.plot(x, tradeoff.plant_bound, "s--", label="smallest per-plant bound")[0]]
    if stiffness is not None:
        lines.append(ax.axhline(stiffness, color="k", lw=0.8, ls=":", label="case stiffness"))
    ax.set_xlabel("box scale rho")
    ax.set_ylabel(f"k [{unit}]" if unit else "k")
    ax.legend(fontsize="small")
    fig.tight_layout()
    return TradeoffPlot(fig, ax, tuple(lines))


@dataclass(frozen=True)
class PartitionPlot:
    figure: Any
    ax: Any
    patches: tuple[Any, ...]


def partition_plot(sub_boxes: Sequence[SubBoxCertificate], *, names: Sequence[str],
                   axes: tuple[int, int] = (0, 1), ax: Any = None) -> PartitionPlot:
    """Draw the sub-box partition in two parameters, coloured by each sub-box's ``k``."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize
    from matplotlib.patches import Rectangle

    i, j = axes
    if ax is None:
        fig, ax = plt.subplots(figsize=(4.5, 4))
    else:
        fig = ax.figure
    ks = [float(s.k) for s in sub_boxes]
    norm = Normalize(min(ks), max(ks) if max(ks) > min(ks) else min(ks) + 1)
    cmap = plt.get_cmap("viridis")
    patches = []
    for s in sub_boxes:
        x0, x1 = float(s.lo[i]), float(s.hi[i])
        y0, y1 = (float(s.lo[j]), float(s.hi[j])) if len(s.lo) > 1 else (0.0, 1.0)
        patch = Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor=cmap(norm(float(s.k))),
                          edgecolor="k", lw=0.5)
        ax.add_patch(patch)
        patches.append(patch)
    ax.autoscale_view()
    ax.set_xlabel(f"relative change of {names[i]}")
    if len(names) > 1:
        ax.set_ylabel(f"relative change of {names[j]}")
    fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, label="sub-box k")
    fig.tight_layout()
    return PartitionPlot(fig, ax, tuple(patches))


# ----------------------------------------------------------------------------
# Certificate document
# ----------------------------------------------------------------------------


def _fs(x: Fraction) -> str:
    return str(x.numerator) if x.denominator == 1 else f"{x.numerator}/{x.denominator}"


def _sub_box_doc(s: SubBoxCertificate) -> dict[str, Any]:
    return {
        "lo": [_fs(v) for v in s.lo], "hi": [_fs(v) for v in s.hi],
        "lo_float": [float(v) for v in s.lo], "hi_float": [float(v) for v in s.hi],
        "k": _fs(s.k), "k_float": float(s.k),
        "q": exact.rational_str(s.q), "q_float": float(cr.to_fraction(s.q)),
        "P_exact": exact.matrix_strs(s.P),
        "P": [[float(cr.to_fraction(s.P[i, j])) for j in range(s.P.ncols())]
              for i in range(s.P.nrows())],
        "vertices": [{"r": [_fs(v) for v in r], "A": exact.matrix_strs(A),
                      "B": exact.matrix_strs(B)} for r, A, B in s.vertices],
        **({"P_terms": [{"parameter": i, "P_exact": exact.matrix_strs(Pi)}
                        for i, Pi in s.P_terms]} if s.P_terms else {}),
        **({"convexity_slack": [{"parameter": i, "W_exact": exact.matrix_strs(W)}
                                for i, W in s.slacks]} if s.slacks else {}),
    }


def certificate_document(model: MultiAffineLoop, criterion: str, *,
                         bound: RobustBound | None, box_proof: BoxProof | None,
                         case_info: Mapping[str, str] | None = None) -> dict[str, Any] | None:
    """The robust certificate (``None`` when nothing was proven)."""
    import datetime as _dt

    from lurecert import __version__

    proofs = []
    if bound is not None and bound.k_max is not None:
        proofs.append({"claim": "k_max", "rho": "1", "k": _fs(bound.k_max),
                       "k_float": float(bound.k_max),
                       "sub_boxes": [_sub_box_doc(s) for s in bound.sub_boxes]})
    if box_proof is not None:
        proofs.append({"claim": "box_scale", "rho": _fs(box_proof.rho),
                       "rho_float": float(box_proof.rho), "k": _fs(box_proof.k),
                       "k_float": float(box_proof.k),
                       "sub_boxes": [_sub_box_doc(s) for s in box_proof.sub_boxes]})
    if not proofs:
        return None
    return {
        "meta": {"format": cr.FORMAT, "version": cr.FORMAT_VERSION, "kind": cr.KIND,
                 "lurecert_version": __version__,
                 "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")},
        "case": dict(case_info or {"name": model.case_name}),
        "criterion": f"robust-{criterion}",
        "unit": model.nominal.unit,
        "parameters": [{"name": p.name, "map": p.mapping, "half_range": _fs(p.half_range),
                        "half_range_float": float(p.half_range)} for p in model.parameters],
        "system": {
            "n": model.nominal.n_states, "state_names": list(model.nominal.state_names),
            "C": exact.matrix_strs(model.C), "D": exact.matrix_strs(model.D),
            "terms": [{"monomial": sorted(mo), "A": exact.matrix_strs(A),
                       "B": exact.matrix_strs(B)} for mo, A, B in model.terms],
        },
        "proofs": proofs,
        "verification": {"status": "verified",
                         "method": "vertex LMIs (multi-affine), exact LDL^T over the "
                                   "rationals; exact sub-box cover"},
    }


# ----------------------------------------------------------------------------
# Campaign support: the robust certificate's V along a simulated draw
# ----------------------------------------------------------------------------


def sub_box_for(sub_boxes: Sequence[SubBoxCertificate], r: Sequence[float],
                ) -> SubBoxCertificate:
    """The first sub-box holding the plant with relative changes ``r``."""
    for s in sub_boxes:
        if s.contains(r):
            return s
    raise ValueError(f"r={list(r)!r} lies outside every sub-box")


@dataclass(frozen=True)
class RobustDrawCheck:
    """One draw checked against the robust certificate (no re-certification)."""

    perturbation: dict[str, float]
    stiffness: float
    converged: bool
    v_increase: float
    passed: bool
    violation: str = ""


def check_draw(case: ImpedanceCase, model: MultiAffineLoop, bound: RobustBound, *,
               perturbation: Mapping[str, float], stiffness: float, location: float,
               x0: Sequence[float], xhat0: Sequence[float] | None = None,
               t_end: float | None = None, v_tolerance: float = 1e-9) -> RobustDrawCheck:
    """Simulate one draw with ``stiffness <= k_max`` and check convergence and the
    decrease of the sub-box certificate's Lur'e-Postnikov function ``V``.

    The simulated plant is :func:`lurecert.model.uncertainty.perturbed_plant` (the campaign's
    plant), so the check also ties the parametrisation to the campaign's model.
    """
    from lurecert.explore.simulate import contact_loop, lyapunov_values, simulate
    from lurecert.model.uncertainty import perturbed_plant

    if bound.k_max is None:
        raise ValueError("the robust bound proves nothing; nothing to check")
    if not (0 <= stiffness and Fraction(stiffness) <= bound.k_max):
        raise ValueError(f"stiffness={stiffness!r} must lie in [0, k_max={float(bound.k_max)}]")
    r = [float(perturbation.get(n, 0.0)) for n in model.names]
    sub = sub_box_for(bound.sub_boxes, r)
    plant = perturbed_plant(case, dict(perturbation))
    loop = contact_loop(case, stiffness=stiffness, location=location, plant=plant)
    sim = simulate(case, stiffness=stiffness, location=location, x0=list(x0),
                   xhat0=None if xhat0 is None else list(xhat0), plant=plant, t_end=t_end)
    P = sub.lyapunov_at(model.theta(r))
    V = lyapunov_values(loop, sim, P, float(cr.to_fraction(sub.q)))
    v0 = float(V[0])
    inc = float(np.max(np.diff(V))) / v0 if v0 > 0 else 0.0
    problems = []
    if not sim.converged:
        problems.append("the simulation did not converge")
    if not np.all(np.isfinite(V)) or inc > v_tolerance:
        problems.append(f"V increased by {inc:.3g} V(0) in one step")
    return RobustDrawCheck(perturbation=dict(perturbation), stiffness=float(stiffness),
                           converged=bool(sim.converged), v_increase=inc, passed=not problems,
                           violation="; ".join(problems))


# ----------------------------------------------------------------------------
# A whole case (what ``lurecert robust`` runs)
# ----------------------------------------------------------------------------

#: Criteria ``lurecert robust`` accepts; those outside ROBUST_CRITERIA report a reason.
CLI_CRITERIA = ("circle", "popov", "zames-falb")
ZAMES_FALB_REASON = ("no robust form yet: its KYP matrix is multi-affine too, but its P need "
                     "not be positive definite, so a robust proof also needs A(theta) Hurwitz "
                     "on the box; not implemented")


@dataclass(frozen=True)
class CriterionRobust:
    """The robust answers of one criterion.

    Attributes
    ----------
    criterion : str
    bound : RobustBound or None
        ``k_max`` on the box (branch and bound), with the common-certificate value.
    box_scale : BoxScale or None
        The largest proven ``rho`` for the case's stiffness.
    parameter_dependent : ParameterDependentBound or None
        The ``P(theta)`` comparison.
    document : dict or None
        The certificate (``None`` when nothing was proven).
    status : str
        ``"verified"`` (``k_max`` proven), ``"failed"`` or ``"unsupported"``.
    reason : str
    seconds : float
    """

    criterion: str
    bound: RobustBound | None
    box_scale: BoxScale | None
    parameter_dependent: ParameterDependentBound | None
    document: dict[str, Any] | None
    status: str
    reason: str = ""
    seconds: float = 0.0

    @property
    def k_max(self) -> Fraction | None:
        return None if self.bound is None else self.bound.k_max


@dataclass(frozen=True)
class RobustCaseResult:
    """``lurecert robust`` on one case."""

    case: ImpedanceCase
    model: MultiAffineLoop
    stiffness: float
    results: dict[str, CriterionRobust]
    worst: WorstPlant
    seconds: float

    @property
    def certified(self) -> bool:
        """Whether some criterion proves the case's stiffness on the whole box."""
        return any(r.k_max is not None and r.k_max >= Fraction(self.stiffness)
                   for r in self.results.values())

    def to_json(self, paths: Mapping[str, str | None] | None = None) -> dict[str, Any]:
        crit: dict[str, Any] = {}
        for name, r in self.results.items():
            b, bs, pd = r.bound, r.box_scale, r.parameter_dependent
            crit[name] = {
                "k_max": None if r.k_max is None else float(r.k_max),
                "k_max_exact": None if r.k_max is None else _fs(r.k_max),
                "box_scale": None if bs is None or bs.rho is None else float(bs.rho),
                "box_scale_exact": None if bs is None or bs.rho is None else _fs(bs.rho),
                "box_scale_capped": None if bs is None else bs.capped,
                "box_scale_unproven": (None if bs is None or bs.rho_unproven is None
                                       else float(bs.rho_unproven)),
                "box_scale_reason": None if bs is None else bs.reason,
                "sub_boxes": None if b is None or b.k_max is None else len(b.sub_boxes),
                "box_scale_sub_boxes": (None if bs is None or bs.proof is None
                                        else len(bs.proof.sub_boxes)),
                "common_k": None if b is None or b.common_k is None else float(b.common_k),
                "parameter_dependent_k": None if pd is None or pd.k is None else float(pd.k),
                "plant_bound": None if b is None else _finite(b.plant_bound),
                "converged": None if b is None else b.converged,
                "certificate": (paths or {}).get(name),
                "status": r.status,
                "reason": r.reason,
                "seconds": r.seconds,
            }
        w = self.worst
        return {
            "case": self.case.name,
            "stiffness": self.stiffness,
            "parameters": {p.name: float(p.half_range) for p in self.model.parameters},
            "criteria": crit,
            "worst_plant": {
                "parameters": w.parameters, "hurwitz_limit": _finite(w.hurwitz_limit),
                "popov": w.popov, "popov_optimum": _finite(w.popov_optimum),
                "min_hurwitz": _finite(w.min_hurwitz),
                "min_hurwitz_parameters": w.min_hurwitz_parameters,
            },
            "seconds": self.seconds,
        }


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def robust_case(case: ImpedanceCase, *, criteria: Sequence[str] = ("popov",),
                tolerance: float = DEFAULT_TOLERANCE, max_sub_boxes: int = DEFAULT_MAX_SUB_BOXES,
                box_scale: bool = True, compare: bool = True,
                case_info: Mapping[str, str] | None = None,
                lyapunov: str = "constant") -> RobustCaseResult:
    """Robust ``k_max``, ``box_scale`` and certificates of every criterion, and the worst plant.

    Parameters
    ----------
    case : ImpedanceCase
        With an ``[uncertainty]`` table.
    criteria : sequence of str
        From ``CLI_CRITERIA``.
    tolerance : float
        Relative tolerance of ``k_max`` against the smallest per-plant bound, and of
        ``box_scale``.
    max_sub_boxes : int
    box_scale : bool
        Also search ``box_scale`` for the case's stiffness.
    compare : bool
        Also compute the parameter-dependent ``P(theta)`` bound; when it proves more than
        the partition, ``k_max`` and the certificate come from it (one sub-box with
        ``P_terms``).
    lyapunov : {"constant", "affine"}
        The Lyapunov matrix of each sub-box of the branch and bound and the box-scale
        search (:func:`robust_k_max`).
    """
    _check_options(tolerance, max_sub_boxes)
    for c in criteria:
        if c not in CLI_CRITERIA:
            raise ValueError(f"criterion={c!r} must be one of {', '.join(CLI_CRITERIA)}")
    t0 = time.perf_counter()
    model = multi_affine_loop(case)
    stiffness = float(case.contact.stiffness)
    results: dict[str, CriterionRobust] = {}
    engines = {c: _Engine(model, c) for c in criteria if c in ROBUST_CRITERIA}
    worst = worst_plant(model, criterion="popov",
                        engine=engines.get("popov") or _Engine(model, "popov"))
    for name in criteria:
        t1 = time.perf_counter()
        if name not in ROBUST_CRITERIA:
            results[name] = CriterionRobust(name, None, None, None, None, "unsupported",
                                            ZAMES_FALB_REASON)
            continue
        eng = engines[name]
        pb = worst.popov_optimum if name == "popov" else None
        bound = robust_k_max(model, criterion=name, tolerance=tolerance,
                             max_sub_boxes=max_sub_boxes, plant_bound=pb, engine=eng,
                             lyapunov=lyapunov)
        bs = None
        if box_scale and stiffness > 0:
            bs = robust_box_scale(model, Fraction(stiffness), criterion=name,
                                  tolerance=tolerance, max_sub_boxes=max_sub_boxes, engine=eng,
                                  lyapunov=lyapunov)
        pd = parameter_dependent_bound(model, criterion=name) if compare else None
        if (pd is not None and pd.certificate is not None and pd.k is not None
                and (bound.k_max is None or pd.k > bound.k_max)):
            # One P(theta) on the whole box proves more than the partition: certify with it.
            bound = RobustBound(
                criterion=name, rho=Fraction(1), k_max=pd.k, sub_boxes=(pd.certificate,),
                common_k=bound.common_k, plant_bound=bound.plant_bound,
                converged=float(pd.k) * (1 + tolerance) >= bound.plant_bound,
                tolerance=float(tolerance),
                reason=("" if float(pd.k) * (1 + tolerance) >= bound.plant_bound else
                        "k_max from the parameter-dependent P(theta) on the whole box, which "
                        f"proves more than the branch and bound ({bound.reason or 'converged'})"),
                steps=bound.steps, seconds=bound.seconds + pd.seconds,
                sdp_solves=bound.sdp_solves)
        doc = certificate_document(model, name, bound=bound,
                                   box_proof=None if bs is None else bs.proof,
                                   case_info=case_info)
        if bound.k_max is not None:
            status, reason = "verified", "" if bound.converged else bound.reason
        else:
            status, reason = "failed", bound.reason or "no sub-box partition was proven"
        results[name] = CriterionRobust(name, bound, bs, pd, doc, status, reason,
                                        time.perf_counter() - t1)
    return RobustCaseResult(case=case, model=model, stiffness=stiffness, results=results,
                            worst=worst, seconds=time.perf_counter() - t0)


def robust_certificate_filename(case_name: str, criterion: str) -> str:
    return f"{case_name}-robust-{criterion}.json"


@dataclass(frozen=True)
class RobustCampaign:
    """Draws checked against one robust certificate (no per-draw certification)."""

    k_max: float
    draws: tuple[RobustDrawCheck, ...]
    seconds: float

    @property
    def passed(self) -> bool:
        return all(d.passed for d in self.draws)

    @property
    def violations(self) -> tuple[RobustDrawCheck, ...]:
        return tuple(d for d in self.draws if not d.passed)


def robust_campaign(case: ImpedanceCase, model: MultiAffineLoop, bound: RobustBound, *,
                    examples: int = 20, seed: int = 0, t_end: float | None = None,
                    ) -> RobustCampaign:
    """Draw plants in the box and stiffnesses in ``[0, k_max]`` (robust) and check each
    with :func:`check_draw`: convergence and the decrease of ``V`` of the sub-box that
    holds the plant. Uniform draws from ``numpy.random.default_rng(seed)``; the screen
    location and initial state vary around the case's as in ``lurecert check``."""
    if not (isinstance(examples, int) and examples >= 1):
        raise ValueError(f"examples={examples!r} must be a positive integer")
    if bound.k_max is None:
        raise ValueError("the robust bound proves nothing; nothing to check")
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    k_max = float(bound.k_max)
    if Fraction(k_max) > bound.k_max:
        k_max = math.nextafter(k_max, 0.0)
    xc0 = case.contact.location
    w = max(abs(xc0), 0.01)
    n = case.plant.n_states
    x0c = np.zeros(n) if case.simulation.x0 is None else np.asarray(case.simulation.x0)
    rad = max(float(np.max(np.abs(x0c))), 2 * abs(xc0), 0.01)
    out = []
    for _ in range(examples):
        pert = {p.name: float(rng.uniform(-1, 1) * float(p.half_range))
                for p in model.parameters}
        x0 = x0c + rng.uniform(-rad, rad, n)
        out.append(check_draw(case, model, bound, perturbation=pert,
                              stiffness=float(rng.uniform(0, k_max)),
                              location=float(rng.uniform(xc0 - w, xc0 + w)), x0=list(x0),
                              xhat0=list(x0 + rng.uniform(-0.1 * rad, 0.1 * rad, n)),
                              t_end=t_end))
    return RobustCampaign(k_max=k_max, draws=tuple(out), seconds=time.perf_counter() - t0)


__all__ = [
    "BoxAttempt", "BoxProof", "BoxScale", "CriterionRobust", "MultiAffineLoop",
    "ParameterDependentBound", "PartitionPlot", "RobustBound", "RobustCampaign",
    "RobustCaseResult", "RobustDrawCheck", "SearchStep", "SubBoxCertificate", "Tradeoff",
    "TradeoffPlot", "UncertainParameter", "WorstPlant", "box_attempt", "certificate_document",
    "check_draw", "corners", "multi_affine_from_terms", "multi_affine_loop",
    "parameter_dependent_bound", "partition_plot", "prove_on_box", "robust_box_scale",
    "robust_campaign", "robust_case", "robust_certificate_filename", "robust_k_max",
    "robust_tradeoff", "robust_tradeoff_plot", "sub_box_for", "worst_plant",
]
