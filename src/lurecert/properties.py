"""Property-based campaigns: certificates against simulations, driven by hypothesis.

Each example draws a stiffness ``k``, a screen location ``xc``, an initial plant
state ``x0``, an initial observer error ``x0 - xhat0`` (up to a tenth of the
state range) and a plant perturbation within the
case's ``[uncertainty]`` table. For each draw the perturbed loop (true plant
perturbed, controller and observer nominal) is re-certified with the Popov
criterion. If ``k`` lies in the certified sector, two properties must hold:

1. the simulation converges to the predicted equilibrium
   (:attr:`lurecert.simulate.SimulationResult.converged`);
2. the certificate's Lur'e-Postnikov function, in the certificate's (original)
   coordinates relative to the equilibrium,

   ``V = e'Pe + 2 q Integral_0^sigma phi_s(s) ds``, ``e = z - z_eq``,
   ``sigma = Cc x - y_eq``, ``phi_s(s) = F(y_eq + s) - F_eq``,

   is non-increasing along the exact trajectory: ``V(t_{i+1}) <= V(t_i) +
   V_TOLERANCE * V(0)``. (``phi_s`` is in ``[0, k]`` because the screen law is
   monotone with slope in ``[0, k]``, so the certificate applies to the
   shifted loop.)

A draw that is not certified is recorded, not a failure. hypothesis runs at
run time (``@given`` on an inner function with an explicit ``settings``
object, ``@seed`` for reproducibility, no example database) and shrinks a
violation to a minimal counterexample that :func:`replay` re-simulates.
"""

from __future__ import annotations

import math
import tempfile
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import hypothesis.configuration as hyp_conf
import numpy as np
from hypothesis import HealthCheck, Phase, Verbosity, given, settings
from hypothesis import seed as hseed
from hypothesis import strategies as st

from lurecert.case import ImpedanceCase
from lurecert.criteria.popov import certify_criterion
from lurecert.defaults import DEFAULT_EXAMPLES
from lurecert.design import design_controller
from lurecert.errors import CaseError
from lurecert.lure import assemble, hurwitz_limit
from lurecert.simulate import (
    DEFAULT_T_END,
    TAIL_TOLERANCE,
    ContactLoop,
    SimulationResult,
    contact_loop,
    simulate,
)
from lurecert.uncertainty import parameter_ranges, perturbed_plant

#: Allowed increase of V per output step, relative to V(0) (rounding of the exact integrator).
V_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Draw:
    """One example: everything :func:`replay` needs to re-simulate it."""

    stiffness: float
    location: float
    x0: tuple[float, ...]
    perturbation: tuple[tuple[str, float], ...] = ()
    xhat0: tuple[float, ...] | None = None

    def to_json(self) -> dict[str, Any]:
        return {"stiffness": self.stiffness, "location": self.location, "x0": list(self.x0),
                "xhat0": list(self.x0 if self.xhat0 is None else self.xhat0),
                "perturbation": dict(self.perturbation)}


@dataclass(frozen=True)
class Outcome:
    """What one draw gave.

    Attributes
    ----------
    certified : bool
        Whether ``k`` lies in the Popov sector certified for the perturbed loop.
    k_max : float or None
        That sector's bound.
    converged : bool or None
        ``None`` when not simulated (not certified).
    v_increase : float or None
        Largest step increase of ``V`` relative to ``V(0)``.
    violation : str
        Empty when no property was violated.
    """

    draw: Draw
    certified: bool
    k_max: float | None
    converged: bool | None = None
    v_increase: float | None = None
    violation: str = ""
    t_end: float | None = None


