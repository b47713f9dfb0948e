"""TRUSTED checker of on/off (impact-map) certificates, from the file alone.

This module imports only the standard library, numpy, python-flint and
:mod:`lurecert.kernel.exact` / :mod:`lurecert.kernel.errors`. It trusts nothing the file says
about itself (status, margins): it rebuilds the loop from the stored design
(exact rationals), normalises it about the in-contact equilibrium exactly, and
proves the impact-map inequalities with ball arithmetic (python-flint ``arb``,
``arb_mat``) on every cell of the stored cover of the flight times, plus an
analytic tail for long flights.

The mathematics (see :mod:`lurecert.criteria.onoff` for the proof sketch)
-------------------------------------------------------------------------
Normalised loop (states ``x`` scaled by ``D``, time by ``ts``): free mode
``x' = A_f x + f_f``, contact mode ``x' = A_c x`` (equilibrium ``0``), switching
surface ``S = {c x = -1}``, contact iff ``c x > -1``. Homogeneous surface
coordinates ``eta = X^-1 x`` (``c X = [0, .., 0, -1]``); a mode ``j`` flight is
written in its own chart ``X_j`` (base point ``X_j e_n`` on ``S``). With
``phi_1(M) = sum M^m/(m+1)!``, ``phi_2(M) = sum M^m/(m+2)!``,
``W_j = A_j X_j + f_j e_n'``:

* landing condition ``hhat(t) eta' = 0``, ``hhat = c phi_1(A_j t) W_j``; its last
  entry ``hhat_n(t)`` must not vanish (checked), ``E(t) = [I; -hhat_y/hhat_n]``;
* ``S_j = X^-1 X_j``, ``U = X^-1 phi_1(A_j t) W_j``, ``r1 = -c A_j phi_2(A_j t) W_j E``,
  ``ell' = c A_c X`` (the normal velocity, the same for both modes on ``S``),
  ``P_- = P_+ + ell mu' + mu ell'``;
* ``Rhat(t) = sigma sym(r1' mu' S_j E) + sym(E' S_j' P_b U E) + t E'U'P_b U E + S-proc``,
  ``sigma = -1`` for the free map (``P_- -> P_+``), ``+1`` for the contact map
  (``P_+ -> P_-``); ``Rhat(t) = (V_b(landing) - V_a(start)) / t`` on the landing set.
  S-procedure: ``a = s_a r1``, ``b = s_b (r1 + ell' U E)``, ``c3 = e_n' E``
  (start / end normal velocity signs and the homogeneous coordinate), adding
  ``t tau_ab sym(a'b)/2 + tau_a3 sym(a'c3)/2 + tau_b3 sym(b'c3)/2`` with ``tau >= 0``.

Each cell ``[t_lo, t_hi]`` of ``[0, t_max]`` proves ``-Rhat(t) > 0`` for every ``t`` in
it by an order-``m`` Taylor-model test (:func:`check_cell_order`, ``m = cover.order``):
the Taylor coefficients ``c_i = Rhat^(i)(t0) / i!`` of every quantity are propagated in
ball arithmetic (products, the scalar inverse ``1 / hhat_n``), from ``phi_1(A t)``,
``phi_2(A t)``: near ``t = 0`` through ``phi_0 .. phi_(m+2)`` of one block exponential (no
division by ``t``), away from 0 through ``psi_q = t^q phi_q(A t)`` (``psi_q' = psi_(q-1)``)
and the exact series of ``t^-p``. At the midpoint ``t_m`` the coefficients ``c_0 ..
c_(m-1)`` are tight balls; over the whole cell, ``c_m`` is a ball enclosure of
``Rhat^(m)(xi) / m!``, so (Taylor with the Lagrange remainder, entry by entry)
``Rhat(t_m + s) = P(s) + E(s)``, ``P(s) = sum_(i<m) c_i s^i``, ``||E(s)||_2 <= h^m
max_row_sum |c_m|``. On ``s in [-h, h]`` the matrix polynomial ``P`` is a convex
combination of its Bernstein coefficients ``B_0 .. B_(m-1)`` (the Bernstein basis is
non-negative and sums to 1), so ``-Rhat(t) >= min_k (-B_k) - ||E||``; each
``-B_k - h^m max_row_sum |c_m| I`` is proven positive definite by an LDL^T in ball
arithmetic (ball arithmetic encloses the exact pivots of every matrix in the ball: all
pivots positive balls is Sylvester's criterion for each of them). ``m = 2`` is the older
second-order test (:func:`check_cell_taylor`, kept as the benchmark's baseline).

For ``t >= t_max`` every quantity depends on ``t`` only through
``e^{A_j t} = e^{A_j t_max} e^{A_j s}``, ``s >= 0``, enclosed by ``e^{A_j t_max}`` times the
entrywise box ``[-beta, beta]`` with ``beta >= sup_s ||e^{A_j s}||_F`` (semigroup
property, needs ``||e^{A_j t_max}||_F < 1``); the undivided ``R = t Rhat`` is proven
negative definite on that set.

What is proven: ONE stiffness
-----------------------------
A passing certificate proves global asymptotic stability of the in-contact equilibrium
for exactly the spring ``k = sector.upper_exact``: the contact mode is ``A_r - b_r Cc k``
for that one ``k``, and the normalisation (equilibrium, penetration), the charts and
every cell depend on it. Nothing is claimed for any other stiffness, below or above
(the document's ``claim`` is ``"stiffness"``; a file claiming ``"sector"`` is refused).
Stability at ``k`` does not imply stability below ``k`` for this loop in general, so no
sector ``[0, k]`` follows. Why no interval of stiffnesses is proven: the same
``P_+``, ``mu`` and multipliers with ``k`` moved by 1 N/rad (1266, and 1264) already
fail the cell test on the paper's case (``docs/onoff.md``), so intervals would need
k-cells narrower than 1 N/rad, each its own SDP, chained over the 194 N/rad from the
Zames-Falb bound 1071 to 1265: hundreds of certificates.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
from flint import arb, arb_mat, ctx, fmpq, fmpq_mat

from lurecert.kernel import exact
from lurecert.kernel.errors import VerificationError
from lurecert.kernel.routh import routh_hurwitz_poly

#: The criterion name of these certificates.
CRITERION = "on-off"
#: What the certificate assumes about the contact.
ASSUMPTION = "exactly this unilateral spring, time-invariant"
#: What a passing certificate proves (the document's ``claim`` field): the one linear
#: spring ``k = sector.upper_exact``, not the stiffnesses below it (see "What is proven").
CLAIM = "stiffness"
FORMAT = "lurecert-certificate"
FORMAT_VERSION = 1
#: Bounds on what a file may ask the checker to do.
MAX_STATES = 12
MAX_CELLS = 200_000
MAX_DIGITS = 400
MAX_PREC = 1024
TAIL_SPLITS = 2048


@dataclass(frozen=True)
class OnOffOutcome:
    """Result of re-checking an on/off certificate.

    Attributes
    ----------
    passed : bool
    reason : str
        ``""`` when passed, else the first failed check.
    k : Fraction
        The claimed contact stiffness.
    criterion : str
    assumption : str
    cells : int
        Number of flight-time cells checked (both maps).
    max_radius : float
        The largest radius bound met on a cell (after the midpoint).
    min_margin : float
        Smallest ``lambda_min(mid) - radius`` over the cells, as a float (reporting only).
    """

    passed: bool
    reason: str
    k: Fraction
    criterion: str = CRITERION
    assumption: str = ASSUMPTION
    cells: int = 0
    max_radius: float = 0.0
    min_margin: float = 0.0


# ----------------------------------------------------------------------------
# Parsing
# ----------------------------------------------------------------------------


def _get(doc: Mapping[str, Any], path: str) -> Any:
    cur: Any = doc
    for part in path.split("."):
        if not isinstance(cur, Mapping) or part not in cur:
            raise VerificationError(f"certificate field {path!r} is missing")
        cur = cur[part]
    return cur


def _rat(v: Any, field: str) -> fmpq:
    if isinstance(v, bool) or not isinstance(v, (str, int)):
        raise VerificationError(f"certificate field {field!r} must be an exact 'p/q' string")
    s = str(v).strip()
    if len(s) > MAX_DIGITS:
        raise VerificationError(f"certificate field {field!r} has more than {MAX_DIGITS} "
                                "characters")
    try:
        fr = Fraction(s)
    except (ValueError, ZeroDivisionError):
        raise VerificationError(f"certificate field {field!r}={s[:40]!r} is not a rational") from None
    return fmpq(fr.numerator, fr.denominator)


def _rat_vec(v: Any, field: str, n: int | None = None) -> list[fmpq]:
    if not isinstance(v, list) or (n is not None and len(v) != n) or len(v) > MAX_STATES:
        raise VerificationError(f"certificate field {field!r} must be a list"
                                + (f" of {n} numbers" if n is not None else ""))
    return [_rat(x, f"{field}[{i}]") for i, x in enumerate(v)]


def _rat_mat(v: Any, field: str, rows: int | None = None, cols: int | None = None) -> fmpq_mat:
    if not isinstance(v, list) or not v or len(v) > MAX_STATES:
        raise VerificationError(f"certificate field {field!r} must be a non-empty matrix")
    if rows is not None and len(v) != rows:
        raise VerificationError(f"certificate field {field!r} must have {rows} rows")
    out = [_rat_vec(r, f"{field}[{i}]", cols if cols is not None else None)
           for i, r in enumerate(v)]
    w = len(out[0])
    if any(len(r) != w for r in out):
        raise VerificationError(f"certificate field {field!r} has rows of unequal length")
    return fmpq_mat(out)


def _col(m: fmpq_mat, j: int) -> fmpq_mat:
    return fmpq_mat([[m[i, j]] for i in range(m.nrows())])


def _row(v: Sequence[fmpq]) -> fmpq_mat:
    return fmpq_mat([list(v)])


def _colv(v: Sequence[fmpq]) -> fmpq_mat:
    return fmpq_mat([[x] for x in v])


# ----------------------------------------------------------------------------
# Exact model
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class _Model:
    n: int
    k: fmpq
    A_modes: tuple[fmpq_mat, fmpq_mat]  # free, contact (normalised, scaled)
    f_modes: tuple[fmpq_mat, fmpq_mat]  # columns
    c: fmpq_mat  # row


def _hurwitz_exact(M: fmpq_mat, what: str) -> str:
    """Decide exactly whether ``M`` is Hurwitz (Routh over Q); returns a reason or ""."""
    if not routh_hurwitz_poly(M.charpoly()):
        return f"{what} is not Hurwitz (exact Routh-Hurwitz test)"
    return ""


def _reduced_system(doc: Mapping[str, Any]) -> tuple[fmpq_mat, fmpq_mat, fmpq_mat, fmpq, str]:
    """``(A_r, b_r, c_r, xc, reason)`` of the loop the contact drives (exact)."""
    kind = _get(doc, "system.kind")
    if kind == "impedance":
        d = _get(doc, "system.impedance")
        A = _rat_mat(_get(d, "A") if "A" in d else None, "system.impedance.A")
        n = A.nrows()
        if A.ncols() != n:
            raise VerificationError("certificate field 'system.impedance.A' must be square")
        B = _rat_mat(_get(d, "B"), "system.impedance.B", rows=n)
        m = B.ncols()
        C = _rat_mat(_get(d, "C"), "system.impedance.C", cols=n)
        L = _rat_mat(_get(d, "L"), "system.impedance.L", rows=m, cols=n)
        cf = _rat_mat(_get(d, "c"), "system.impedance.c", rows=m, cols=1)
        Kf = _rat_mat(_get(d, "Kf"), "system.impedance.Kf", rows=n, cols=C.nrows())
        out = _rat_vec(_get(d, "output"), "system.impedance.output", n)
        xc = _rat(_get(d, "location"), "system.impedance.location")
        # The nominal 8-state loop [x, xhat] (as lurecert.model.lure.impedance_lure), in the
        # coordinates [x, e = x - xhat]: its e-block must be autonomous (checked exactly).
        Z = fmpq_mat(n, n)
        A8 = _block([[A, -B * L], [Kf * C, A - B * L - Kf * C]])
        Bf = _rat_mat(_get(d, "input"), "system.impedance.input", rows=n, cols=1)
        B8 = _vstack(B * cf - Bf, B * cf)
        T = _block([[_eye(n), Z], [_eye(n), -_eye(n)]])
        Ti = _block([[_eye(n), Z], [_eye(n), -_eye(n)]])  # T is an involution
        A8t, B8t = T * A8 * Ti, T * B8
        for i in range(n, 2 * n):
            for j in range(n):
                if A8t[i, j] != 0:
                    return A, B, C, xc, "the observer error is driven by the plant state"
            if B8t[i, 0] != 0:
                return A, B, C, xc, "the observer error is driven by the contact force"
        reason = _hurwitz_exact(_sub(A8t, n, 2 * n, n, 2 * n), "A - Kf C")
        Ar = _sub(A8t, 0, n, 0, n)
        br = _sub(B8t, 0, n, 0, 1)
        return Ar, br, _row(out), xc, reason
    if kind == "lure":
        d = _get(doc, "system.lure")
        A = _rat_mat(_get(d, "A"), "system.lure.A")
        n = A.nrows()
        if A.ncols() != n:
            raise VerificationError("certificate field 'system.lure.A' must be square")
        B = _rat_mat(_get(d, "B"), "system.lure.B", rows=n, cols=1)
        C = _rat_mat(_get(d, "C"), "system.lure.C", rows=1, cols=n)
        xc = _rat(_get(d, "location"), "system.lure.location")
        return A, B, C, xc, ""
    raise VerificationError(f"certificate field 'system.kind'={kind!r} must be 'impedance' "
                            "or 'lure'")


def _eye(n: int) -> fmpq_mat:
    m = fmpq_mat(n, n)
    for i in range(n):
        m[i, i] = 1
    return m


def _sub(m: fmpq_mat, r0: int, r1: int, c0: int, c1: int) -> fmpq_mat:
    return fmpq_mat([[m[i, j] for j in range(c0, c1)] for i in range(r0, r1)])


def _block(rows: list[list[fmpq_mat]]) -> fmpq_mat:
    out = []
    for br in rows:
        for i in range(br[0].nrows()):
            out.append([blk[i, j] for blk in br for j in range(blk.ncols())])
    return fmpq_mat(out)


def _vstack(a: fmpq_mat, b: fmpq_mat) -> fmpq_mat:
    return fmpq_mat([[a[i, j] for j in range(a.ncols())] for i in range(a.nrows())]
                    + [[b[i, j] for j in range(b.ncols())] for i in range(b.nrows())])


def _model(doc: Mapping[str, Any]) -> tuple[_Model, str]:
    Ar, br, cr, xc, reason = _reduced_system(doc)
    n = Ar.nrows()
    if n < 2 or n > MAX_STATES:
        raise VerificationError(f"the loop must have 2..{MAX_STATES} states, not {n}")
    k = _rat(_get(doc, "sector.upper_exact"), "sector.upper_exact")
    if reason:
        return _Model(n, k, (Ar, Ar), (br, br), cr), reason
    if not k > 0:
        return _Model(n, k, (Ar, Ar), (br, br), cr), "the stiffness must be positive"
    # xc < 0 also puts the free mode's equilibrium (x = 0, y = 0 > xc) inside the contact
    # region: with A_r Hurwitz no trajectory can stay free for ever.
    if not xc < 0:
        return (_Model(n, k, (Ar, Ar), (br, br), cr),
                "the screen location must be negative (preload: the equilibrium in contact)")
    Ac = Ar - br * cr * k
    for M, what in ((Ar, "the free mode"), (Ac, "the contact mode")):
        r = _hurwitz_exact(M, what)
        if r:
            return _Model(n, k, (Ar, Ac), (br, br), cr), r
    # x' = A_r x - b_r F, F = k max(0, c x - xc); in contact A_c x_eq = -k b_r xc.
    xeq = Ac.solve(br * (-k * xc))
    delta = (cr * xeq)[0, 0] - xc
    if not delta > 0:
        return _Model(n, k, (Ar, Ac), (br, br), cr), "no equilibrium in contact"
    # x~ = (x - x_eq)/delta: free x~' = A_r x~ + k b_r, contact x~' = A_c x~, S: c x~ = -1.
    sc = _rat_vec(_get(doc, "scaling.state"), "scaling.state", n)
    ts = _rat(_get(doc, "scaling.time"), "scaling.time")
    if not ts > 0 or any(not s > 0 for s in sc):
        raise VerificationError("certificate field 'scaling' must hold positive numbers")
    D = fmpq_mat(n, n)
    Di = fmpq_mat(n, n)
    for i in range(n):
        D[i, i] = sc[i]
        Di[i, i] = 1 / sc[i]
    Af = Di * Ar * D * ts
    Acs = Di * Ac * D * ts
    ff = Di * br * (k * ts)
    return _Model(n, k, (Af, Acs), (ff, fmpq_mat(n, 1)), cr * D), ""


# ----------------------------------------------------------------------------
# Ball arithmetic
# ----------------------------------------------------------------------------


def _arb(m: fmpq_mat) -> arb_mat:
    return arb_mat(m)


def _fro_upper(m: arb_mat) -> arb:
    s = arb(0)
    for i in range(m.nrows()):
        for j in range(m.ncols()):
            s += arb(abs(m[i, j]).upper()) ** 2
    return arb(s.upper()).sqrt()


def _phi_series(M: arb_mat, p: int) -> arb_mat:
    """``phi_p(M) = sum_m M^m / (m + p)!`` with a rigorous tail (any ball matrix M)."""
    n = M.nrows()
    r = _fro_upper(M).upper()
    N = 12
    while True:
        tail = arb(r) ** (N + 1) / arb(math.factorial(N + 1)) * arb(r).exp()
        if tail.upper() < arb(2) ** (-ctx.prec) or N > 400:
            break
        N += 8
    out = arb_mat(n, n)
    term = arb_mat(_eye(n))
    for m in range(N + 1):
        out += term * (arb(1) / arb(math.factorial(m + p)))
        term = term * M
    rad = arb(0, tail.upper())
    return out + arb_mat([[rad] * n for _ in range(n)])


def _expm_cell(A: arb_mat, lo: fmpq, hi: fmpq) -> arb_mat:
    """An enclosure of ``{e^{A t}: lo <= t <= hi}``, centred: ``e^{A lo} e^{A s}``."""
    E0 = (A * arb(lo)).exp()
    half = (hi - lo) / 2
    return E0 * (A * arb(half, arb(half).upper())).exp()


def _cell_phis(A: arb_mat, lo: fmpq, hi: fmpq) -> tuple[arb_mat, arb_mat, arb]:
    """Enclosures of ``phi_1(A t)``, ``phi_2(A t)`` and ``t`` over ``[lo, hi]``."""
    mid = (lo + hi) / 2
    t = arb(arb(mid), arb((hi - lo) / 2).upper())
    n = A.nrows()
    normA = _fro_upper(A).upper()
    if arb(hi) * normA <= 2:
        M = A * t
        return _phi_series(M, 1), _phi_series(M, 2), t
    if not lo > 0:
        raise VerificationError("a cell reaching t = 0 must satisfy t_hi ||A||_F <= 2")
    E = _expm_cell(A, lo, hi)
    I = arb_mat(_eye(n))
    Mi = A.inv() * (arb(1) / t)
    P1 = Mi * (E - I)
    P2 = Mi * (P1 - I)
    return P1, P2, t


def _sym(m: arb_mat) -> arb_mat:
    return m + m.transpose()


def _outer_sym(a: arb_mat, b: arb_mat) -> arb_mat:
    """``(a' b + b' a) / 2`` for row vectors a, b."""
    return (a.transpose() * b + b.transpose() * a) * arb(fmpq(1, 2))


def _neg_definite_margin(R: arb_mat, extra: fmpq | None = None) -> tuple[bool, float, float]:
    """Prove every symmetric matrix in the ball matrix ``R`` negative definite.

    Returns ``(proven, radius, margin_estimate)``.
    """
    m = R.nrows()
    S = -R
    mid = fmpq_mat(m, m)
    rad = [fmpq(0)] * m
    for i in range(m):
        for j in range(m):
            e = (S[i, j] + S[j, i]) * arb(fmpq(1, 2))
            p, q = e.mid().man_exp()
            mid[i, j] = fmpq(int(p)) * (fmpq(2) ** int(q)) if q >= 0 else fmpq(int(p), 2 ** (-int(q)))
            rp, rq = e.rad().man_exp()
            rr = fmpq(int(rp)) * (fmpq(2) ** int(rq)) if rq >= 0 else fmpq(int(rp), 2 ** (-int(rq)))
            rad[i] += rr
    r = max(rad) + (extra if extra is not None else fmpq(0))
    M = mid - _eye(m) * r
    ok = exact.ldl_positive_definite(exact.symmetrize(M)).positive_definite
    midf = np.array([[float(Fraction(int(mid[i, j].p), int(mid[i, j].q))) for j in range(m)]
                     for i in range(m)])
    rf = float(Fraction(int(r.p), int(r.q)))
    return ok, rf, float(np.linalg.eigvalsh(midf)[0]) - rf


# ----------------------------------------------------------------------------
# The impact-map inequality
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class _MapData:
    A: arb_mat
    W: arb_mat
    S: arb_mat
    Xi: arb_mat
    c: arb_mat
    ell: arb_mat
    Pb: arb_mat
    Pa: arb_mat
    mu: arb_mat  # row
    sigma: int
    sa: int
    sb: int


def _landing(hh: arb_mat, n: int) -> tuple[arb_mat, arb]:
    hn = hh[0, n - 1]
    E = arb_mat(n, n - 1)
    for i in range(n - 1):
        E[i, i] = arb(1)
        E[n - 1, i] = -hh[0, i] / hn
    return E, hn


def _rhat(md: _MapData, P1: arb_mat, P2: arb_mat, t: arb, tau: Sequence[fmpq],
          n: int) -> tuple[arb_mat, arb]:
    hh = md.c * P1 * md.W
    E, hn = _landing(hh, n)
    SE = md.S * E
    UE = md.Xi * P1 * md.W * E
    r1 = -(md.c * md.A * P2 * md.W * E)
    r2 = md.mu * SE
    R = _outer_sym(r1, r2) * arb(2 * md.sigma)
    R += _sym(SE.transpose() * md.Pb * UE)
    R += UE.transpose() * md.Pb * UE * t
    a = r1 * arb(md.sa)
    b = (r1 + md.ell * UE) * arb(md.sb)
    c3 = arb_mat([[E[n - 1, i] for i in range(n - 1)]])
    R += _outer_sym(a, b) * (t * arb(tau[0]))
    R += _outer_sym(a, c3) * arb(tau[1])
    R += _outer_sym(b, c3) * arb(tau[2])
    return R, hn


def _r_tail(md: _MapData, Eexp: arb_mat, Ainv: arb_mat, tau: Sequence[fmpq],
            n: int) -> tuple[arb_mat, arb]:
    """Undivided ``R`` with ``e^{A t}`` replaced by the enclosure ``Eexp``."""
    G = Ainv * (Eexp - arb_mat(_eye(n)))  # = t phi_1(A t)
    hh = md.c * G * md.W
    E, hn = _landing(hh, n)
    SE = md.S * E
    TE = SE + md.Xi * G * md.W * E
    R = TE.transpose() * md.Pb * TE - SE.transpose() * md.Pa * SE
    a = md.ell * SE * arb(md.sa)
    b = md.ell * TE * arb(md.sb)
    c3 = arb_mat([[E[n - 1, i] for i in range(n - 1)]])
    R += _outer_sym(a, b) * arb(tau[0])
    R += _outer_sym(a, c3) * arb(tau[1])
    R += _outer_sym(b, c3) * arb(tau[2])
    return R, hn


def _tail_box(A: arb_mat, t_max: fmpq) -> arb_mat | None:
    """An enclosure of ``{e^{A t}: t >= t_max}``, or None when ``||e^{A t_max}||_F >= 1``.

    ``e^{A t} = e^{A t_max} e^{A s}`` with ``s >= 0``; every entry of ``e^{A s}`` is bounded
    by ``beta = sup_{s >= 0} ||e^{A s}||_F``, and with ``rho = ||e^{A t_max}||_F < 1`` the
    semigroup property (``s = s1 + m t_max``) gives ``beta = sup_{0 <= s <= t_max}``, bounded
    over :data:`TAIL_SPLITS` centred sub-cells.
    """
    n = A.nrows()
    Et = (A * arb(t_max)).exp()
    if not _fro_upper(Et) < 1:
        return None
    # The sup over s >= 0 is the sup over [0, T1] for any T1 <= t_max with
    # ||e^{A T1}||_F < 1 (s = s1 + m T1 and ||.||_F is submultiplicative): the smallest
    # T1 = t_max / 2^j that has it keeps the sub-cells of t_max / TAIL_SPLITS.
    T1 = t_max
    while T1 * TAIL_SPLITS > t_max and _fro_upper((A * arb(T1 / 2)).exp()) < 1:
        T1 = T1 / 2
    beta = arb(0)
    step = t_max / TAIL_SPLITS
    for i in range(int(T1 / step)):
        lo = step * i
        b = _fro_upper(_expm_cell(A, lo, lo + step))
        beta = arb(max(beta.upper(), b.upper()))
    return Et * arb_mat([[arb(0, beta.upper())] * n for _ in range(n)])


def _map_data(model: _Model, X: fmpq_mat, Xi: fmpq_mat, charts: Sequence[fmpq_mat],
              ell: fmpq_mat, Pp: fmpq_mat, Pm: fmpq_mat, mu: fmpq_mat,
              en: fmpq_mat) -> list[_MapData]:
    out = []
    for j, nm in enumerate(("free", "contact")):
        Aj = model.A_modes[j]
        Xj = charts[j]
        W = Aj * Xj + model.f_modes[j] * en
        sigma, sa, sb = (-1, -1, 1) if nm == "free" else (1, 1, -1)
        Pb, Pa = (Pp, Pm) if nm == "free" else (Pm, Pp)
        out.append(_MapData(A=_arb(Aj), W=_arb(W), S=_arb(Xi * Xj), Xi=_arb(Xi),
                            c=_arb(model.c), ell=_arb(ell), Pb=_arb(Pb), Pa=_arb(Pa),
                            mu=_arb(mu),
                            sigma=sigma, sa=sa, sb=sb))
    return out


# ----------------------------------------------------------------------------
# Second-order jets in t: value, d/dt, d^2/dt^2 (ball matrices)
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class _Jet:
    """``(f, f', f'')`` of a matrix function of ``t``, each an arb ball matrix."""

    a: arb_mat
    b: arb_mat
    c: arb_mat

    @staticmethod
    def const(m: arb_mat) -> _Jet:
        z = arb_mat(m.nrows(), m.ncols())
        return _Jet(m, z, z)

    def __add__(self, o: _Jet) -> _Jet:
        return _Jet(self.a + o.a, self.b + o.b, self.c + o.c)

    def __sub__(self, o: _Jet) -> _Jet:
        return _Jet(self.a - o.a, self.b - o.b, self.c - o.c)

    def __neg__(self) -> _Jet:
        return _Jet(-self.a, -self.b, -self.c)

    def __mul__(self, o: _Jet) -> _Jet:
        return _Jet(self.a * o.a, self.a * o.b + self.b * o.a,
                    self.a * o.c + self.b * o.b * arb(2) + self.c * o.a)

    def lmul(self, m: arb_mat) -> _Jet:
        return _Jet(m * self.a, m * self.b, m * self.c)

    def rmul(self, m: arb_mat) -> _Jet:
        return _Jet(self.a * m, self.b * m, self.c * m)

    def scale(self, x: arb) -> _Jet:
        return _Jet(self.a * x, self.b * x, self.c * x)

    def sjet(self, s: tuple[arb, arb, arb]) -> _Jet:
        """Times a scalar jet."""
        s0, s1, s2 = s
        return _Jet(self.a * s0, self.a * s1 + self.b * s0,
                    self.a * s2 + self.b * s1 * arb(2) + self.c * s0)

    def T(self) -> _Jet:
        return _Jet(self.a.transpose(), self.b.transpose(), self.c.transpose())

    def entry(self, i: int, j: int) -> tuple[arb, arb, arb]:
        return self.a[i, j], self.b[i, j], self.c[i, j]


def _sinv(s: tuple[arb, arb, arb]) -> tuple[arb, arb, arb]:
    s0, s1, s2 = s
    q0 = 1 / s0
    return q0, -s1 * q0 * q0, (arb(2) * s1 * s1 - s0 * s2) * q0 * q0 * q0


def _smul(x: tuple[arb, arb, arb], y: tuple[arb, arb, arb]) -> tuple[arb, arb, arb]:
    return x[0] * y[0], x[0] * y[1] + x[1] * y[0], x[0] * y[2] + arb(2) * x[1] * y[1] + x[2] * y[0]


def _phi_jets(A: arb_mat, t: arb, lo: fmpq, hi: fmpq) -> tuple[_Jet, _Jet]:
    """Jets of ``phi_1(A t)``, ``phi_2(A t)`` for every ``t`` in the ball ``t``.

    ``phi_0 .. phi_4`` of ``X = A t`` are the top block row of ``exp`` of the block
    matrix ``[[X, I, 0, 0, 0], [0, 0, I, 0, 0], .., [0, 0, 0, 0, 0]]`` (no division by
    ``t``, so no cancellation near ``t = 0``), and ``phi_p' = phi_p - p phi_(p+1)`` gives
    ``d/dt phi_p(A t) = A (phi_p - p phi_(p+1))`` and
    ``d2/dt2 phi_p(A t) = A^2 (phi_p - 2p phi_(p+1) + p(p+1) phi_(p+2))``.
    """
    n = A.nrows()
    big = arb_mat(5 * n, 5 * n)
    for blk in range(4):
        for i in range(n):
            big[blk * n + i, (blk + 1) * n + i] = arb(1)
    if lo >= 1:
        # Away from 0: exp(t B) with B = [[A, I, ..], ..] has top row t^k phi_k(A t); centred
        # as exp(t_m B) exp(s B), s in [-h, h], so the ball does not wrap through the
        # squarings of a long flight.
        for i in range(n):
            for j in range(n):
                big[i, j] = A[i, j]
        tm = (lo + hi) / 2
        h = (hi - lo) / 2
        ex = (big * arb(tm)).exp()
        if h != 0:
            ex = ex * (big * arb(0, arb(h).upper())).exp()
        tk = arb(1)
        ph = []
        for b in range(5):
            ph.append(arb_mat([[ex[i, b * n + j] / tk for j in range(n)] for i in range(n)]))
            tk = tk * t
    else:
        X = A * t
        for i in range(n):
            for j in range(n):
                big[i, j] = X[i, j]
        ex = big.exp()
        ph = [arb_mat([[ex[i, b * n + j] for j in range(n)] for i in range(n)])
              for b in range(5)]
    A2 = A * A
    out = []
    for p in (1, 2):
        f0 = ph[p]
        f1 = A * (ph[p] - ph[p + 1] * arb(p))
        f2 = A2 * (ph[p] - ph[p + 1] * arb(2 * p) + ph[p + 2] * arb(p * (p + 1)))
        out.append(_Jet(f0, f1, f2))
    return out[0], out[1]


def _osym_j(a: _Jet, b: _Jet) -> _Jet:
    return (a.T() * b + b.T() * a).scale(arb(fmpq(1, 2)))


def _rhat_jet(md: _MapData, t: arb, lo: fmpq, hi: fmpq, tau: Sequence[fmpq],
              n: int) -> tuple[_Jet, arb]:
    P1, P2 = _phi_jets(md.A, t, lo, hi)
    hh = P1.lmul(md.c).rmul(md.W)
    hn = hh.entry(0, n - 1)
    ihn = _sinv(hn)
    e0, e1, e2 = (arb_mat(n, n - 1) for _ in range(3))
    for i in range(n - 1):
        e0[i, i] = arb(1)
        q = _smul(hh.entry(0, i), ihn)
        e0[n - 1, i], e1[n - 1, i], e2[n - 1, i] = -q[0], -q[1], -q[2]
    E = _Jet(e0, e1, e2)
    SE = E.lmul(md.S)
    PW = P1.rmul(md.W)
    UE = PW.lmul(md.Xi) * E
    r1 = -((P2.lmul(md.c * md.A).rmul(md.W)) * E)
    r2 = SE.lmul(md.mu)
    tj = (t, arb(1), arb(0))
    R = _osym_j(r1, r2).scale(arb(2 * md.sigma))
    M = SE.T().rmul(md.Pb) * UE
    R = R + M + M.T()
    R = R + (UE.T().rmul(md.Pb) * UE).sjet(tj)
    a = r1.scale(arb(md.sa))
    b = (r1 + UE.lmul(md.ell)).scale(arb(md.sb))
    c3 = _Jet(arb_mat([[e0[n - 1, i] for i in range(n - 1)]]),
              arb_mat([[e1[n - 1, i] for i in range(n - 1)]]),
              arb_mat([[e2[n - 1, i] for i in range(n - 1)]]))
    R = R + _osym_j(a, b).sjet(tj).scale(arb(tau[0]))
    R = R + _osym_j(a, c3).scale(arb(tau[1]))
    R = R + _osym_j(b, c3).scale(arb(tau[2]))
    return R, hn[0]


def _row_sum_upper(m: arb_mat) -> fmpq:
    best = fmpq(0)
    for i in range(m.nrows()):
        s = arb(0)
        for j in range(m.ncols()):
            s += arb(abs(m[i, j]).upper())
        best = max(best, _exact_upper(s))
    return best


def _exact_upper(x: arb) -> fmpq:
    u = x.upper()
    p, q = u.man_exp()
    return fmpq(int(p)) * (fmpq(2) ** int(q)) if q >= 0 else fmpq(int(p), 2 ** (-int(q)))


def check_cell_taylor(md: _MapData, lo: fmpq, hi: fmpq, tau: Sequence[fmpq], n: int
                      ) -> tuple[bool, bool, float, float]:
    """Second-order test of one cell: ``(landing_ok, decrease_proven, radius, margin)``.

    ``-Rhat(t_m + s) = -(R0 + s R1) - (s^2/2) R2(xi)``: the affine part is concave in ``s``
    in the sense of ``lambda_min``, so it is checked at ``s = +-h``; the remainder is
    bounded by ``(h^2/2)`` times the largest row sum of the ball enclosure of ``Rhat''``
    over the whole cell.
    """
    try:
        tm = (lo + hi) / 2
        h = (hi - lo) / 2
        J0, _ = _rhat_jet(md, arb(tm), tm, tm, tau, n)
        tb = arb(arb(tm), arb(h).upper())
        Jb, hn = _rhat_jet(md, tb, lo, hi, tau, n)
    except ZeroDivisionError:
        return False, False, math.inf, -math.inf
    if hn.contains(0):
        return False, False, math.inf, -math.inf
    rem = _row_sum_upper(Jb.c) * h * h / 2
    worst_ok, worst_rad, worst_marg = True, 0.0, math.inf
    for sgn in (1, -1):
        Rs = J0.a + J0.b * arb(sgn * h)
        ok, rad, marg = _neg_definite_margin(Rs, extra=rem)
        worst_ok = worst_ok and ok
        worst_rad = max(worst_rad, rad)
        worst_marg = min(worst_marg, marg)
    return True, worst_ok, worst_rad, worst_marg



# ----------------------------------------------------------------------------
# Order-m Taylor models (the checker's cell test)
# ----------------------------------------------------------------------------

#: Orders of the cell test a certificate may ask for (``cover.order``).
ORDERS = range(2, 9)


class _TJet:
    """Normalised Taylor coefficients ``c_i = f^(i)(t0) / i!`` (``i = 0..m``) of a matrix
    function of ``t``, in ball arithmetic. When ``t0`` is the ball of a whole cell, each
    ``c_i`` encloses ``f^(i)(xi) / i!`` for every ``xi`` in the cell."""

    __slots__ = ("c",)

    def __init__(self, c: list[arb_mat]) -> None:
        self.c = c

    def __add__(self, o: _TJet) -> _TJet:
        return _TJet([a + b for a, b in zip(self.c, o.c, strict=True)])

    def __neg__(self) -> _TJet:
        return _TJet([-a for a in self.c])

    def __mul__(self, o: _TJet) -> _TJet:
        m = len(self.c)
        return _TJet([sum((self.c[i] * o.c[k - i] for i in range(1, k + 1)),
                          self.c[0] * o.c[k]) for k in range(m)])

    def lmul(self, M: arb_mat) -> _TJet:
        return _TJet([M * a for a in self.c])

    def rmul(self, M: arb_mat) -> _TJet:
        return _TJet([a * M for a in self.c])

    def scale(self, x: arb) -> _TJet:
        return _TJet([a * x for a in self.c])

    def sjet(self, sc: list[arb]) -> _TJet:
        """Times a scalar Taylor series."""
        m = len(self.c)
        return _TJet([sum((self.c[i] * sc[k - i] for i in range(1, k + 1)),
                          self.c[0] * sc[k]) for k in range(m)])

    def T(self) -> _TJet:
        return _TJet([a.transpose() for a in self.c])

    def entry(self, i: int, j: int) -> list[arb]:
        return [a[i, j] for a in self.c]


def _s_mul(x: list[arb], y: list[arb]) -> list[arb]:
    return [sum((x[i] * y[k - i] for i in range(1, k + 1)), x[0] * y[k])
            for k in range(len(x))]


def _s_inv(x: list[arb]) -> list[arb]:
    """``1 / x`` of a scalar Taylor series (``x_0`` must exclude 0)."""
    q = [1 / x[0]]
    for k in range(1, len(x)):
        q.append(-sum((x[j] * q[k - j] for j in range(1, k + 1)), arb(0)) * q[0])
    return q


def _phi_tjets(A: arb_mat, t: arb, lo: fmpq, hi: fmpq, m: int,
               cache: dict[Any, arb_mat] | None = None) -> tuple[_TJet, _TJet]:
    """Order-``m`` Taylor models of ``phi_1(A t)``, ``phi_2(A t)`` about ``t`` (a point or
    the ball of the cell ``[lo, hi]``).

    Near 0 (``lo < 1``): ``phi_0 .. phi_(m+2)`` of ``X = A t`` are the top block row of the
    exponential of ``[[X, I, 0, ..], [0, 0, I, ..], .., [0, .., 0]]`` (no division by ``t``);
    with ``phi_q'(z) = phi_q(z) - q phi_(q+1)(z)`` (power series) the ``i``-th derivative
    of ``phi_p(A t)`` is ``A^i`` times an integer combination of ``phi_p .. phi_(p+i)``.
    Away from 0 (``lo >= 1``): ``psi_q(t) = t^q phi_q(A t)`` (``q <= 2``) are the top block
    row of ``exp(t B)``, ``B = [[A, I, 0], [0, 0, I], [0, 0, 0]]``, centred as
    ``exp(t_m B) exp(s B)`` over the cell; ``psi_q' = psi_(q-1)``, ``psi_0' = A psi_0``,
    and ``phi_p = psi_p t^-p`` (a scalar series, exact coefficients in ``t``).
    ``cache`` keeps ``exp(t_m B)`` for the second call of the same cell.
    """
    n = A.nrows()
    if lo >= 1:
        big = arb_mat(3 * n, 3 * n)
        for i in range(n):
            for j in range(n):
                big[i, j] = A[i, j]
            big[i, n + i] = arb(1)
            big[n + i, 2 * n + i] = arb(1)
        tm = (lo + hi) / 2
        h = (hi - lo) / 2
        key = (id(A), tm)
        if cache is not None and key in cache:
            ex = cache[key]
        else:
            ex = (big * arb(tm)).exp()
            if cache is not None:
                cache[key] = ex
        if h != 0:
            ex = ex * (big * arb(0, arb(h).upper())).exp()
        psi = [arb_mat([[ex[i, b * n + j] for j in range(n)] for i in range(n)])
               for b in range(3)]
        # A^r psi_0 for r = 0 .. m
        apsi = [psi[0]]
        for _ in range(m):
            apsi.append(A * apsi[-1])
        out = []
        for p in (1, 2):
            coef = []
            fact = arb(1)
            for i in range(m + 1):
                if i > 0:
                    fact = fact * arb(i)
                d = psi[p - i] if i <= p else apsi[i - p]
                coef.append(d * (1 / fact))
            # t^-p: coefficients binom(-p, i) t^(-p-i)
            ti = 1 / t
            tp = [ti ** p]
            for i in range(1, m + 1):
                tp.append(tp[-1] * ti * arb(-(p + i - 1)) / arb(i))
            out.append(_TJet(coef).sjet(tp))
        return out[0], out[1]
    nb = m + 3
    big = arb_mat(nb * n, nb * n)
    X = A * t
    for blk in range(nb - 1):
        for i in range(n):
            big[blk * n + i, (blk + 1) * n + i] = arb(1)
    for i in range(n):
        for j in range(n):
            big[i, j] = X[i, j]
    ex = big.exp()
    ph = [arb_mat([[ex[i, b * n + j] for j in range(n)] for i in range(n)]) for b in range(nb)]
    out = []
    for p in (1, 2):
        alpha = {p: 1}
        coef = [ph[p]]
        Ai = arb_mat(_eye(n))
        fact = 1
        for i in range(1, m + 1):
            nxt: dict[int, int] = {}
            for q, a in alpha.items():
                nxt[q] = nxt.get(q, 0) + a
                nxt[q + 1] = nxt.get(q + 1, 0) - q * a
            alpha = {q: a for q, a in nxt.items() if a != 0}
            Ai = Ai * A
            fact *= i
            comb = arb_mat(n, n)
            for q, a in alpha.items():
                comb += ph[q] * arb(a)
            coef.append(Ai * comb * arb(fmpq(1, fact)))
        out.append(_TJet(coef))
    return out[0], out[1]


def _osym_t(a: _TJet, b: _TJet) -> _TJet:
    return (a.T() * b + b.T() * a).scale(arb(fmpq(1, 2)))


def _rhat_tjet(md: _MapData, t: arb, lo: fmpq, hi: fmpq, tau: Sequence[fmpq], n: int,
               m: int, cache: dict[Any, arb_mat] | None = None) -> tuple[_TJet, arb]:
    """Order-``m`` Taylor model of ``Rhat`` (the formula of :func:`_rhat`) about ``t``."""
    P1, P2 = _phi_tjets(md.A, t, lo, hi, m, cache)
    hh = P1.lmul(md.c).rmul(md.W)
    hn = hh.entry(0, n - 1)
    ihn = _s_inv(hn)
    zero = [arb_mat(n, n - 1) for _ in range(m + 1)]
    for i in range(n - 1):
        zero[0][i, i] = arb(1)
        q = _s_mul(hh.entry(0, i), ihn)
        for d in range(m + 1):
            zero[d][n - 1, i] = -q[d]
    E = _TJet(zero)
    SE = E.lmul(md.S)
    UE = P1.rmul(md.W).lmul(md.Xi) * E
    r1 = -((P2.lmul(md.c * md.A).rmul(md.W)) * E)
    r2 = SE.lmul(md.mu)
    tj = [t, arb(1)] + [arb(0)] * (m - 1)
    R = _osym_t(r1, r2).scale(arb(2 * md.sigma))
    M = SE.T().rmul(md.Pb) * UE
    R = R + M + M.T()
    R = R + (UE.T().rmul(md.Pb) * UE).sjet(tj)
    a = r1.scale(arb(md.sa))
    b = (r1 + UE.lmul(md.ell)).scale(arb(md.sb))
    c3 = _TJet([arb_mat([[z[n - 1, i] for i in range(n - 1)]]) for z in zero])
    R = R + _osym_t(a, b).sjet(tj).scale(arb(tau[0]))
    R = R + _osym_t(a, c3).scale(arb(tau[1]))
    R = R + _osym_t(b, c3).scale(arb(tau[2]))
    return R, hn[0]


def _bernstein(c: list[arb_mat], h: fmpq) -> list[arb_mat]:
    """Bernstein coefficients on ``s in [-h, h]`` of ``P(s) = sum_i c_i s^i``.

    ``P(s)`` is a convex combination of them for every ``s`` in ``[-h, h]`` (the Bernstein
    basis of degree ``d`` is non-negative and sums to 1 on ``[0, 1]``, ``s = h (2u - 1)``).
    """
    d = len(c) - 1
    rows = c[0].nrows()
    a = []
    for j in range(d + 1):  # power coefficients in u
        acc = arb_mat(rows, rows)
        for i in range(j, d + 1):
            acc += c[i] * arb(fmpq(math.comb(i, j) * 2 ** j * (-1) ** (i - j)) * h ** i)
        a.append(acc)
    out = []
    for k in range(d + 1):
        acc = arb_mat(rows, rows)
        for j in range(k + 1):
            acc += a[j] * arb(fmpq(math.comb(k, j), math.comb(d, j)))
        out.append(acc)
    return out


def _neg_definite_ball(R: arb_mat, extra: fmpq) -> tuple[bool, float, float]:
    """Prove every symmetric matrix in the ball matrix ``R``, minus any ``E`` with
    ``||E||_2 <= extra``, negative definite: ``(proven, radius, margin_estimate)``.

    The LDL^T pivots of ``S = -sym(R) - extra I`` are computed in ball arithmetic; ball
    arithmetic encloses the exact pivots of every matrix in the ball, so pivots that are
    all positive balls prove each of them positive definite (Sylvester), and
    ``-R - E >= S`` in the Loewner order.
    """
    m = R.nrows()
    half = arb(fmpq(1, 2))
    S = [[-(R[i, j] + R[j, i]) * half for j in range(m)] for i in range(m)]
    ex = arb(extra)
    for i in range(m):
        S[i][i] = S[i][i] - ex
    Sf = np.array([[float(S[i][j].mid()) for j in range(m)] for i in range(m)])
    rad = max(float(S[i][j].rad()) for i in range(m) for j in range(m)) * m + float(ex)
    marg = float(np.linalg.eigvalsh(Sf)[0]) - (rad - float(ex))
    L = [[arb(0)] * m for _ in range(m)]
    d = [arb(0)] * m
    for j in range(m):
        dj = S[j][j] - sum((L[j][k] * L[j][k] * d[k] for k in range(j)), arb(0))
        if not dj > 0:
            return False, rad, marg
        d[j] = dj
        for i in range(j + 1, m):
            L[i][j] = (S[i][j] - sum((L[i][k] * L[j][k] * d[k] for k in range(j)), arb(0))) / dj
    return True, rad, marg


def check_cell_order(md: _MapData, lo: fmpq, hi: fmpq, tau: Sequence[fmpq], n: int,
                     order: int) -> tuple[bool, bool, float, float]:
    """Order-``m`` test of one cell: ``(landing_ok, decrease_proven, radius, margin)``.

    ``Rhat(t_m + s) = sum_(i<m) c_i s^i + c_m(xi) s^m`` (Taylor, Lagrange remainder per
    entry) with ``c_0 .. c_(m-1)`` tight balls at the midpoint and ``c_m`` the ball
    enclosure of ``Rhat^(m) / m!`` over the whole cell. The polynomial part is a convex
    combination of its Bernstein coefficients on ``[-h, h]``, and the remainder is bounded
    in the spectral norm by ``h^m`` times the largest row sum of ``|c_m|``; so ``-Rhat > 0``
    on the cell once every Bernstein coefficient minus that bound is negative definite
    (exact LDL^T of the midpoint minus the radii). ``m = 2`` is
    :func:`check_cell_taylor`.
    """
    try:
        tm = (lo + hi) / 2
        h = (hi - lo) / 2
        cache: dict[Any, arb_mat] = {}
        J0, _ = _rhat_tjet(md, arb(tm), tm, tm, tau, n, order, cache)
        tb = arb(arb(tm), arb(h).upper())
        Jb, hn = _rhat_tjet(md, tb, lo, hi, tau, n, order, cache if lo >= 1 else None)
    except ZeroDivisionError:
        return False, False, math.inf, -math.inf
    if hn.contains(0):
        return False, False, math.inf, -math.inf
    rem = _row_sum_upper(Jb.c[order]) * h ** order
    worst_ok, worst_rad, worst_marg = True, 0.0, math.inf
    for B in _bernstein(J0.c[:order], h):
        ok, rad, marg = _neg_definite_ball(B, rem)
        worst_ok = worst_ok and ok
        worst_rad = max(worst_rad, rad)
        worst_marg = min(worst_marg, marg)
        if not ok:
            break
    return True, worst_ok, worst_rad, worst_marg


def check_cell(md: _MapData, lo: fmpq, hi: fmpq, tau: Sequence[fmpq], n: int
               ) -> tuple[bool, bool, float, float]:
    """Zeroth-order (wrapping) test of one cell, kept as the benchmark's baseline.

    ``(landing_ok, decrease_proven, radius, margin)``; :func:`verify_onoff` uses
    :func:`check_cell_taylor`.
    """
    try:
        P1, P2, t = _cell_phis(md.A, lo, hi)
        R, hn = _rhat(md, P1, P2, t, tau, n)
    except ZeroDivisionError:  # an enclosure too wide to invert: nothing proven
        return False, False, math.inf, -math.inf
    if hn.contains(0):
        return False, False, math.inf, -math.inf
    ok, rad, marg = _neg_definite_margin(R)
    return True, ok, rad, marg


# ----------------------------------------------------------------------------
# Entry point
# ----------------------------------------------------------------------------


def verify_onoff(doc: Mapping[str, Any]) -> OnOffOutcome:
    """Re-check an on/off certificate from its parsed JSON alone.

    Raises
    ------
    VerificationError
        If a field is missing or malformed (the message names it).
    """
    if not isinstance(doc, Mapping):
        raise VerificationError("certificate must be a JSON object")
    if _get(doc, "meta.format") != FORMAT or _get(doc, "meta.version") != FORMAT_VERSION:
        raise VerificationError("certificate field 'meta.format'/'meta.version' is not "
                                f"{FORMAT!r} version {FORMAT_VERSION}")
    if _get(doc, "criterion") != CRITERION:
        raise VerificationError(f"certificate field 'criterion' must be {CRITERION!r}")
    claim = _get(doc, "claim")
    if claim not in ("sector", CLAIM):
        raise VerificationError("certificate field 'claim' must be 'stiffness' (or 'sector', "
                                "which this checker refuses)")
    if claim != CLAIM:
        k = _rat(_get(doc, "sector.upper_exact"), "sector.upper_exact")
        return _fail(k, "the file claims a sector, but the on/off proof covers only the one "
                     "stiffness k = sector.upper_exact ('claim' must be 'stiffness')")
    prec = _get(doc, "cover.precision_bits")
    if isinstance(prec, bool) or not isinstance(prec, int) or not 53 <= prec <= MAX_PREC:
        raise VerificationError(f"certificate field 'cover.precision_bits' must be an integer "
                                f"in [53, {MAX_PREC}]")
    old = ctx.prec
    ctx.prec = prec
    try:
        return _verify(doc)
    finally:
        ctx.prec = old


def _order(doc: Mapping[str, Any]) -> int:
    """``cover.order``: the order of the Taylor models of the cell test."""
    order = _get(doc, "cover.order")
    if isinstance(order, bool) or not isinstance(order, int) or order not in ORDERS:
        raise VerificationError(f"certificate field 'cover.order' must be an integer in "
                                f"[{ORDERS.start}, {ORDERS.stop - 1}]")
    return order


def _fail(k: fmpq, reason: str, **kw: Any) -> OnOffOutcome:
    return OnOffOutcome(passed=False, reason=reason, k=Fraction(int(k.p), int(k.q)), **kw)


def prepare_maps(doc: Mapping[str, Any]) -> tuple[list[_MapData], int]:
    """The two maps' ball data of a document (for the search's cell refinement)."""
    old = ctx.prec
    ctx.prec = int(_get(doc, "cover.precision_bits"))
    try:
        model, reason = _model(doc)
        if reason:
            raise VerificationError(reason)
        n = model.n
        X = _rat_mat(_get(doc, "chart.X"), "chart.X", rows=n, cols=n)
        charts = [_rat_mat(_get(doc, f"chart.{nm}"), f"chart.{nm}", rows=n, cols=n)
                  for nm in ("free", "contact")]
        ell = model.c * model.A_modes[1] * X
        Pp = _rat_mat(_get(doc, "lyapunov.P_plus"), "lyapunov.P_plus", rows=n, cols=n)
        mu = _row(_rat_vec(_get(doc, "lyapunov.mu"), "lyapunov.mu", n))
        Pm = Pp + ell.transpose() * mu + mu.transpose() * ell
        en = _row([fmpq(0)] * (n - 1) + [fmpq(1)])
        return _map_data(model, X, X.inv(), charts, ell, Pp, Pm, mu, en), n
    finally:
        ctx.prec = old


def _verify(doc: Mapping[str, Any]) -> OnOffOutcome:
    model, reason = _model(doc)
    k = model.k
    if reason:
        return _fail(k, reason)
    n = model.n
    X = _rat_mat(_get(doc, "chart.X"), "chart.X", rows=n, cols=n)
    charts = [_rat_mat(_get(doc, f"chart.{nm}"), f"chart.{nm}", rows=n, cols=n)
              for nm in ("free", "contact")]
    target = [fmpq(0)] * (n - 1) + [fmpq(-1)]
    for M, nm in ((X, "X"), (charts[0], "free"), (charts[1], "contact")):
        if [(model.c * M)[0, j] for j in range(n)] != target:
            return _fail(k, f"chart.{nm} does not parametrise the switching surface")
    if X.det() == 0:
        return _fail(k, "chart.X is singular")
    Xi = X.inv()
    Ac = model.A_modes[1]
    ell = model.c * Ac * X
    Pp = _rat_mat(_get(doc, "lyapunov.P_plus"), "lyapunov.P_plus", rows=n, cols=n)
    if not exact.is_symmetric(Pp):
        return _fail(k, "lyapunov.P_plus is not symmetric")
    mu = _row(_rat_vec(_get(doc, "lyapunov.mu"), "lyapunov.mu", n))
    Pm = Pp + ell.transpose() * mu + mu.transpose() * ell
    en = _row(target[:-1] + [fmpq(1)])
    Lm = (ell.transpose() * en + en.transpose() * ell) * fmpq(1, 2)
    sp = _rat(_get(doc, "lyapunov.s_plus"), "lyapunov.s_plus")
    sm = _rat(_get(doc, "lyapunov.s_minus"), "lyapunov.s_minus")
    if sp < 0 or sm < 0:
        return _fail(k, "lyapunov.s_plus/s_minus must be >= 0")
    # V_+ > 0 where the normal velocity is >= 0, V_- > 0 where it is <= 0 (S-procedure).
    if not exact.ldl_positive_definite(Pp - Lm * sp).positive_definite:
        return _fail(k, "V_+ is not proven positive on the entering half of the surface")
    if not exact.ldl_positive_definite(Pm + Lm * sm).positive_definite:
        return _fail(k, "V_- is not proven positive on the leaving half of the surface")
    order = _order(doc)
    cells_total = 0
    max_rad = 0.0
    min_margin = math.inf
    mds = _map_data(model, X, Xi, charts, ell, Pp, Pm, mu, en)
    for j, nm in enumerate(("free", "contact")):
        md = mds[j]
        Aj = model.A_modes[j]
        cover = _get(doc, f"cover.{nm}")
        cells = _get(cover, "cells") if isinstance(cover, Mapping) else None
        if not isinstance(cells, list) or not cells or len(cells) > MAX_CELLS:
            raise VerificationError(f"certificate field 'cover.{nm}.cells' must be a non-empty "
                                    f"list of at most {MAX_CELLS} cells")
        t_max = _rat(_get(cover, "t_max"), f"cover.{nm}.t_max")
        prev = fmpq(0)
        for i, cell in enumerate(cells):
            fld = f"cover.{nm}.cells[{i}]"
            if not isinstance(cell, list) or len(cell) != 3:
                raise VerificationError(f"certificate field {fld!r} must be [t_lo, t_hi, taus]")
            lo, hi = _rat(cell[0], fld + "[0]"), _rat(cell[1], fld + "[1]")
            tau = _rat_vec(cell[2], fld + "[2]", 3)
            if lo != prev or not hi > lo:
                return _fail(k, f"{fld} leaves a gap in the cover of the flight times")
            if any(x < 0 for x in tau):
                return _fail(k, f"{fld}: S-procedure multipliers must be >= 0")
            prev = hi
            hn_ok, ok, rad, marg = check_cell_order(md, lo, hi, tau, n, order)
            if not hn_ok:
                return _fail(k, f"{fld}: the landing condition degenerates (h_n contains 0)")
            max_rad = max(max_rad, rad)
            min_margin = min(min_margin, marg)
            if not ok:
                return _fail(k, f"{fld}: the {nm} impact-map decrease is not proven on "
                             f"[{float(lo):.6g}, {float(hi):.6g}] (margin {marg:.3g}, "
                             f"radius {rad:.3g})", cells=cells_total, max_radius=max_rad,
                             min_margin=min_margin)
            cells_total += 1
        if prev != t_max:
            return _fail(k, f"cover.{nm} does not reach t_max")
        box = _tail_box(md.A, t_max)
        if box is None:
            return _fail(k, f"cover.{nm}.t_max is too small: ||e^(A t_max)||_F >= 1")
        tau_t = _rat_vec(_get(cover, "tail_tau"), f"cover.{nm}.tail_tau", 3)
        if any(x < 0 for x in tau_t):
            return _fail(k, f"cover.{nm}.tail_tau must be >= 0")
        try:
            R, hn = _r_tail(md, box, _arb(Aj.inv()), tau_t, n)
        except ZeroDivisionError:
            return _fail(k, f"cover.{nm}: the tail enclosure is too wide to evaluate",
                         cells=cells_total, max_radius=max_rad, min_margin=min_margin)
        if hn.contains(0):
            return _fail(k, f"cover.{nm}: the landing condition degenerates beyond t_max",
                         cells=cells_total, max_radius=max_rad, min_margin=min_margin)
        ok, rad, marg = _neg_definite_margin(R)
        if not ok:
            return _fail(k, f"cover.{nm}: the decrease for flights longer than t_max is not "
                         f"proven (margin {marg:.3g}, radius {rad:.3g})", cells=cells_total,
                         max_radius=max_rad, min_margin=min_margin)
    return OnOffOutcome(passed=True, reason="", k=Fraction(int(k.p), int(k.q)),
                        cells=cells_total, max_radius=max_rad, min_margin=min_margin)


# ----------------------------------------------------------------------------
# Registry adapter (lurecert.kernel.registry: the "on-off" kind)
# ----------------------------------------------------------------------------


def verify_document(doc: Mapping[str, Any]) -> Any:
    """:func:`verify_onoff` as the registry's ``VerifyOutcome`` (``k``: the stiffness up to
    which the in-contact equilibrium is proven globally asymptotically stable)."""
    from lurecert.kernel.schema import VerifyOutcome

    out = verify_onoff(doc)
    unit = ""
    if isinstance(doc.get("sector"), Mapping):
        unit = str(doc["sector"].get("unit", ""))
    return VerifyOutcome(out.passed, CRITERION, out.k, unit, out.reason, claim=CLAIM)


def describe(outcome: Any) -> str:
    """The PASS line of a verified on/off certificate: one stiffness, not a sector."""
    from lurecert.kernel.formatting import format_k

    unit = f" {outcome.unit}" if outcome.unit else ""
    return (f"on-off: globally asymptotically stable at the one stiffness k = "
            f"{format_k(outcome.k)}{unit} ({ASSUMPTION}; one stiffness, not a sector: "
            "the stiffnesses below it are not covered)")
