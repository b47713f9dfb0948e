"""Property campaigns on a Dask cluster: the same properties as :mod:`lurecert.properties`.

hypothesis draws its examples one after another, each from the outcome of the last, so
its generation cannot be spread over workers. Here the examples are drawn up front from
a seeded :func:`numpy.random.default_rng` (example ``i`` is the ``i``-th draw of the
generator, whatever the number of workers), evaluated in chunks on the cluster, and
read back in draw order: the campaign stops at the first violating example *in draw
order*, so its result is the same for any worker count and any completion order. A
violation is then shrunk serially, in the client, by a deterministic greedy search that
moves each coordinate of the draw towards the simplest value (the lower end of the
stiffness range, the case's screen location and initial state, no observer error, no
perturbation) while the property stays violated.

The draws are uniform on the same boxes as :func:`lurecert.properties.run_campaign`'s,
and an example is checked exactly as there (re-certify the perturbed loop, simulate a
certified stiffness, check convergence and the Lur'e-Postnikov function). A seed gives
a different campaign than the hypothesis campaign of the same seed, since the two
draw differently. The result is a :class:`lurecert.properties.CampaignResult` with the
same JSON.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np

from lurecert import registry
from lurecert.case import ImpedanceCase
from lurecert.errors import CaseError

if TYPE_CHECKING:
    from distributed import Client

    from lurecert.design import Design
    from lurecert.properties import CampaignResult, Draw, Outcome

#: Evaluations the serial shrinker may spend on a violation.
DEFAULT_SHRINK_BUDGET = 100
_BISECTIONS = 6


@dataclass(frozen=True)
class CampaignSetup:
    """Everything a worker needs to evaluate a draw (sent with every chunk).

    Attributes
    ----------
    case : ImpedanceCase
    design : Design
        The nominal design (controller and observer stay nominal).
    stiffness_range, location_range : (lo, hi)
    x0_center : tuple of float
        The case's initial plant state; each state is drawn in ``+- x0_radius``.
    x0_radius : float
    ranges : tuple of (name, half-range)
        The ``[uncertainty]`` parameters, in case-file order.
    t_base : float
        Shortest horizon.
    tail_tolerance : float
    nominal_k_max : float
    """

    case: ImpedanceCase
    design: Design
    stiffness_range: tuple[float, float]
    location_range: tuple[float, float]
    x0_center: tuple[float, ...]
    x0_radius: float
    ranges: tuple[tuple[str, float], ...]
    t_base: float
    tail_tolerance: float
    nominal_k_max: float


def campaign_setup(
    case: ImpedanceCase,
    *,
    stiffness_range: Sequence[float] | None = None,
    location_range: Sequence[float] | None = None,
    x0_radius: float | None = None,
    t_end: float | None = None,
    tail_tolerance: float | None = None,
) -> CampaignSetup:
    """The ranges of a campaign, with the defaults of :func:`lurecert.properties.run_campaign`.

    Raises
    ------
    CaseError
        If the case is not an impedance case or its nominal loop has no Popov certificate.
    ValueError
        If a range is malformed.
    """
    from lurecert.criteria.popov import certify_criterion
    from lurecert.design import design_controller
    from lurecert.lure import assemble
    from lurecert.simulate import DEFAULT_T_END, TAIL_TOLERANCE
    from lurecert.uncertainty import parameter_ranges

    if not isinstance(case, ImpedanceCase):
        raise CaseError("lure", "campaigns need an impedance-control case (a [contact] table)")
    tol = TAIL_TOLERANCE if tail_tolerance is None else float(tail_tolerance)
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"tail_tolerance={tail_tolerance!r} must be > 0")
    asm = assemble(case)
    bound = registry.campaign_bound_criterion()
    nominal = certify_criterion(asm.lure, bound, hurwitz=asm.hurwitz)
    if nominal.certificate is None:
        raise CaseError("controller", f"the nominal loop has no "
                        f"{registry.entry(bound).title} certificate ({nominal.reason}); "
                        "nothing to check")
    from lurecert.properties import campaign_ranges

    rg = campaign_ranges(case, nominal.certificate, stiffness_range=stiffness_range,
                         location_range=location_range, x0_radius=x0_radius)
    k_nom = rg.nominal_k_max
    (k_lo, k_hi), (x_lo, x_hi) = rg.stiffness, rg.location
    x0c, rad = rg.x0_center, rg.x0_radius
    if not (math.isfinite(rad) and rad >= 0):
        raise ValueError(f"x0_radius={x0_radius!r} must be finite and >= 0")
    t_base = float(t_end) if t_end is not None else (case.simulation.t_end or DEFAULT_T_END)
    if not (math.isfinite(t_base) and t_base > 0):
        raise ValueError(f"t_end={t_end!r} must be > 0")
    return CampaignSetup(
        case=case, design=design_controller(case), stiffness_range=(k_lo, k_hi),
        location_range=(x_lo, x_hi), x0_center=tuple(float(v) for v in x0c), x0_radius=float(rad),
        ranges=tuple(parameter_ranges(case.uncertainty).items()), t_base=float(t_base),
        tail_tolerance=tol, nominal_k_max=k_nom,
    )


def draw_examples(setup: CampaignSetup, *, examples: int, seed: int) -> tuple[Draw, ...]:
    """The campaign's draws: the first ``examples`` of ``numpy.random.default_rng(seed)``."""
    from lurecert.properties import Draw

    rng = np.random.default_rng(seed)
    (k_lo, k_hi), (x_lo, x_hi) = setup.stiffness_range, setup.location_range
    c = np.asarray(setup.x0_center)
    r = setup.x0_radius
    out = []
    for _ in range(examples):
        k = float(rng.uniform(k_lo, k_hi))
        xc = float(rng.uniform(x_lo, x_hi))
        x0 = rng.uniform(c - r, c + r)
        e = rng.uniform(-0.1 * r, 0.1 * r, size=c.size)
        p = [float(rng.uniform(-h, h)) for _, h in setup.ranges]
        out.append(Draw(stiffness=k, location=xc, x0=tuple(float(v) for v in x0),
                        xhat0=tuple(float(v) for v in x0 + e),
                        perturbation=tuple(zip((n for n, _ in setup.ranges), p, strict=True))))
    return tuple(out)


