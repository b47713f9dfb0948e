"""A seeded corpus of random SISO Lur'e loops and independent frequency-domain references.

Used by ``tests/test_corpus.py`` (a small slice) and ``benchmarks/bench_soundness.py``
(the full corpus); the slow-pole references at the end (Fetzer & Scherer 2017, Ex. 5.7)
by ``tests/test_numerics.py`` and ``benchmarks/bench_slow_poles.py``. Nothing here
imports lurecert's frequency or criteria code: each system is drawn as poles, zeros and a
gain; its references are computed from the rational function
``G(s) = D + K prod(s - z) / prod(s - p)`` evaluated directly (dense log grid plus local
refinement), and its Hurwitz limit from the real roots of the crossing polynomial
``Im[N(jw) conj(Den(jw))]`` with a root-locus check by ``numpy.roots`` of ``Den + k N``.

Each system comes in two realisations with the same transfer function: a modal one
(real 2x2 blocks) and a twin ``x = T z`` with a dense ``T`` of condition number up to
1e6 (random orthogonal factors around log-spaced singular values). Twins whose
transfer function differs from the zpk form by more than 1e-8 (relative, on the
reference grid) are replaced by a better-conditioned draw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

KINDS = ("generic", "lightly-damped", "nmp", "feedthrough", "nearly-pr")
TF_RTOL = 1e-8


@dataclass(frozen=True)
class CorpusSystem:
    """One random loop: its zpk data and two state-space realisations."""

    index: int
    kind: str
    poles: np.ndarray  # complex, conjugates included
    zeros: np.ndarray
    gain: float
    d: float
    A: np.ndarray  # modal realisation
    B: np.ndarray
    C: np.ndarray
    At: np.ndarray  # transformed twin
    Bt: np.ndarray
    Ct: np.ndarray
    cond_T: float

    @property
    def d_inf(self) -> float:
        """``G(inf)``, the realisations' feedthrough."""
        return self.d + (self.gain if self.zeros.size == self.poles.size else 0.0)

    @property
    def order(self) -> int:
        return int(self.poles.size)

    def tf(self, s: np.ndarray) -> np.ndarray:
        """``G(s)`` from the zpk data (no state space)."""
        s = np.asarray(s, dtype=complex)
        num = np.ones_like(s) * self.gain
        for z in self.zeros:
            num = num * (s - z)
        den = np.ones_like(s)
        for p in self.poles:
            den = den * (s - p)
        return num / den + self.d


def _ss_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, d: float,
                 w: np.ndarray) -> np.ndarray:
    n = A.shape[0]
    out = np.empty(w.size, dtype=complex)
    for i, wi in enumerate(w):
        out[i] = (C @ np.linalg.solve(1j * wi * np.eye(n) - A, B))[0, 0]
    return out + d


def _modal(poles: np.ndarray, zeros: np.ndarray, gain: float) -> tuple[np.ndarray, ...]:
    """Real block-diagonal realisation from residues ``K prod(p - z) / prod'(p - p')``."""
    blocks_a, bs, cs = [], [], []
    done: set[int] = set()
    for i, p in enumerate(poles):
        if i in done:
            continue
        others = np.delete(poles, i)
        r = gain * np.prod(p - zeros) / np.prod(p - others)
        if abs(p.imag) == 0.0:
            blocks_a.append(np.array([[p.real]]))
            bs.append([1.0])
            cs.append([r.real])
            done.add(i)
        else:
            j = next(j for j in range(poles.size) if j != i and j not in done
                     and poles[j] == np.conj(p))
            done.update((i, j))
            s, w = p.real, abs(p.imag)
            rr = r if p.imag > 0 else np.conj(r)  # residue at s + jw
            blocks_a.append(np.array([[s, w], [-w, s]]))
            bs.append([1.0, 0.0])
            # 2 Re[rr / (s' - p)] = (2a (s' - s) - 2b w) / ((s' - s)^2 + w^2), rr = a + jb
            cs.append([2 * rr.real, 2 * rr.imag])
    n = sum(b.shape[0] for b in blocks_a)
    A = np.zeros((n, n))
    k = 0
    for b in blocks_a:
        m = b.shape[0]
        A[k:k + m, k:k + m] = b
        k += m
    B = np.concatenate(bs).reshape(n, 1)
    C = np.concatenate(cs).reshape(1, n)
    return A, B, C


