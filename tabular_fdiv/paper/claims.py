"""The paper's claims as typed records: each one its study, stage, figures, README section and verdict rule.

A :class:`PaperClaim` is one row of the claims table.  Its ``study`` returns one
:class:`~tabular_fdiv.paper.readings.Outcome` per reading and runs inside the ``stage`` of
:func:`~tabular_fdiv.paper.reproduce.run_experiments` it names (after the data it reads exists); its verdict is
:func:`~tabular_fdiv.paper.readings.verdict` over them (ties counted, never as holding).  A claim whose row is
not a verdict over readings (a tally of statements, the MuJoCo logs) gives ``row`` instead.

Adding a reproduced claim is one record: append it to :data:`tabular_fdiv.paper.rows.ROWS`, or
:func:`register` it from any module; ``fdiv reproduce`` then runs its study in its stage and prints its row;
:func:`run_claim` runs one claim alone (a claim whose study needs no other stage's data).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from ..errors import FdivError
from .readings import Outcome, verdict

__all__ = ["StudyContext", "PaperClaim", "register", "unregister", "registered", "get_claim", "run_studies",
           "claim_row", "claim_rows", "run_claim", "not_run", "where_label"]


@dataclass(frozen=True)
class StudyContext:
    """What a claim's study and row read.

    Attributes:
        data: :func:`~tabular_fdiv.paper.reproduce.run_experiments`' results so far (``data["settings"]``: the run's
            settings as a dict).
        quick: whether the run is the quick one (a study may evaluate a declared sample of its readings).
        progress: ``progress(done, total)`` inside the claim's stage, or ``None``.
    """

    data: Mapping[str, Any]
    quick: bool = False
    progress: Callable[..., None] | None = None

    @property
    def settings(self) -> Mapping[str, Any]:
        return self.data.get("settings", {})


@dataclass(frozen=True)
class PaperClaim:
    """One of the paper's claims, measured.

    Attributes:
        id: stable id (the table's first column).
        where: where the paper says it.
        paper: the paper's words (or a faithful summary).
        rule: how the verdict is decided, in words (each comparison with its margin).
        study: ``study(ctx) -> [Outcome]``, one per reading, the first default; ``None`` when ``row`` is given.
        measured: ``measured(ctx, verdict) -> str``, what was measured, for the table.
        command: the command that reproduces the numbers (``command(ctx)`` where it depends on the settings).
        stage: the stage of :data:`~tabular_fdiv.paper.reproduce.STAGES` in which ``study`` runs.
        figures: ids of the figures that show its evidence (:data:`~tabular_fdiv.paper.reproduce.FIGURE_IDS`).
        readme: the README's generated block that shows its numbers (a ``tabular_fdiv_cli.readme.SECTIONS`` name).
        row: ``row(ctx) -> dict`` with ``measured``, ``verdict``, ``readings``, ``where_holds``,
            ``default_reading`` (a row not computed over readings); ``None`` when ``study`` is given.
    """

    id: str
    where: str
    paper: str
    rule: str
    study: Callable[[StudyContext], Sequence[Outcome]] | None = None
    measured: Callable[[StudyContext, dict[str, Any]], str] | None = None
    command: str | Callable[[StudyContext], str] = ""
    stage: str = "other readings"
    figures: tuple[str, ...] = ()
    readme: str = "claims"
    row: Callable[[StudyContext], dict[str, Any]] | None = None

    def __post_init__(self) -> None:
        if not self.id or not isinstance(self.id, str):
            raise FdivError(f"claim: id must be a non-empty string, got {self.id!r}")
        if (self.study is None) == (self.row is None):
            raise FdivError(f"claim: {self.id} needs exactly one of study or row")
        if self.study is not None and self.measured is None:
            raise FdivError(f"claim: {self.id} has a study but no measured")

    def command_for(self, ctx: StudyContext) -> str:
        return self.command(ctx) if callable(self.command) else self.command

    def describe(self) -> dict[str, Any]:
        """The record's declared fields (no functions)."""
        return {"id": self.id, "where": self.where, "paper": self.paper, "rule": self.rule, "stage": self.stage,
                "figures": list(self.figures), "readme": self.readme}


_REGISTRY: dict[str, PaperClaim] = {}


def register(claim: PaperClaim, *, replace: bool = False) -> PaperClaim:
    """Add a claim to the table (after the ones registered before it); its stage must be one of the run's."""
    from .reproduce import STAGES

    if not isinstance(claim, PaperClaim):
        raise FdivError(f"claim: register takes a PaperClaim, got {type(claim).__name__}")
    stages = [name for name, _ in STAGES]
    if claim.stage not in stages:
        raise FdivError(f"stage: {claim.id} names an unknown stage {claim.stage!r} (known: {', '.join(stages)})")
    if claim.id in _REGISTRY and not replace:
        raise FdivError(f"claim: {claim.id!r} is already registered (pass replace=True to replace it)")
    _REGISTRY[claim.id] = claim
    return claim


def unregister(claim_id: str) -> None:
    """Remove a registered claim (a test's temporary one)."""
    if claim_id not in _REGISTRY:
        raise FdivError(f"claim: unknown id {claim_id!r}")
    del _REGISTRY[claim_id]


def registered() -> tuple[PaperClaim, ...]:
    """Every claim of the table, in order (the paper's rows first)."""
    from . import rows  # noqa: F401 (registers the paper's rows)

    return tuple(_REGISTRY.values())


def get_claim(claim_id: str) -> PaperClaim:
    """A registered claim by id (did-you-mean on a miss)."""
    import difflib

    claims = {c.id: c for c in registered()}
    if claim_id not in claims:
        near = difflib.get_close_matches(str(claim_id), list(claims), n=1)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise FdivError(f"claim: unknown id {claim_id!r}{hint}")
    return claims[claim_id]


def run_studies(stage: str, ctx: StudyContext, outcomes: dict[str, list[Outcome]]) -> None:
    """Run the study of every registered claim of ``stage`` into ``outcomes[id]``."""
    for c in registered():
        if c.stage == stage and c.study is not None:
            outcomes[c.id] = list(c.study(ctx))


def where_label(v: Mapping[str, Any]) -> str:
    """The readings where a claim holds, for the table (every reading, none, or the first six)."""
    where = v["where"]
    if len(where) == v["readings"]["total"]:
        return "every reading"
    if not where:
        return "none"
    return "; ".join(where[:6]) + (f"; and {len(where) - 6} more" if len(where) > 6 else "")


def not_run(why: str) -> dict[str, Any]:
    """A row's verdict fields for a claim that could not be measured (``why`` says what is missing)."""
    return {"measured": f"not run: {why}", "verdict": "not run",
            "readings": {"total": 0, "holds": 0, "decided": 0, "ties": 0}, "where_holds": "-",
            "default_reading": "-", "outcomes": []}


def claim_row(claim: PaperClaim, ctx: StudyContext, outcomes: Mapping[str, Sequence[Outcome]]) -> dict[str, Any]:
    """The claim's row: its declared fields, what was measured and the verdict computed over its readings."""
    head = {"id": claim.id, "where": claim.where, "paper": claim.paper}
    tail = {"command": claim.command_for(ctx), "rule": claim.rule, "stage": claim.stage,
            "figures": list(claim.figures), "readme": claim.readme}
    if claim.row is not None:
        body = claim.row(ctx)
        body["readings"] = {**body["readings"], "ties": body["readings"].get("ties", 0)}
        return head | body | tail
    if claim.id not in outcomes:
        raise FdivError(f"claim: {claim.id}'s study did not run (stage {claim.stage!r})")
    v = verdict(outcomes[claim.id])
    assert claim.measured is not None  # a claim without a row has a study, hence measured (__post_init__)
    return head | {"measured": claim.measured(ctx, v), "verdict": v["verdict"], "readings": v["readings"],
                   "where_holds": where_label(v), "ties": v["ties"], "default_reading": v["default"],
                   "outcomes": v["outcomes"]} | tail


def claim_rows(ctx: StudyContext, outcomes: Mapping[str, Sequence[Outcome]],
               ids: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Every registered claim's row (or those of ``ids``), in order."""
    return [claim_row(c, ctx, outcomes) for c in registered() if ids is None or c.id in ids]


def run_claim(claim_id: str, settings: Any = None, *, quick: bool = True) -> dict[str, Any]:
    """One claim alone: its study (or row) on ``settings`` (default: the quick ones) and its row.

    Only for a claim that reads no other stage's data (a new claim's own experiment, the cartoon claims, the
    appendix studies); the others need :func:`~tabular_fdiv.paper.reproduce.run_experiments`.
    """
    from .reproduce import Settings

    claim = get_claim(claim_id)
    s = settings if settings is not None else (Settings.quick() if quick else Settings())
    ctx = StudyContext({"settings": asdict(s)}, quick=quick)
    outs = {} if claim.study is None else {claim.id: list(claim.study(ctx))}
    return claim_row(claim, ctx, outs)

