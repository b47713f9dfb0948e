"""One registry of criteria and certificate kinds.

Each entry names a certificate kind, the solver-side module attribute that defines its
:class:`~lurecert.criteria.base.Criterion` (or ``None`` for a kind that is a certificate
but not a sector criterion, such as a periodic orbit), and its verifier in the trusted
kernel :mod:`lurecert.trusted`. Entries are dotted strings, so reading the registry
imports nothing: ``lurecert verify`` loads only the verifier it needs, and no solver.

A new criterion or certificate kind is one module and one line in :data:`BUILTIN`.
Third-party criteria call :func:`register` at run time.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lurecert.criteria.base import Criterion
    from lurecert.trusted.schema import VerifyOutcome

Verifier = Callable[[Mapping[str, Any]], "VerifyOutcome"]


@dataclass(frozen=True)
class Entry:
    """A registered certificate kind.

    Attributes
    ----------
    name : str
        The ``criterion`` field of its certificates.
    criterion : str, Criterion or None
        ``"module:attribute"`` of its :class:`~lurecert.criteria.base.Criterion`
        (or the object itself, for run-time registrations); ``None`` when the kind
        is not a sector criterion that ``certify`` runs.
    verifier : str or callable
        ``"module:function"`` in the trusted kernel (or the function itself).
    claim : str
        What a passing certificate of the kind proves: ``"sector"`` (every nonlinearity of
        the stated class in ``[lower, k]``) or ``"stiffness"`` (only the one linear spring
        ``k``; no stiffness below it is covered). See :func:`claim`.
    """

    name: str
    criterion: str | Criterion | None
    verifier: str | Verifier
    title: str = ""
    assumptions: str = ""
    describe: str | Callable[[Any], str] | None = None
    schema: str | Callable[[Mapping[str, Any]], None] | None = None
    claim: str = "sector"
    #: file name suffix of its certificates (``.json.xz``: compressed, read by ``verify``)
    suffix: str = ".json"


#: The two claims a criterion's proof can make (:attr:`Entry.claim`).
CLAIMS = ("sector", "stiffness")

_KYP_SCHEMA = "lurecert.trusted.schema:validate_kyp_document"

#: The built-in kinds, in display order (weakest sector criterion first). ``title`` and
#: ``assumptions`` live here so that ``lurecert verify`` can state them without loading
#: the solver-side module; each criterion's ``DEFINITION`` takes them from its entry.
BUILTIN: tuple[Entry, ...] = (
    Entry("circle", "lurecert.criteria.circle:DEFINITION", "lurecert.trusted.kyp:verify_circle",
          "circle", "any nonlinearity in the sector, even time-varying", schema=_KYP_SCHEMA),
    Entry("popov", "lurecert.criteria.popov:DEFINITION", "lurecert.trusted.kyp:verify_popov",
          "Popov", "time-invariant nonlinearity in the sector", schema=_KYP_SCHEMA),
    Entry("zames-falb", "lurecert.criteria.zames_falb:DEFINITION",
          "lurecert.trusted.zames_falb:verify_zames_falb",
          "Zames\u2013Falb", "time-invariant, slope-restricted nonlinearity",
          schema=_KYP_SCHEMA),
    Entry("on-off", "lurecert.criteria.onoff:DEFINITION", "lurecert.trusted.onoff:verify_document",
          "on/off (impact maps)", "exactly this unilateral spring, time-invariant",
          describe="lurecert.trusted.onoff:describe", claim="stiffness",
          suffix=".json.xz"),
    Entry("periodic-orbit", None, "lurecert.trusted.orbit:verify_document",
          "periodic orbit", "exactly this unilateral spring, time-invariant",
          describe="lurecert.trusted.orbit:describe"),
    Entry("robust-popov", None, "lurecert.trusted.robust:verify_document",
          "robust Popov", "time-invariant nonlinearity, every plant in the box",
          describe="lurecert.trusted.robust:describe"),
    Entry("robust-circle", None, "lurecert.trusted.robust:verify_document",
          "robust circle", "any nonlinearity in the sector, every plant in the box",
          describe="lurecert.trusted.robust:describe"),
)

_entries: dict[str, Entry] = {e.name: e for e in BUILTIN}


def _resolve(ref: Any) -> Any:
    if not isinstance(ref, str):
        return ref
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


def register(criterion: Criterion, *, verifier: str | Verifier, replace: bool = False) -> None:
    """Register a criterion (and its certificate verifier) at run time.

    Parameters
    ----------
    criterion : Criterion
        Its ``name`` becomes the ``criterion`` field of its certificates and the name
        accepted by ``--criterion`` and :func:`lurecert.certify`.
    verifier : str or callable
        ``"module:function"`` or a function ``doc -> VerifyOutcome``. It must not import
        a solver if ``lurecert verify`` is to stay trusted.
    replace : bool
        Allow replacing an existing entry of the same name.
    """
    name = getattr(criterion, "name", None)
    if not isinstance(name, str) or not name:
        raise ValueError(f"criterion={criterion!r} must have a non-empty string name")
    if name in _entries and not replace:
        raise ValueError(f"criterion={name!r} is already registered")
    claimed = getattr(criterion, "claim", "sector")
    if claimed not in CLAIMS:
        raise ValueError(f"criterion.claim={claimed!r} must be one of {', '.join(CLAIMS)}")
    _entries[name] = Entry(name, criterion, verifier, getattr(criterion, "title", name),
                           getattr(criterion, "assumptions", ""), claim=claimed)


def unregister(name: str) -> None:
    """Remove a run-time registration (built-ins come back with :func:`reset`)."""
    if name not in _entries:
        raise ValueError(f"name={name!r} is not registered")
    del _entries[name]


def reset() -> None:
    """Forget run-time registrations; keep the built-in kinds."""
    _entries.clear()
    _entries.update({e.name: e for e in BUILTIN})


def certificate_kinds() -> tuple[str, ...]:
    """Every registered certificate kind (criteria and other kinds), in order."""
    return tuple(_entries)


def criterion_names() -> tuple[str, ...]:
    """The registered sector criteria, in display order."""
    return tuple(n for n, e in _entries.items() if e.criterion is not None)


def get_criterion(name: str) -> Criterion:
    """The :class:`~lurecert.criteria.base.Criterion` registered as ``name``."""
    e = _entries.get(name)
    if e is None or e.criterion is None:
        raise ValueError(f"criterion={name!r} must be one of {', '.join(criterion_names())}")
    return _resolve(e.criterion)  # type: ignore[no-any-return]


def criteria() -> dict[str, Criterion]:
    """Name -> :class:`~lurecert.criteria.base.Criterion` of every registered criterion."""
    return {n: get_criterion(n) for n in criterion_names()}


def get_verifier(name: str) -> Verifier:
    """The trusted verifier of certificate kind ``name``."""
    e = _entries.get(name)
    if e is None:
        raise ValueError(f"criterion={name!r} must be one of {', '.join(certificate_kinds())}")
    return _resolve(e.verifier)  # type: ignore[no-any-return]


def entry(name: str) -> Entry:
    """The registry entry of ``name``."""
    e = _entries.get(name)
    if e is None:
        raise ValueError(f"name={name!r} must be one of {', '.join(certificate_kinds())}")
    return e


def assumptions(name: str) -> str:
    """What kind ``name``'s proof assumes of the nonlinearity (``""`` if unknown)."""
    e = _entries.get(name)
    return "" if e is None else e.assumptions


def claim(name: str) -> str:
    """What a passing certificate of kind ``name`` proves: ``"sector"`` or ``"stiffness"``.

    ``"sector"``: every nonlinearity of the stated class in ``[lower, k]`` (so every
    stiffness up to ``k``); ``"stiffness"``: only the one linear spring ``k``. A sandwich
    ``[k1, k2]`` may take ``k1`` from sector claims only. Unknown kinds claim nothing more
    than a sector.
    """
    e = _entries.get(name)
    return "sector" if e is None else e.claim


def describe(outcome: Any) -> str | None:
    """The claim of a verified outcome of a non-sector kind, or ``None`` for sectors."""
    e = _entries.get(getattr(outcome, "criterion", ""))
    if e is None or e.describe is None:
        return None
    return str(_resolve(e.describe)(outcome))


def validate_schema(doc: Mapping[str, Any]) -> None:
    """Run the kind's own schema check, if it registered one (raises VerificationError)."""
    e = _entries.get(str(doc.get("criterion", "")))
    if e is not None and e.schema is not None:
        _resolve(e.schema)(doc)
