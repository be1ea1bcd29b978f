"""Comparisons with a declared margin: the one helper every verdict compares through.

A verdict that reads ``a < b`` on two floats turns rounding into a conclusion (two fits that crash
alike, 0.31177033045 against 0.31177033045 + 1e-16, are not "RKL below KL").  Every comparison inside
a verdict goes through :func:`compare` (two exact quantities, a declared relative and absolute
margin) or :func:`compare_interval` (a sampled difference, its interval against zero), and answers
one of :data:`ORDERS`: ``less``, ``greater`` or ``tie``.  A tie decides nothing: a rule built from
comparisons is three-valued (:func:`all_of`, :func:`any_of`, :func:`negate`; ``None`` for a tie) and a
reading whose rule comes out ``None`` is counted as a tie, never as holding or failing.

Default margins (:data:`EXACT`): relative ``1e-9`` of the larger magnitude, no absolute floor, for exact
quantities; a sampled quantity is compared by its 95% interval (the caller computes it).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
import math
from typing import Any

__all__ = ["ORDERS", "Margin", "EXACT", "Comparison", "compare", "compare_interval", "less", "greater", "all_of",
           "any_of", "negate", "argmin", "RTOL"]

#: The three answers of a comparison.
ORDERS = ("less", "greater", "tie")

#: The default relative margin of exact quantities.
RTOL = 1e-9


@dataclass(frozen=True)
class Margin:
    """A declared margin: ``a`` and ``b`` tie when ``|a - b| <= max(rel * max(|a|, |b|), abs)``.

    Attributes:
        rel: relative margin (of the larger magnitude), >= 0.
        abs: absolute margin, >= 0 (a floor for quantities near 0).
        why: what the margin stands for (shown in reports), e.g. ``"exact: rounding"``.
    """

    rel: float = RTOL
    abs: float = 0.0
    why: str = "exact quantity: relative 1e-9"

    def __post_init__(self) -> None:
        for name in ("rel", "abs"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 0 or math.isinf(v):
                raise ValueError(f"margin: {name} must be a finite number >= 0, got {v!r}")

    def width(self, a: float, b: float) -> float:
        """The half-width of the tie band around ``a`` and ``b``."""
        big = max(abs(a), abs(b))
        return max(self.rel * big if math.isfinite(big) else 0.0, self.abs)

    def to_dict(self) -> dict[str, Any]:
        return {"rel": self.rel, "abs": self.abs, "why": self.why}


#: The default margin of exact quantities.
EXACT = Margin()


@dataclass(frozen=True)
class Comparison:
    """``a`` against ``b`` under a margin: ``order`` is ``less``, ``greater`` or ``tie``.

    Attributes:
        a, b: the two quantities (for an interval comparison ``a`` is the point value, ``b`` the reference).
        order: one of :data:`ORDERS`.
        margin: the margin's description (or the interval).
    """

    a: float
    b: float
    order: str
    margin: str

    @property
    def tie(self) -> bool:
        return self.order == "tie"

    def means(self, order: str) -> bool | None:
        """Whether the comparison came out ``order`` (``less`` or ``greater``); ``None`` for a tie."""
        return None if self.tie else self.order == order

    def to_dict(self) -> dict[str, Any]:
        return {"a": self.a, "b": self.b, "order": self.order, "margin": self.margin}


def compare(a: float, b: float, margin: Margin = EXACT) -> Comparison:
    """``a`` against ``b`` (exact quantities): ``tie`` within ``margin``, else ``less`` or ``greater``.

    Infinities: equal infinities tie; an infinity against a finite number is ordered.  ``nan`` is refused
    (a verdict must never rest on it).
    """
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b):
        raise ValueError(f"compare: nan is not comparable (got {a!r}, {b!r})")
    if a == b:
        return Comparison(a, b, "tie", margin.why)
    if math.isinf(a) or math.isinf(b):
        return Comparison(a, b, "less" if a < b else "greater", margin.why)
    if abs(a - b) <= margin.width(a, b):
        return Comparison(a, b, "tie", margin.why)
    return Comparison(a, b, "less" if a < b else "greater", margin.why)


def compare_interval(interval: Sequence[float], reference: float = 0.0, *, value: float | None = None,
                     level: float = 0.95) -> Comparison:
    """A sampled quantity against ``reference`` by its interval: ``less`` when the whole interval lies below,
    ``greater`` when it lies above, ``tie`` when it contains ``reference`` (the default: a 95% interval)."""
    lo, hi = (float(x) for x in interval)
    if math.isnan(lo) or math.isnan(hi) or lo > hi:
        raise ValueError(f"compare_interval: need lo <= hi, got {interval!r}")
    ref = float(reference)
    order = "less" if hi < ref else ("greater" if lo > ref else "tie")
    mid = 0.5 * (lo + hi) if value is None else float(value)
    return Comparison(mid, ref, order, f"{level:.0%} interval [{lo:.6g}, {hi:.6g}]")


def less(a: float, b: float, margin: Margin = EXACT) -> bool | None:
    """``a < b`` beyond the margin: ``True``, ``False`` (``a > b`` beyond it), or ``None`` (a tie)."""
    return compare(a, b, margin).means("less")


def greater(a: float, b: float, margin: Margin = EXACT) -> bool | None:
    """``a > b`` beyond the margin: ``True``, ``False``, or ``None`` (a tie)."""
    return compare(a, b, margin).means("greater")


def all_of(conditions: Iterable[bool | None]) -> bool | None:
    """Three-valued AND: ``False`` if any is ``False``, else ``None`` if any is a tie, else ``True``."""
    vals = list(conditions)
    if any(v is False for v in vals):
        return False
    return None if any(v is None for v in vals) else True


def any_of(conditions: Iterable[bool | None]) -> bool | None:
    """Three-valued OR: ``True`` if any is ``True``, else ``None`` if any is a tie, else ``False``."""
    vals = list(conditions)
    if any(v is True for v in vals):
        return True
    return None if any(v is None for v in vals) else False


def negate(x: bool | None) -> bool | None:
    """Three-valued NOT (a tie stays a tie)."""
    return None if x is None else not x


def argmin(values: Iterable[float], margin: Margin = EXACT) -> tuple[int, ...]:
    """The indices tied for the least value under the margin (one index when the minimum is strict)."""
    vals = [float(v) for v in values]
    if not vals:
        raise ValueError("argmin: no values")
    best = min(vals)
    return tuple(i for i, v in enumerate(vals) if compare(v, best, margin).order != "greater")