# per-process cache of certifications: (case digest, perturbation) -> (result, plant)
_CERTS: dict[tuple[str, tuple[tuple[str, float], ...]], tuple[Any, Any]] = {}
_CACHE_LIMIT = 256


def _certify_for(setup: CampaignSetup, pert: tuple[tuple[str, float], ...]) -> tuple[Any, Any]:
    from lurecert.criteria.popov import certify_criterion
    from lurecert.lure import hurwitz_limit
    from lurecert.simulate import contact_loop
    from lurecert.uncertainty import perturbed_plant

    key = (setup.case.sha256, pert)
    if key not in _CERTS:
        case = setup.case
        plant = perturbed_plant(case, dict(pert)) if pert else case.plant
        loop = contact_loop(case, stiffness=0.0, location=case.contact.location, plant=plant,
                            design=setup.design)
        stable = bool(np.max(np.linalg.eigvals(np.asarray(loop.lure.A)).real) < 0)
        res = None
        if stable:
            with warnings.catch_warnings():
                # cvxpy warns on inaccurate solutions; those give no certificate anyway.
                warnings.simplefilter("ignore", UserWarning)
                res = certify_criterion(loop.lure, registry.campaign_bound_criterion(),
                                        hurwitz=hurwitz_limit(loop.lure))
        if len(_CERTS) >= _CACHE_LIMIT:
            _CERTS.clear()
        _CERTS[key] = (res, plant)
    return _CERTS[key]


def evaluate_draw(setup: CampaignSetup, draw: Draw) -> Outcome:
    """Check one draw: the properties of :mod:`lurecert.properties` (a pure function)."""
    from lurecert.properties import V_TOLERANCE, Outcome, draw_horizon, lyapunov_values
    from lurecert.simulate import contact_loop, simulate

    case = setup.case
    res, plant = _certify_for(setup, draw.perturbation)
    if res is None or res.certificate is None:
        return Outcome(draw=draw, certified=False, k_max=None)
    cert = res.certificate
    kmax = None if cert.k is None else float(cert.k)
    if cert.k is not None and Fraction(draw.stiffness) > cert.k:
        return Outcome(draw=draw, certified=False, k_max=kmax)
    loop = contact_loop(case, stiffness=draw.stiffness, location=draw.location, plant=plant,
                        design=setup.design)
    T = draw_horizon(loop, draw.stiffness, setup.t_base)
    sim = simulate(case, stiffness=draw.stiffness, location=draw.location, x0=list(draw.x0),
                   xhat0=None if draw.xhat0 is None else list(draw.xhat0), plant=plant,
                   design=setup.design, t_end=T, tail_tolerance=setup.tail_tolerance)
    P = np.asarray(cert.data["lyapunov"]["P"], dtype=float)
    q = float(cert.data["multiplier"].get("q", 0.0))
    V = lyapunov_values(loop, sim, P, q)
    v0 = float(V[0])
    inc = float(np.max(np.diff(V))) / v0 if v0 > 0 else 0.0
    problems = []
    if not sim.converged:
        problems.append(f"certified (k_max={kmax}) but the simulation did not converge "
                        f"(max tail deviation {sim.max_tail_deviation:.3g} > "
                        f"{setup.tail_tolerance:g})")
    if not np.all(np.isfinite(V)) or inc > V_TOLERANCE:
        problems.append(f"the Lur'e-Postnikov function increased by {inc:.3g} V(0) in one "
                        f"step (tolerance {V_TOLERANCE:g})")
    return Outcome(draw=draw, certified=True, k_max=kmax, converged=sim.converged,
                   v_increase=inc, violation="; ".join(problems), t_end=T)