def _orthogonal(rng: np.random.Generator, n: int) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((n, n)))
    return q * np.sign(np.diag(r))


def _draw_poles(rng: np.random.Generator, n: int, zeta_min: float) -> np.ndarray:
    poles: list[complex] = []
    while len(poles) < n:
        wn = 10 ** rng.uniform(-1, 2)
        if n - len(poles) >= 2 and rng.random() < 0.6:
            zeta = 10 ** rng.uniform(math.log10(zeta_min), 0) * 0.95
            s, w = -zeta * wn, wn * math.sqrt(1 - zeta**2)
            poles += [complex(s, w), complex(s, -w)]
        else:
            poles.append(complex(-wn, 0.0))
    return np.array(poles)


def _draw_zeros(rng: np.random.Generator, m: int, nmp: bool) -> np.ndarray:
    zeros: list[complex] = []
    while len(zeros) < m:
        wn = 10 ** rng.uniform(-1, 2)
        sign = 1.0 if nmp and not zeros else rng.choice([-1.0, -1.0, -1.0, 1.0 if nmp else -1.0])
        if m - len(zeros) >= 2 and rng.random() < 0.4:
            zeta = 10 ** rng.uniform(-2, 0) * 0.95
            s, w = sign * zeta * wn, wn * math.sqrt(1 - zeta**2)
            zeros += [complex(s, w), complex(s, -w)]
        else:
            zeros.append(complex(sign * wn, 0.0))
    return np.array(zeros)


