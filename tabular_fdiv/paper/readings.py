"""Readings as data: a claim evaluated under every reading of the choices the paper leaves open.

A *reading* fixes each open choice (noise model, mapping, layout, horizon, estimator box, statistic, seeds,
...); a study evaluates the claim at every reading of its declared space (or a declared sample of a large
one) and records one :class:`Outcome` per reading: whether the claim holds there (``None``: not decided,
e.g. a quick run too short to tell) and what was measured.  :func:`verdict` turns the outcomes into the
claim's verdict, computed and never typed:

* ``holds``: it holds under every reading;
* ``holds under the default reading``: under the default and some others, not all;
* ``partly``: not under the default, under some other;
* ``does not hold``: under none;
* ``undecided (tie)``: the default reading is a tie and no reading holds;
* ``undecided``: the default reading was not decided and no reading decides it either way (a quick run
  too short to tell, sampled intervals that reach across their margins).

with ``readings: {"total", "holds", "decided", "ties"}`` and the list of readings under which it holds.

Ties: every comparison inside a rule goes through :mod:`tabular_fdiv.margins` (a declared margin, or an
interval for a sampled quantity); a rule whose comparisons come out within their margins is a *tie*
(:meth:`Outcome.of`: ``holds`` ``None``, ``tie`` ``True``).  A tie decides nothing: it is counted in
``ties``, never in ``holds``, and a claim is not "holds" while any reading is a tie.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = ["Outcome", "verdict", "VERDICTS", "reading_label", "grid"]

#: Every verdict :func:`verdict` can give.
VERDICTS = ("holds", "holds under the default reading", "partly", "does not hold", "undecided (tie)",
            "undecided")


@dataclass(frozen=True)
class Outcome:
    """The claim under one reading.

    Attributes:
        reading: the open choices and their values here, ``{"noise": "uniform", "mapping": "acb", ...}``.
        default: whether this is the study's default reading (the paper's most literal one).
        holds: whether the claim holds under it (``None``: not decided).
        measured: what was measured (numbers behind ``holds``).
        tie: whether ``holds`` is ``None`` because the rule's comparisons fell within their margins (a tie),
            rather than because the run was too short to decide.
    """

    reading: Mapping[str, Any]
    default: bool
    holds: bool | None
    measured: Mapping[str, Any] = field(default_factory=dict)
    tie: bool = False

    def __post_init__(self) -> None:
        if self.tie and self.holds is not None:
            raise ValueError("outcome: a tie has holds None")

    @classmethod
    def of(cls, reading: Mapping[str, Any], default: bool, holds: bool | None,
           measured: Mapping[str, Any] | None = None) -> "Outcome":
        """An outcome from a three-valued rule (:func:`tabular_fdiv.margins.all_of`): ``None`` is a tie."""
        return cls(reading, default, holds, dict(measured or {}), tie=holds is None)

    def to_dict(self) -> dict[str, Any]:
        return {"reading": dict(self.reading), "default": self.default, "holds": self.holds, "tie": self.tie,
                "measured": dict(self.measured)}


def reading_label(reading: Mapping[str, Any]) -> str:
    """``noise=uniform, mapping=acb`` (the reading's choices in their order)."""
    return ", ".join(f"{k}={v}" for k, v in reading.items())


def verdict(outcomes: Iterable[Outcome | Mapping[str, Any]]) -> dict[str, Any]:
    """The verdict over a claim's readings, with the counts and where it holds.

    Args:
        outcomes: :class:`Outcome` records or dicts with the same keys; exactly one is the default.

    Returns:
        ``{"verdict", "readings": {"total", "holds", "decided", "ties"}, "where": [labels of the readings
        where it holds], "ties": [labels of the tied readings], "default": label, "outcomes": [...]}``.

    Raises:
        ValueError: no outcomes, or not exactly one default reading.
    """
    outs = [o if isinstance(o, Outcome) else Outcome(o["reading"], bool(o["default"]), o["holds"],
                                                     o.get("measured", {}), bool(o.get("tie", False)))
            for o in outcomes]
    if not outs:
        raise ValueError("verdict: no readings")
    defaults = [o for o in outs if o.default]
    if len(defaults) != 1:
        raise ValueError(f"verdict: exactly one default reading is needed, got {len(defaults)}")
    d = defaults[0]
    decided = [o for o in outs if o.holds is not None]
    held = [o for o in decided if o.holds]
    tied = [o for o in outs if o.tie]
    if d.holds is None and not held and d.tie:
        v = "undecided (tie)"
    elif d.holds is None and not decided:
        v = "undecided"
    elif len(held) == len(outs):
        v = "holds"
    elif d.holds:
        v = "holds under the default reading"
    elif held:
        v = "partly"
    elif d.holds is None:
        v = "undecided"
    else:
        v = "does not hold"
    return {"verdict": v, "readings": {"total": len(outs), "holds": len(held), "decided": len(decided),
                                       "ties": len(tied)},
            "where": [reading_label(o.reading) for o in held], "ties": [reading_label(o.reading) for o in tied],
            "default": reading_label(d.reading),
            "outcomes": [o.to_dict() for o in outs]}


def grid(**choices: Sequence[Any]) -> list[dict[str, Any]]:
    """Every combination of the choices, in order (the first value of each is the default's)."""
    import itertools

    keys = list(choices)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(choices[k] for k in keys))]