def evaluate_chunk(setup: CampaignSetup, chunk: Sequence[tuple[int, Draw]]) -> list[tuple[int, Outcome]]:
    """Evaluate a chunk of indexed draws (the unit of work sent to a Dask worker)."""
    return [(i, evaluate_draw(setup, d)) for i, d in chunk]


def _moves(setup: CampaignSetup, d: Draw) -> list[Callable[[float], Draw]]:
    """One function per coordinate: ``f(t)`` moves it a fraction ``t`` towards its simplest value."""
    k_lo = setup.stiffness_range[0]
    xc0 = setup.case.contact.location
    c = setup.x0_center
    moves: list[Callable[[float], Draw]] = [
        lambda t: replace(d, stiffness=d.stiffness + t * (k_lo - d.stiffness)),
        lambda t: replace(d, location=d.location + t * (xc0 - d.location)),
    ]
    xh = d.x0 if d.xhat0 is None else d.xhat0
    for i in range(len(d.x0)):
        def mv_x(t: float, i: int = i) -> Draw:
            x0 = list(d.x0)
            x0[i] = d.x0[i] + t * (c[i] - d.x0[i])
            # keep the observer error of this state while moving the state
            xhat = list(xh)
            xhat[i] = x0[i] + (xh[i] - d.x0[i])
            return replace(d, x0=tuple(x0), xhat0=tuple(xhat))

        def mv_e(t: float, i: int = i) -> Draw:
            xhat = list(xh)
            xhat[i] = xh[i] + t * (d.x0[i] - xh[i])
            return replace(d, xhat0=tuple(xhat))

        moves += [mv_x, mv_e]
    for j in range(len(d.perturbation)):
        def mv_p(t: float, j: int = j) -> Draw:
            p = list(d.perturbation)
            p[j] = (p[j][0], p[j][1] * (1.0 - t))
            return replace(d, perturbation=tuple(p))

        moves.append(mv_p)
    return moves


def shrink(setup: CampaignSetup, outcome: Outcome, *, budget: int = DEFAULT_SHRINK_BUDGET,
           on_violation: Callable[[Outcome], None] | None = None) -> Outcome:
    """Greedily simplify a violating draw, serially and deterministically.

    Each coordinate in turn is moved all the way to its simplest value, or else as far
    towards it as a bisection finds the property still violated; passes repeat until
    nothing moves or ``budget`` evaluations are spent. Returns the simplest violating
    outcome found (``outcome`` itself if nothing simpler violates).
    """
    best = outcome
    spent = 0
    moved = True
    while moved and spent < budget:
        moved = False
        n_moves = len(_moves(setup, best.draw))
        for m in range(n_moves):
            move = _moves(setup, best.draw)[m]
            lo, hi = 0.0, 1.0  # lo: the largest fraction known to violate; try hi first
            t = hi
            found: Outcome | None = None
            for _ in range(_BISECTIONS + 1):
                if spent >= budget:
                    break
                cand = move(t)
                if cand == best.draw:
                    break
                out = evaluate_draw(setup, cand)
                spent += 1
                if out.violation:
                    if on_violation is not None:
                        on_violation(out)
                    lo, found = t, out
                    if t == hi:
                        break
                else:
                    hi = t
                t = 0.5 * (lo + hi)
            if found is not None:
                best = found
                moved = True
    return best