def _nearly_pr(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Interlacing real poles and zeros (positive real) plus a small resonant perturbation."""
    n_real = n if n < 3 else n - 2
    pts = np.sort(10 ** rng.uniform(-1, 2, size=2 * n_real))
    poles = [complex(-pts[2 * i], 0) for i in range(n_real)]
    zeros = [complex(-pts[2 * i + 1], 0) for i in range(n_real - 1)]
    if n >= 3:  # a lightly damped pair with a nearby zero pair: phase dips a little
        wn = 10 ** rng.uniform(-1, 2)
        z = 10 ** rng.uniform(-3, -1)
        poles += [complex(-z * wn, wn * math.sqrt(1 - z**2)), complex(-z * wn, -wn * math.sqrt(1 - z**2))]
        wz = wn * (1 + rng.choice([-1, 1]) * 10 ** rng.uniform(-3, -1))
        zz = z * 10 ** rng.uniform(0, 1)
        zeros += [complex(-zz * wz, wz * math.sqrt(1 - zz**2)), complex(-zz * wz, -wz * math.sqrt(1 - zz**2))]
    return np.array(poles), np.array(zeros), 1.0


def reference_grid(sys_: CorpusSystem, points: int = 4000) -> np.ndarray:
    """Log grid two decades around the poles and zeros, plus clusters at resonances."""
    mags = np.abs(np.concatenate([sys_.poles, sys_.zeros]))
    mags = mags[mags > 0]
    lo, hi = float(mags.min()) / 1e3, float(mags.max()) * 1e3
    parts = [np.geomspace(lo, hi, points)]
    for p in np.concatenate([sys_.poles, sys_.zeros]):
        if p.imag > 0:
            width = max(abs(p.real), 1e-12)
            parts.append(p.imag + width * np.linspace(-20, 20, 201))
    w = np.concatenate(parts)
    return np.unique(w[w > 0])


def _draw(rng: np.random.Generator, kind: str,
          n: int) -> tuple[np.ndarray, np.ndarray, float, float]:
    d = 0.0
    if kind == "nearly-pr":
        poles, zeros, gain = _nearly_pr(rng, n)
    else:
        zeta_min = 1e-3 if kind == "lightly-damped" else 0.05
        poles = _draw_poles(rng, n, zeta_min)
        m = int(rng.integers(0, n)) if kind != "feedthrough" else int(rng.integers(0, n + 1))
        zeros = _draw_zeros(rng, m, nmp=(kind == "nmp"))
        gain = float(np.prod(np.abs(poles)) / max(np.prod(np.abs(zeros)), 1e-300))
        gain *= 10 ** rng.uniform(-1, 1) * rng.choice([-1.0, 1.0])
        if kind == "nmp":
            gain = abs(gain)
        if kind == "feedthrough":
            d = float(rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(-2, 0) * abs(gain)
                      * max(np.prod(np.abs(zeros)), 1e-300) / np.prod(np.abs(poles)))
    return np.asarray(poles, dtype=complex), np.asarray(zeros, dtype=complex), gain, d


def tf_mismatch(g: np.ndarray, g_ref: np.ndarray) -> float:
    """Largest ``|g - g_ref| / max(|g_ref|, 1e-4 max |g_ref|)``: relative wherever ``|G|``
    is within 80 dB of its peak (far roll-offs of high relative degree are lost to rounding
    in any realisation, so there the error is taken relative to ``1e-4`` of the peak)."""
    floor = 1e-4 * float(np.max(np.abs(g_ref)))
    return float(np.max(np.abs(g - g_ref) / np.maximum(np.abs(g_ref), floor)))


def make_system(index: int, seed: int = 20261215) -> CorpusSystem:
    """The ``index``-th system of the corpus (independent streams per index)."""
    rng = np.random.default_rng([seed, index])
    kind = KINDS[index % len(KINDS)]
    n = 1 + (index // len(KINDS)) % 8
    for _ in range(50):  # redraw the rare near-repeated poles whose residues lose digits
        poles, zeros, gain, d = _draw(rng, kind, n)
        A, B, C = _modal(poles, zeros, gain)
        base = CorpusSystem(index=index, kind=kind, poles=poles, zeros=zeros, gain=gain, d=d,
                            A=A, B=B, C=C, At=A, Bt=B, Ct=C, cond_T=1.0)
        w = reference_grid(base, 400)
        g_ref = base.tf(1j * w)
        g_modal = _ss_response(A, B, C, base.d_inf, w)
        if tf_mismatch(g_modal, g_ref) <= TF_RTOL:
            break
    else:
        raise RuntimeError(f"corpus system {index}: no modal realisation matches its zpk form")
    # T = (units: a diagonal spread) x (mixing: orthogonal, log-spaced singular values,
    # orthogonal), with cond(T) drawn up to 1e6; a twin that misses the transfer function
    # by more than TF_RTOL is redrawn with a smaller condition number.
    log_cond = rng.uniform(3, 6)
    for _ in range(40):
        log_mix = min(log_cond, rng.uniform(1, 4))
        spread = rng.uniform(-0.5, 0.5, size=n) * (log_cond - log_mix)
        if n > 1:  # the full spread: one state in mm, another in um, say
            spread[:2] = [-0.5 * (log_cond - log_mix), 0.5 * (log_cond - log_mix)]
        units = 10.0**spread
        mix = (_orthogonal(rng, n) * np.geomspace(1.0, 10.0**-log_mix, n)) @ _orthogonal(rng, n)
        T = units[:, None] * mix
        if n == 1:
            T = np.array([[10 ** rng.uniform(-3, 3)]])
        cond = float(np.linalg.cond(T))
        if cond > 1e6 * (1 + 1e-9):
            log_cond -= 0.25
            continue
        Ti = np.linalg.inv(T)
        At, Bt, Ct = Ti @ A @ T, Ti @ B, C @ T
        g_t = _ss_response(At, Bt, Ct, base.d_inf, w)
        if tf_mismatch(g_t, g_ref) <= TF_RTOL:
            return CorpusSystem(index=index, kind=kind, poles=poles, zeros=zeros, gain=gain,
                                d=d, A=A, B=B, C=C, At=At, Bt=Bt, Ct=Ct, cond_T=cond)
        log_cond -= 0.25
    raise RuntimeError(f"corpus system {index}: no transformed twin matches to {TF_RTOL}")


def corpus(size: int, seed: int = 20261215) -> list[CorpusSystem]:
    return [make_system(i, seed) for i in range(size)]


# ----------------------------------------------------------------------------
# Independent references
# ----------------------------------------------------------------------------


def _refined_min(f, w: np.ndarray, top: int = 6) -> float:  # type: ignore[no-untyped-def]
    """``min f`` over ``w > 0``: the grid, then bounded searches around its best points."""
    v = f(w)
    best = float(np.min(v))
    for i in np.argsort(v)[:top]:
        a = w[max(i - 1, 0)]
        b = w[min(i + 1, w.size - 1)]
        if b <= a:
            continue
        r = minimize_scalar(lambda x: float(f(np.array([x]))[0]), bounds=(a, b),
                            method="bounded", options={"xatol": 1e-14 * b})
        best = min(best, float(r.fun))
    return best


def reference_circle(sys_: CorpusSystem) -> float:
    """``-1 / min Re G(jw)`` over ``w`` in ``[0, inf]`` (``inf`` when the minimum is >= 0)."""
    w = reference_grid(sys_)
    m = _refined_min(lambda x: sys_.tf(1j * x).real, w)
    m = min(m, float(sys_.tf(np.array([0.0]))[0].real), sys_.d_inf)
    return math.inf if m >= 0 else -1.0 / m


def reference_popov(sys_: CorpusSystem) -> float:
    """``1 / min_{q >= 0} max_w -Re[(1 + jwq) G(jw)]`` (circle when ``D != 0``)."""
    if sys_.d_inf != 0.0:
        return reference_circle(sys_)
    w = reference_grid(sys_, 2000)
    g0 = float(sys_.tf(np.array([0.0]))[0].real)
    # the value at w = inf of Re[(1 + jwq) G(jw)] is q lim w Im G... = -q CB.
    cb = sys_.gain if sys_.poles.size - sys_.zeros.size == 1 else 0.0

    def g(q: float) -> float:
        f = lambda x: ((1 + 1j * x * q) * sys_.tf(1j * x)).real  # noqa: E731
        m = _refined_min(f, w, top=4)
        m = min(m, g0, q * cb)
        return -m

    scale = 1.0 / float(np.min(np.abs(sys_.poles)))
    qs = np.concatenate([[0.0], scale * np.geomspace(1e-6, 1e6, 61)])
    vals = np.array([g(q) for q in qs])
    if np.min(vals) < 0:
        return math.inf
    i = int(np.argmin(vals))
    if i == 0:
        lo, hi = 0.0, qs[1]
    else:
        lo, hi = qs[i - 1], qs[min(i + 1, qs.size - 1)]
    r = minimize_scalar(g, bounds=(lo, hi), method="bounded",
                        options={"xatol": 1e-12 * max(hi, 1e-300), "maxiter": 400})
    best = min(float(vals[i]), float(r.fun))
    if best < 0:
        return math.inf
    return math.inf if best == 0 else 1.0 / best


def _poly(roots: np.ndarray, gain: float = 1.0) -> np.ndarray:
    return np.real_if_close(gain * np.poly(roots) if roots.size else np.array([gain]))


def reference_hurwitz(sys_: CorpusSystem) -> float:
    """Smallest ``k > 0`` where ``Den + k (N + d Den)`` has an imaginary-axis root.

    From the real roots ``w >= 0`` of ``Im[Ntot(jw) conj(Den(jw))]`` with
    ``Re G(jw) < 0``, checked against ``numpy.roots`` just below and above.
    """
    den = np.real(_poly(sys_.poles))
    num = np.real(_poly(sys_.zeros, sys_.gain))
    num = np.polyadd(num, sys_.d * den)
    cands = []

    def at(poly: np.ndarray, w: float) -> complex:
        return complex(np.polyval(poly, 1j * w))

    # Im[N(jw) conj(Den(jw))] as a polynomial in w: use jw substitution coefficients.
    def jw_poly(p: np.ndarray) -> np.ndarray:
        deg = p.size - 1
        return np.array([c * (1j) ** (deg - i) for i, c in enumerate(p)])

    nj, dj = jw_poly(num), jw_poly(den)
    prod = np.polymul(nj, np.conj(dj))
    imag = np.imag(prod)
    imag = np.trim_zeros(imag, "f")
    roots = np.roots(imag) if imag.size > 1 else np.array([])
    ws = [0.0] + [float(r.real) for r in roots
                  if abs(r.imag) <= 1e-6 * max(1.0, abs(r)) and r.real > 0]
    for w in ws:
        g = at(num, w) / at(den, w)
        if g.real < 0 and abs(g.imag) <= 1e-6 * abs(g):
            cands.append(-1.0 / g.real)
    if sys_.d_inf < 0:
        cands.append(-1.0 / sys_.d_inf)
    if not cands:
        return math.inf
    k = min(cands)

    def stable(kk: float) -> bool:
        return bool(np.max(np.roots(np.polyadd(den, kk * num)).real) < 0)

    if not stable(k * (1 - 1e-6)):
        raise RuntimeError(f"corpus system {sys_.index}: Hurwitz reference does not check out")
    return k


# ----------------------------------------------------------------------------
# Slow poles: Fetzer & Scherer (IJRNC 2017), Ex. 5.7, from its polynomials
# ----------------------------------------------------------------------------


def fs57(a: float) -> tuple[np.ndarray, np.ndarray]:
    """``40 / ((s + a)(s + 1)(s^2 + 0.8 s + 16))`` as (num, den); fastest pole |s| = 4."""
    return np.array([40.0]), np.polymul(np.polymul([1.0, a], [1.0, 1.0]), [1.0, 0.8, 16.0])


def _tf(num: np.ndarray, den: np.ndarray, w: np.ndarray) -> np.ndarray:
    s = 1j * w
    return np.polyval(num, s) / np.polyval(den, s)


def _max_refined(f, w: np.ndarray) -> float:
    """``max f`` over a dense grid, refined around the best grid point (bounded search)."""
    v = f(w)
    i = int(np.argmax(v))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    r = minimize_scalar(lambda x: -float(f(np.array([x]))[0]), bounds=(lo, hi),
                        method="bounded", options={"xatol": 1e-14 * hi})
    return max(float(v[i]), -float(r.fun))


GRID = np.concatenate([[0.0], np.geomspace(1e-9, 1e4, 60001)])


def circle_optimum(num: np.ndarray, den: np.ndarray) -> float:
    """``-1 / min_w Re G(jw)`` (grid + refinement, straight from the polynomials)."""
    return 1.0 / _max_refined(lambda w: -_tf(num, den, w).real, GRID)


def popov_optimum(num: np.ndarray, den: np.ndarray) -> float:
    """``1 / min_q max_w [-Re G + q w Im G]``: convex in ``q``, minimised by a bounded
    scalar search around its grid minimum."""
    G = _tf(num, den, GRID)

    def g(q: float) -> float:
        return _max_refined(lambda w: -(_tf(num, den, w) * (1 + 1j * w * q)).real, GRID)

    qs = np.linspace(0.0, 4.0, 81)
    vals = [float(np.max(-(G * (1 + 1j * GRID * q)).real)) for q in qs]
    j = int(np.argmin(vals))
    r = minimize_scalar(g, bounds=(qs[max(j - 1, 0)], qs[min(j + 1, qs.size - 1)]),
                        method="bounded", options={"xatol": 1e-10})
    return 1.0 / min(float(r.fun), g(qs[j]))
