"""
The registry of the control laws: one :class:`LawEntry` per value of the ``mode`` parameter.

An entry names a law (its ``mode`` value), says in one line what it is, builds it from the
identified model and the validated ``force_controller`` parameter set, and carries the
parameter rows the law reads (declared in the law's own module, next to the law) and the
law's own cross-check, if it has one. Everything that lists the laws follows from here:
:data:`MODES`, the ``mode`` and ``fallback.mode`` choices and the ``force_controller``
table (:mod:`piezo_force_control.params.registry`: the shared rows plus every registered
law's rows), its cross-checks (:func:`check`), ``ForceController.from_params``, the launch
file's and ``bringup``'s mode choices and docs/parameters.md. How to add a law: docs/laws.md.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
import re
from typing import Any, overload

from piezo_force_control.laws import adrc, discrete_law, impedance, pi, sliding, two_dof
from piezo_force_control.laws.base import ForceLaw
from piezo_force_control.model import ActuatorModel
from piezo_force_control.params.spec import ParamSpec

Build = Callable[[ActuatorModel, Mapping[str, Any]], ForceLaw]
"""Builds a law from the identified model and the validated ``force_controller`` values."""

Check = Callable[[Mapping[str, Any], frozenset[str]], None]
"""
A law's cross-check of a complete, validated value set and the names just set.

