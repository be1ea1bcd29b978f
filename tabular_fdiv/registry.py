"""One registry type for every kind of named record: divergences, estimators, algorithms, problem factories.

A :class:`Registry` maps a name to a frozen record (anything with a ``name``).
It is a read-only :class:`~collections.abc.Mapping` (``reg["kl"]``, ``"kl" in
reg``, iteration in registration order), extended by :meth:`Registry.register`
(public: a new divergence or factory is one call) and looked up by
:meth:`Registry.lookup`, which normalises the name (stripped, lower case),
asks the registry's *resolvers* for names it does not hold (the gymnasium ids
of the problem registry are one), and on a miss raises one error naming the
field, the value, a "did you mean" where a registered name is close, and the
known names.  :func:`check_options` is the one rule for the keyword options a
record accepts.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any, Generic, Protocol, TypeVar

from .errors import FdivError

__all__ = ["Registry", "UnknownName", "Named", "check_options", "did_you_mean"]


class Named(Protocol):
    """A record a registry can hold: it has a ``name``."""

    @property
    def name(self) -> str: ...


T = TypeVar("T", bound=Named)

#: Characters a registered name may not hold: ``=`` and ``,`` are the syntax of
#: ``alpha=2`` and ``kl,rkl``; whitespace is stripped on lookup.
_FORBIDDEN = set("=,") | set(" \t\n")


class UnknownName(FdivError, KeyError):
    """A name no registry entry (and no resolver) answers: an :class:`FdivError` and a :class:`KeyError`."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


def did_you_mean(name: str, known: Iterable[str], cutoff: float = 0.75) -> str | None:
    """The closest of ``known`` to ``name`` (difflib's ratio at least ``cutoff``), or ``None``."""
    close = difflib.get_close_matches(str(name).strip().lower(), list(known), n=1, cutoff=cutoff)
    return close[0] if close else None


class Registry(Mapping[str, T], Generic[T]):
    """Names to frozen records, in registration order.

    Args:
        field: the error's field (``divergence``, ``estimator``, ``algo``, ``env``).
        what: what a record is, for messages (``divergence``, ``environment``, ...).
        records: the initial records (each registered under its ``name``).
    """

    def __init__(self, field: str, what: str, records: Iterable[T] = ()) -> None:
        self.field = field
        self.what = what
        self._records: dict[str, T] = {}
        self._resolvers: list[Callable[[str], T | None]] = []
        self._also: list[str] = []
        for r in records:
            self.register(r)

    # ----------------------------------------------------------- extension
    def register(self, record: T, *, replace: bool = False) -> T:
        """Add ``record`` under ``record.name`` (lower case) and return it.

        Raises:
            FdivError: an empty name, one holding ``=``, ``,`` or whitespace,
                or a name already registered (unless ``replace``).
        """
        name = getattr(record, "name", None)
        if not isinstance(name, str) or not name or name != name.lower() or _FORBIDDEN & set(name):
            raise FdivError(f"{self.field}: a registered name must be a non-empty lower-case word without "
                            f"'=', ',' or spaces, got {name!r}")
        if name in self._records and not replace:
            raise FdivError(f"{self.field}: {name!r} is already registered (pass replace=True to replace it)")
        self._records[name] = record
        return record

    def unregister(self, name: str) -> T:
        """Remove and return the record registered as ``name`` (a miss is the lookup error)."""
        record = self[name]
        del self._records[name]
        return record

    def add_resolver(self, resolver: Callable[[str], T | None], description: str = "") -> Callable[[str], T | None]:
        """Add ``resolver(name) -> record or None``, asked (in order) for names the registry does not hold.

        A resolver answers a whole namespace (gymnasium's ids, say): it returns
        ``None`` for a name that is not its, or raises :class:`FdivError` for
        one that is but is wrong.  ``description`` says what it answers, for
        the miss message (``gymnasium toy-text ids``).  Returns the resolver.
        """
        self._resolvers.append(resolver)
        if description:
            self._also.append(description)
        return resolver

    # -------------------------------------------------------------- lookup
    def lookup(self, name: str) -> T:
        """The record for ``name`` (stripped, lower case), else the first resolver's answer.

        A name within typing distance of a registered one is taken for a typo
        before any resolver is asked.

        Raises:
            UnknownName: ``FIELD: unknown WHAT 'NAME' (did you mean 'X'?) (known: ...)``.
        """
        if not isinstance(name, str):
            raise self._miss(name)
        key = name.strip().lower()
        if key in self._records:
            return self._records[key]
        guess = did_you_mean(key, self._records) if key else None
        if guess is None:
            for resolver in self._resolvers:
                found = resolver(name.strip())
                if found is not None:
                    return found
        raise self._miss(name, guess)

    def __getitem__(self, name: str) -> T:
        if name in self._records:
            return self._records[name]
        raise self._miss(name, did_you_mean(str(name), self._records))

    def __contains__(self, name: object) -> bool:
        return name in self._records

    def __iter__(self) -> Iterator[str]:
        return iter(self._records)

    def __len__(self) -> int:
        return len(self._records)

    def names(self) -> tuple[str, ...]:
        """The registered names, in registration order."""
        return tuple(self._records)

    def __repr__(self) -> str:
        return f"Registry({self.what}: {', '.join(self._records)})"

    def _miss(self, name: Any, guess: str | None = None) -> UnknownName:
        hint = f" (did you mean {guess!r}?)" if guess else ""
        shown = repr(name)[:200]
        also = "".join(f"; {a}" for a in self._also)
        return UnknownName(f"{self.field}: unknown {self.what} {shown}{hint} (known: {', '.join(self._records)}{also})")


def check_options(field_of: str, given: Iterable[str], allowed: Iterable[str],
                  shown: Iterable[str] | None = None) -> None:
    """Refuse an option a record does not take: ``OPTION: does not apply to FIELD_OF (options: ...)``.

    Args:
        field_of: what takes the options, as the message says it (``dre``, ``bandit problems``).
        given: the option names passed.
        allowed: the option names accepted.
        shown: the names the message lists (default: ``allowed``).
    """
    allowed = tuple(allowed)
    listed = tuple(allowed if shown is None else shown)
    for k in given:
        if k not in allowed:
            guess = did_you_mean(k, listed)
            hint = f" (did you mean {guess!r}?)" if guess else ""
            raise FdivError(f"{k}: does not apply to {field_of}{hint} (options: {', '.join(listed) or 'none'})")