@dataclass(frozen=True)
class CampaignResult:
    """Summary of a campaign.

    Attributes
    ----------
    examples : int
        Examples drawn before the first violation (all of them without one).
    certified : int
        How many of those were certified.
    violations : tuple of Outcome
        Every violating call, including hypothesis' shrinking steps.
    counterexample : Outcome or None
        The shrunk, minimal violating draw.
    """

    case_name: str
    examples: int
    certified: int
    violations: tuple[Outcome, ...]
    counterexample: Outcome | None
    seed: int
    stiffness_range: tuple[float, float]
    location_range: tuple[float, float]
    t_end: float
    seconds: float
    certifications: int
    nominal_k_max: float
    outcomes: tuple[Outcome, ...] = field(default=(), repr=False)

    @property
    def fraction_certified(self) -> float:
        return self.certified / self.examples if self.examples else 0.0

    @property
    def passed(self) -> bool:
        return self.counterexample is None

    def to_json(self) -> dict[str, Any]:
        cx = self.counterexample
        return {
            "case": self.case_name,
            "examples": self.examples,
            "certified": self.certified,
            "fraction_certified": self.fraction_certified,
            "violations": len(self.violations),
            "counterexample": None if cx is None else {**cx.draw.to_json(),
                                                       "violation": cx.violation,
                                                       "k_max": cx.k_max, "t_end": cx.t_end},
            "seed": self.seed,
            "stiffness_range": list(self.stiffness_range),
            "location_range": list(self.location_range),
            "t_end": self.t_end,
            "nominal_k_max": self.nominal_k_max,
            "certifications": self.certifications,
            "seconds": self.seconds,
            "examples_per_second": self.examples / self.seconds if self.seconds > 0 else None,
            "passed": self.passed,
        }


def lyapunov_values(loop: ContactLoop, sim: SimulationResult, P: np.ndarray, q: float,
                    ) -> np.ndarray:
    """``V(t) = e'Pe + 2 q Integral_0^sigma phi_s`` along a simulated trajectory.

    Parameters
    ----------
    loop : ContactLoop
        The loop that was simulated (gives ``k``, ``xc`` and the equilibrium).
    sim : SimulationResult
    P : ndarray, shape (2n, 2n)
        The certificate's ``P`` in the loop's original coordinates.
    q : float
        The Popov multiplier.
    """
    eq = loop.equilibrium
    e = sim.z - np.asarray(eq.z)
    quad = np.einsum("ij,jk,ik->i", e, P, e)
    k, xc = loop.stiffness, loop.location
    # Integral_{u_eq}^{u} k (max(0, v) - max(0, u_eq)) dv with u = y - xc, in closed forms
    # free of cancellation (the naive difference of primitives loses V entirely when
    # e'Pe is small against k (y - xc)^2).
    u = np.asarray(sim.y) - xc
    u_eq = eq.position - xc
    sigma = np.asarray(sim.y) - eq.position  # not u - u_eq: that rounds away a small sigma
    if u_eq > 0:
        integral = np.where(u >= 0, 0.5 * k * sigma**2, k * u_eq * (0.5 * u_eq - u))
    else:
        integral = 0.5 * k * np.maximum(0.0, u) ** 2
    return np.asarray(quad + 2.0 * q * integral)


def _decay_horizon(lure_A: np.ndarray, lure_B: np.ndarray, lure_C: np.ndarray, k: float) -> float:
    """A horizon of 14 time constants of the slower linear mode (free or in contact)."""
    rates = []
    for M in (lure_A, lure_A - k * lure_B @ lure_C):
        rates.append(-float(np.max(np.linalg.eigvals(M).real)))
    sigma = min(rates)
    return 14.0 / sigma if sigma > 0 else math.inf


def replay(case: ImpedanceCase, draw: Draw, *, t_end: float | None = None) -> SimulationResult:
    """Re-simulate a draw (e.g. a campaign's counterexample)."""
    plant = perturbed_plant(case, dict(draw.perturbation)) if draw.perturbation else None
    return simulate(case, stiffness=draw.stiffness, location=draw.location, x0=list(draw.x0),
                    xhat0=None if draw.xhat0 is None else list(draw.xhat0),
                    plant=plant, t_end=t_end)