def run_campaign_parallel(
    case: ImpedanceCase,
    *,
    examples: int = 100,
    seed: int = 0,
    stiffness_range: Sequence[float] | None = None,
    location_range: Sequence[float] | None = None,
    x0_radius: float | None = None,
    t_end: float | None = None,
    tail_tolerance: float | None = None,
    client: Client | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    chunk_size: int | None = None,
    shrink_budget: int = DEFAULT_SHRINK_BUDGET,
    progress: Callable[[int, int], None] | None = None,
) -> CampaignResult:
    """Run a campaign with examples from a seeded numpy ``Generator``, evaluated on Dask.

    Parameters
    ----------
    case : ImpedanceCase
    examples : int
        Examples to draw.
    seed : int
        Seed of :func:`numpy.random.default_rng` (``>= 0``); equal seeds give equal
        campaigns on any number of workers.
    stiffness_range, location_range, x0_radius, t_end, tail_tolerance
        As for :func:`lurecert.properties.run_campaign`.
    client : distributed.Client, optional
        Use this client (not closed). Otherwise one is made from:
    workers : int, optional
        Processes of a new ``LocalCluster`` (default: the machine's cores).
    scheduler : str, optional
        Address of an existing scheduler.
    chunk_size : int, optional
        Examples per task; default about eight tasks per worker (a short idle tail), at most 16 each.
    shrink_budget : int
        Evaluations the serial shrinker may spend on a violation.
    progress : callable, optional
        Called as ``progress(done, total)`` as chunks finish.

    Returns
    -------
    CampaignResult
        ``examples`` counts the draws up to and including the first violating one (in
        draw order); ``violations`` holds that one and the violating shrink steps;
        ``counterexample`` is the shrunk draw.
    """
    from lurecert.properties import CampaignResult
    from lurecert.sweep import _check_positive_int, _open_client, warm_workers

    _check_positive_int(examples, "examples")
    _check_positive_int(chunk_size, "chunk_size")
    _check_positive_int(workers, "workers")
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        raise ValueError(f"seed={seed!r} must be an integer >= 0")
    if not (isinstance(shrink_budget, int) and shrink_budget >= 0):
        raise ValueError(f"shrink_budget={shrink_budget!r} must be an integer >= 0")
    given = [n for n, v in (("client", client), ("workers", workers), ("scheduler", scheduler))
             if v is not None]
    if len(given) > 1:
        raise ValueError(f"give at most one of client, workers and scheduler (got {', '.join(given)})")
    t0 = time.perf_counter()
    setup = campaign_setup(case, stiffness_range=stiffness_range, location_range=location_range,
                           x0_radius=x0_radius, t_end=t_end, tail_tolerance=tail_tolerance)
    draws = draw_examples(setup, examples=examples, seed=seed)
    outcomes: dict[int, Outcome] = {}
    first_bad = math.inf
    close: Callable[[], None] | None = None
    try:
        if client is None:
            client, close = _open_client(workers, scheduler)
        from distributed import as_completed

        n_workers = max(1, sum(client.nthreads().values()))
        warm_workers(client)
        size = chunk_size or max(1, min(16, math.ceil(examples / (8 * n_workers))))
        setup_f = client.scatter(setup, broadcast=True)
        futures = {}
        for start in range(0, examples, size):
            chunk = [(i, draws[i]) for i in range(start, min(start + size, examples))]
            futures[client.submit(evaluate_chunk, setup_f, chunk, pure=False)] = start
        for fut in as_completed(futures):
            if futures[fut] > first_bad:
                continue  # after the first violation: cancelled or not needed
            for i, out in fut.result():
                outcomes[i] = out
                if out.violation:
                    first_bad = min(first_bad, i)
            if progress is not None:
                progress(len(outcomes), examples)
            if math.isfinite(first_bad):
                # chunks wholly after the first violation cannot change the result
                for f, start in futures.items():
                    if start > first_bad and not f.done():
                        f.cancel()
                if all(i in outcomes for i in range(int(first_bad))):
                    break
        client.cancel([f for f in futures if not f.done()])
    finally:
        if close is not None:
            close()
    n_run = examples if not math.isfinite(first_bad) else int(first_bad) + 1
    counted = [outcomes[i] for i in range(n_run)]
    violations: list[Outcome] = []
    counterexample = None
    if n_run < examples or counted[-1].violation:
        violations.append(counted[-1])
        counterexample = shrink(setup, counted[-1], budget=shrink_budget, on_violation=violations.append)
    seen = list(counted) + violations
    t_max = max([setup.t_base] + [o.t_end for o in seen if o.t_end is not None])
    return CampaignResult(
        case_name=case.name, examples=n_run, certified=sum(int(o.certified) for o in counted),
        violations=tuple(violations), counterexample=counterexample, seed=seed,
        stiffness_range=setup.stiffness_range, location_range=setup.location_range, t_end=float(t_max),
        seconds=time.perf_counter() - t0,
        certifications=len({o.draw.perturbation for o in seen}), nominal_k_max=setup.nominal_k_max,
        outcomes=tuple(counted), criterion=registry.campaign_bound_criterion(),
        sampling="uniform, from a seeded numpy Generator (parallel path)",
    )


__all__ = ["CampaignSetup", "campaign_setup", "draw_examples", "evaluate_chunk", "evaluate_draw",
           "run_campaign_parallel", "shrink"]