Raises :class:`~piezo_force_control.params.spec.ParameterError` naming, of the parameters
that disagree, the one just set (:func:`piezo_force_control.params.spec.blame`).
"""

RESERVED = ('none',)
"""Names no law may take: ``none`` is the ``fallback.mode`` that switches the model check off
(``OFF`` of :mod:`piezo_force_control.supervision.fallback`)."""

_NAME = re.compile(r'[a-z][a-z0-9_]*')


@dataclass(frozen=True)
class LawEntry:
    """
    One control law as the registry knows it.

    Attributes
    ----------
    name : str
        The ``mode`` value that selects the law (lower case, digits, underscores).
    summary : str
        What the law is, in one line (docs/parameters.md lists it).
    build : Build
        ``build(model, values)`` returns the law (a
        :class:`~piezo_force_control.laws.base.ForceLaw`) from the identified model and
        the validated ``force_controller`` values; it raises ``ValueError`` for a value the
        law refuses.
    params : tuple of ParamSpec
        Every ``force_controller`` parameter the law reads besides the shared rows (model,
        ``control_rate``, ``transport_delay``, ...). A row that several laws read is the same
        row in each entry; the table lists it once.
    check : Check, optional
        The law's own cross-check; it runs on every value set (all laws are built, whichever
        is active), the active law's first, each distinct check once.

    """

    name: str
    summary: str
    build: Build
    params: tuple[ParamSpec, ...] = ()
    check: Check | None = None


_ENTRIES: dict[str, LawEntry] = {}
_generation = 0


def register(entry: LawEntry) -> None:
    """
    Add a law; the parameter tables take its name and rows when next used.

    A row that has the name of a shared ``force_controller`` row (one that is no law's) is
    found when the tables are built: :func:`piezo_force_control.params.nodes` then raises
    ``ValueError`` naming it until the law is removed again.

    Raises
    ------
    ValueError
        The name is taken, reserved (:data:`RESERVED`) or not lower case with digits and
        underscores, or a row has the name of another law's row but differs from it; the law
        is then not registered.

    """
    global _generation
    name: object = entry.name  # checked: an entry may come from anywhere
    if not (isinstance(name, str) and _NAME.fullmatch(name)) or name in RESERVED:
        raise ValueError(f'law name {name!r} must be lower case, digits and underscores, and '
                         f'not {", ".join(RESERVED)}')
    if name in _ENTRIES:
        raise ValueError(f'a law named {name!r} is registered already')
    known = {spec.name: (other.name, spec) for other in _ENTRIES.values()
             for spec in other.params}
    for spec in entry.params:
        owner, row = known.get(spec.name, (None, spec))
        if row != spec:
            raise ValueError(f'law {name!r} declares parameter {spec.name!r} unlike law '
                             f'{owner!r}: a shared row must be the same row')
    _ENTRIES[name] = entry
    _generation += 1


def unregister(name: str) -> None:
    """Remove a law that :func:`register` added (unknown names are ignored)."""
    global _generation
    if _ENTRIES.pop(name, None) is not None:
        _generation += 1


def generation() -> int:
    """Return a number that changes with every registration and removal (tables rebuild)."""
    return _generation


def entries() -> tuple[LawEntry, ...]:
    """Return the registered laws in registration order."""
    return tuple(_ENTRIES.values())


def entry(name: str) -> LawEntry:
    """Return the law registered as ``name``."""
    try:
        return _ENTRIES[name]
    except KeyError:
        raise KeyError(f'no law {name!r}; registered: {", ".join(_ENTRIES)}')


def specs() -> tuple[ParamSpec, ...]:
    """Return every registered law's parameter rows, each once, in registration order."""
    rows: dict[str, ParamSpec] = {}
    for law in _ENTRIES.values():
        for spec in law.params:
            rows.setdefault(spec.name, spec)
    return tuple(rows.values())


def check(values: Mapping[str, Any], changed: frozenset[str] = frozenset()) -> None:
    """
    Run the laws' cross-checks on a complete ``force_controller`` value set.

    The active law's (``values['mode']``) first, so that a rejection names the bound of the
    law that runs, then the others in registration order; a check that several laws carry
    runs once.
    """
    active = _ENTRIES.get(values['mode'])
    done: list[Check] = []
    for law in ([active] if active else []) + [e for e in _ENTRIES.values() if e is not active]:
        if law.check is not None and law.check not in done:
            done.append(law.check)
            law.check(values, changed)


class _Modes(Sequence[str]):
    """The registered laws' names in registration order: a live view, never a copy."""

    @overload
    def __getitem__(self, index: int) -> str: ...

    @overload
    def __getitem__(self, index: slice) -> tuple[str, ...]: ...

    def __getitem__(self, index: int | slice) -> str | tuple[str, ...]:
        return tuple(_ENTRIES)[index]

    def __len__(self) -> int:
        return len(_ENTRIES)

    def __iter__(self) -> Iterator[str]:
        return iter(tuple(_ENTRIES))

    def __contains__(self, name: object) -> bool:
        return name in _ENTRIES

    def __repr__(self) -> str:
        return repr(tuple(_ENTRIES))


MODES: Sequence[str] = _Modes()
"""
The names of the registered laws, as the ``mode`` parameter spells them.

A live view of the registry (iterate it, ``in``, ``len``, ``tuple(MODES)``): a module that
imported it, an argparse ``choices=MODES``, sees a law registered later.
"""


for _law in (
        LawEntry('proposed', "The paper's observer-based robust impedance law (eqs. 17-20, "
                 '34-36)', impedance.RobustImpedanceController.from_params,
                 impedance.PARAMS + sliding.PARAMS, impedance.check_sliding_rate),
        LawEntry('impedance', 'The desired impedance alone (eqs. 17-20): no observer, no '
                 'robust term', impedance.ImpedanceLaw.from_params, impedance.PARAMS),
        LawEntry('pi', 'PI baseline with back-calculation anti-windup',
                 pi.PIForceController.from_params, pi.PARAMS),
        LawEntry('adrc', 'Linear ADRC baseline on the measured force (Gao 2003)',
                 adrc.ActiveDisturbanceRejectionController.from_params, adrc.PARAMS,
                 adrc.check),
        LawEntry(discrete_law.MODE, 'The robust law designed on the ZOH model, aware of '
                 'transport_delay', discrete_law.DiscreteRobustController.from_params,
                 impedance.PARAMS + sliding.PARAMS, discrete_law.check),
        LawEntry('proposed_2dof', 'Two-degree-of-freedom robust law for force tasks: setpoint '
                 'prefilter, online k_e', two_dof.TwoDofController.from_params,
                 two_dof.PARAMS + sliding.PARAMS, impedance.check_sliding_rate),
):
    register(_law)
del _law