def run_campaign(
    case: ImpedanceCase,
    *,
    examples: int = DEFAULT_EXAMPLES,
    seed: int = 0,
    stiffness_range: Sequence[float] | None = None,
    location_range: Sequence[float] | None = None,
    x0_radius: float | None = None,
    t_end: float | None = None,
    tail_tolerance: float = TAIL_TOLERANCE,
    progress: Callable[[int, int], None] | None = None,
) -> CampaignResult:
    """Run a hypothesis campaign of certificate-vs-simulation properties.

    Parameters
    ----------
    case : ImpedanceCase
    examples : int
        Examples to draw (hypothesis ``max_examples``).
    seed : int
        hypothesis seed; equal seeds give equal campaigns.
    stiffness_range : (lo, hi), optional
        Default ``[0, k_max]`` of the nominal Popov certificate.
    location_range : (lo, hi), optional
        Default ``xc +- max(|xc|, 0.01)``.
    x0_radius : float, optional
        Each plant state is drawn in ``x0_case +- x0_radius``; default
        ``max(|x0_case|_inf, 2 |xc|, 0.01)``. The observer starts at
        ``x0 + e`` with each entry of ``e`` in ``+- x0_radius / 10``.
    t_end : float, optional
        Horizon; at least the case's ``t_end`` (or the default) and 14 time
        constants of the slower linear mode of each draw.
    tail_tolerance : float
        Convergence tolerance passed to :func:`lurecert.simulate.simulate`.
    progress : callable, optional
        Called as ``progress(done, total)`` after each example.

    Returns
    -------
    CampaignResult
    """
    if not isinstance(case, ImpedanceCase):
        raise CaseError("lure", "campaigns need an impedance-control case (a [contact] table)")
    if not (isinstance(examples, int) and examples >= 1):
        raise ValueError(f"examples={examples!r} must be a positive integer")
    t0 = time.perf_counter()
    asm = assemble(case)
    design = design_controller(case)
    nominal = certify_criterion(asm.lure, "popov", hurwitz=asm.hurwitz)
    if nominal.certificate is None:
        raise CaseError("controller", f"the nominal loop has no Popov certificate "
                        f"({nominal.reason}); nothing to check")
    k_nom = math.inf
    if nominal.certificate.k is not None:
        # the largest float not above the exact certified k: float(k) may round up past it,
        # and hypothesis likes to draw the end points
        k_nom = float(nominal.certificate.k)
        if Fraction(k_nom) > nominal.certificate.k:
            k_nom = math.nextafter(k_nom, 0.0)
    if stiffness_range is None:
        if not math.isfinite(k_nom):
            raise CaseError("stiffness", "the certified sector is unbounded: give a stiffness "
                            "range")
        k_lo, k_hi = 0.0, k_nom
    else:
        k_lo, k_hi = (float(v) for v in stiffness_range)
    if not (0.0 <= k_lo <= k_hi and math.isfinite(k_hi)):
        raise ValueError(f"stiffness_range=({k_lo!r}, {k_hi!r}) must satisfy 0 <= lo <= hi < inf")
    xc0 = case.contact.location
    if location_range is None:
        w = max(abs(xc0), 0.01)
        x_lo, x_hi = xc0 - w, xc0 + w
    else:
        x_lo, x_hi = (float(v) for v in location_range)
    if not (x_lo <= x_hi and math.isfinite(x_lo) and math.isfinite(x_hi)):
        raise ValueError(f"location_range=({x_lo!r}, {x_hi!r}) must be finite with lo <= hi")
    n = case.plant.n_states
    x0c = np.zeros(n) if case.simulation.x0 is None else np.asarray(case.simulation.x0)
    rad = x0_radius if x0_radius is not None else max(float(np.max(np.abs(x0c))), 2 * abs(xc0),
                                                      0.01)
    ranges = parameter_ranges(case.uncertainty)
    T_base = case.simulation.t_end or DEFAULT_T_END
    if t_end is not None:
        T_base = float(t_end)

    certs: dict[tuple[tuple[str, float], ...], Any] = {}
    outcomes: list[Outcome] = []
    violations: list[Outcome] = []
    state = {"examples": 0, "certified": 0, "failed": False, "T": T_base}

    def certify_for(pert: tuple[tuple[str, float], ...]) -> tuple[Any, ContactLoop | None]:
        if pert not in certs:
            plant = perturbed_plant(case, dict(pert)) if pert else case.plant
            loop = contact_loop(case, stiffness=0.0, location=xc0, plant=plant, design=design)
            stable = bool(np.max(np.linalg.eigvals(np.asarray(loop.lure.A)).real) < 0)
            res = None
            if stable:
                with warnings.catch_warnings():
                    # cvxpy warns on inaccurate solutions; those give no certificate anyway.
                    warnings.simplefilter("ignore", UserWarning)
                    res = certify_criterion(loop.lure, "popov", hurwitz=hurwitz_limit(loop.lure))
            certs[pert] = (res, plant)
        return certs[pert]

    def evaluate(draw: Draw) -> Outcome:
        res, plant = certify_for(draw.perturbation)
        if res is None or res.certificate is None:
            return Outcome(draw=draw, certified=False, k_max=None)
        cert = res.certificate
        kmax = None if cert.k is None else float(cert.k)
        if cert.k is not None and Fraction(draw.stiffness) > cert.k:
            return Outcome(draw=draw, certified=False, k_max=kmax)
        loop = contact_loop(case, stiffness=draw.stiffness, location=draw.location, plant=plant,
                            design=design)
        A, B, C = (np.asarray(m) for m in (loop.lure.A, loop.lure.B, loop.lure.C))
        T = max(T_base, _decay_horizon(A, B, C, draw.stiffness))
        state["T"] = max(state["T"], T)
        sim = simulate(case, stiffness=draw.stiffness, location=draw.location,
                       x0=list(draw.x0), xhat0=None if draw.xhat0 is None else list(draw.xhat0),
                       plant=plant, design=design, t_end=T,
                       tail_tolerance=tail_tolerance)
        P = np.asarray(cert.data["lyapunov"]["P"], dtype=float)
        q = float(cert.data["multiplier"].get("q", 0.0))
        V = lyapunov_values(loop, sim, P, q)
        v0 = float(V[0])
        inc = float(np.max(np.diff(V))) / v0 if v0 > 0 else 0.0
        problems = []
        if not sim.converged:
            problems.append(f"certified (k_max={kmax}) but the simulation did not converge "
                            f"(max tail deviation {sim.max_tail_deviation:.3g} > "
                            f"{tail_tolerance:g})")
        if not np.all(np.isfinite(V)) or inc > V_TOLERANCE:
            problems.append(f"the Lur'e-Postnikov function increased by {inc:.3g} V(0) in one "
                            f"step (tolerance {V_TOLERANCE:g})")
        return Outcome(draw=draw, certified=True, k_max=kmax, converged=sim.converged,
                       v_increase=inc, violation="; ".join(problems), t_end=T)

    pert_strats = [st.floats(-r, r, allow_nan=False) for r in ranges.values()]
    draw_strategy = st.builds(
        lambda k, xc, x0, e, p: Draw(stiffness=float(k), location=float(xc),
                                     x0=tuple(float(v) for v in x0),
                                     xhat0=tuple(float(a + b) for a, b in zip(x0, e, strict=True)),
                                     perturbation=tuple(zip(ranges, (float(v) for v in p),
                                                            strict=True))),
        st.floats(k_lo, k_hi, allow_nan=False),
        st.floats(x_lo, x_hi, allow_nan=False),
        st.tuples(*[st.floats(float(c) - rad, float(c) + rad, allow_nan=False) for c in x0c]),
        st.tuples(*[st.floats(-0.1 * rad, 0.1 * rad, allow_nan=False) for _ in x0c]),
        st.tuples(*pert_strats),
    )

    class _Violated(AssertionError):
        pass

    last: dict[str, Outcome] = {}

    @settings(max_examples=examples, database=None, deadline=None, derandomize=False,
              verbosity=Verbosity.quiet, phases=(Phase.generate, Phase.shrink),
              suppress_health_check=list(HealthCheck), report_multiple_bugs=False,
              print_blob=False)
    @hseed(seed)
    @given(draw_strategy)
    def prop(draw: Draw) -> None:
        out = evaluate(draw)
        if not state["failed"]:
            state["examples"] += 1
            state["certified"] += int(out.certified)
            outcomes.append(out)
            if progress is not None:
                progress(int(state["examples"]), examples)
        if out.violation:
            state["failed"] = True
            violations.append(out)
            last["cx"] = out
            raise _Violated(out.violation)

    # hypothesis caches constants under ./.hypothesis; keep the user's directory clean.
    previous_home = getattr(hyp_conf, "__hypothesis_home_directory", None)
    with tempfile.TemporaryDirectory(prefix="lurecert-hypothesis-") as home:
        hyp_conf.set_hypothesis_home_dir(home)
        try:
            prop()
        except _Violated:
            pass
        finally:
            hyp_conf.set_hypothesis_home_dir(previous_home)
    return CampaignResult(
        case_name=case.name, examples=int(state["examples"]), certified=int(state["certified"]),
        violations=tuple(violations), counterexample=last.get("cx"), seed=seed,
        stiffness_range=(k_lo, k_hi), location_range=(x_lo, x_hi), t_end=float(state["T"]),
        seconds=time.perf_counter() - t0, certifications=len(certs), nominal_k_max=k_nom,
        outcomes=tuple(outcomes),
    )


__all__ = ["CampaignResult", "Draw", "Outcome", "lyapunov_values", "replay", "run_campaign"]
