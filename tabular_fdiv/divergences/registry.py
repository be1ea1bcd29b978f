"""The divergence registry: :data:`DIVERGENCES` (rows by name), :data:`FAMILIES` (``name=value`` specs) and lookups.

A new divergence is one record and one call, ``DIVERGENCES.register(record)``;
a new parameterised family is ``FAMILIES.register(Family(name, make, parameter))``
(and, for a default row, ``DIVERGENCES.register(make(default))``).  Every
lookup below then knows it: :func:`get_divergence`, :func:`parse_divergences`
(``"all"`` included), the CLI's ``--divergence``.
"""

from __future__ import annotations

from collections.abc import Iterable

from ..errors import FdivError
from ..registry import Registry
from .families import FAMILY_ROWS, Family
from .record import Array, Divergence
from .rows import ROWS

__all__ = ["DIVERGENCES", "FAMILIES", "NAMES", "get_divergence", "parse_divergences", "divergence"]

#: Every registry row at its default parameters, in display order (``DIVERGENCES.register(d)`` adds one).
DIVERGENCES: Registry[Divergence] = Registry("divergence", "name", (*ROWS, *(f.make(f.default) for f in FAMILY_ROWS)))

#: The parameterised families: ``name=value`` calls ``FAMILIES[name].make(value)``.
FAMILIES: Registry[Family] = Registry("divergence", "family", FAMILY_ROWS)

#: The built-in registry names, in display order (``DIVERGENCES.names()`` includes registered ones).
NAMES: tuple[str, ...] = DIVERGENCES.names()


def get_divergence(spec: str | Divergence) -> Divergence:
    """Look up a divergence by name, ``name=value`` for a family (``alpha=2``).

    Raises:
        FdivError: unknown or empty name, or a bad parameter; the message
            starts ``divergence:`` and shows the value as given (a near miss
            of a registered name says which one was meant).
    """
    if isinstance(spec, Divergence):
        return spec
    if not isinstance(spec, str):
        raise FdivError(f"divergence: must be a registry name such as 'kl' or 'alpha=2', got {spec!r}"[:200])
    text = spec.strip().lower()
    if not text:
        raise FdivError(f"divergence: empty name {spec!r} (known: {', '.join(DIVERGENCES)})")
    name, sep, value = text.partition("=")
    name, value = name.strip(), value.strip()
    if not sep:
        return DIVERGENCES.lookup(spec)
    if name in DIVERGENCES and name not in FAMILIES:
        raise FdivError(f"divergence: {name!r} takes no parameter (families: "
                        f"{', '.join(FAMILIES)}), got {spec!r}")
    family = FAMILIES.lookup(name)
    try:
        number = float(value)
    except ValueError:
        raise FdivError(f"divergence: parameter of {name!r} must be a number, got {spec!r}") from None
    try:
        return family.make(number)
    except FdivError as e:
        raise FdivError(f"divergence: {spec!r}: {e}") from None


def parse_divergences(specs: str | Iterable[str | Divergence] | None) -> list[Divergence]:
    """A list of divergences from a comma-separated string or an iterable.

    ``None`` and ``"all"`` give every registry row.  An empty string, an
    empty item (``"kl,,rkl"``, a trailing comma) or an empty list is an
    error.  Duplicates are dropped, order kept.
    """
    if specs is None:
        return list(DIVERGENCES.values())
    if isinstance(specs, str):
        if specs.strip().lower() == "all":
            return list(DIVERGENCES.values())
        items = specs.split(",")
        if not specs.strip() or any(not s.strip() for s in items):
            raise FdivError(f"divergence: must be a comma-separated list of names without empty items "
                            f"(known: {', '.join(DIVERGENCES)}), got {specs!r}")
        specs = items
    elif isinstance(specs, Divergence):
        specs = [specs]
    out: list[Divergence] = []
    for s in specs:
        d = get_divergence(s)
        if d.key not in {e.key for e in out}:
            out.append(d)
    if not out:
        raise FdivError("divergence: no divergence named")
    return out


def divergence(spec: str | Divergence, p: Array, q: Array,
               axis: int | tuple[int, ...] | None = -1) -> Array:
    """``D_f(p, q)`` for a registry name or record; ``p`` expert, ``q`` learner."""
    return get_divergence(spec)(p, q, axis=axis)
