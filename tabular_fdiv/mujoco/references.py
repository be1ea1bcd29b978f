"""A task's expert and random returns for the reports, wherever the logs keep them, and the readings' margin.

Compare, the ablation and the sweep judge a run against its task's expert - random range (the convergence
tolerance, :data:`~tabular_fdiv.mujoco.runlogs.CONVERGENCE_SLOPE_FRACTION`; the readings' margin,
:data:`~tabular_fdiv.mujoco.runlogs.RESULT_MARGIN_SHARE`).  :func:`task_references` finds the range in this
order: the ``<task>/expert/expert.json`` of the run's own results directory; else that of another results
directory given (the ablation's baseline); else the run's ``convergence.json``, where the sweep recorded
the references it used (``expert_return`` and ``random_return`` from now on; older checks only the
tolerance and its fraction, so ``|expert - random| = tolerance_per_100k / fraction``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

from tabular_fdiv import inputs
from tabular_fdiv.errors import FdivError
from tabular_fdiv.margins import Margin
from tabular_fdiv.mujoco.runlogs import (CONFIG_MAX_BYTES, RESULT_MARGIN_SHARE, expert_summary, load_config,
                                         read_log_text)

__all__ = ["TaskReference", "task_references", "result_margin", "CONVERGENCE_LOG", "NO_REFERENCE"]

#: Each run's last convergence check in a sweep ``--until-converged`` (written by
#: :func:`~tabular_fdiv.mujoco.ray_sweep.run_until_converged`).
CONVERGENCE_LOG = "convergence.json"
#: A task without references: the readings' margin is 0, and the row says so.
NO_REFERENCE = "no expert reference: margin 0"


@dataclass(frozen=True)
class TaskReference:
    """A task's references.

    Attributes:
        expert_return, random_return: the expert's and a random policy's returns (``None`` where only the
            range is known: an older ``convergence.json``).
        span: ``|expert - random|``.
        source: the file it came from.
    """

    expert_return: float | None
    random_return: float | None
    span: float
    source: str

    def to_dict(self) -> dict[str, Any]:
        return {"expert_return": self.expert_return, "random_return": self.random_return, "span": self.span,
                "source": self.source}


def _number(x: Any) -> float | None:
    ok = isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
    return float(x) if ok else None


def _from_expert(doc: dict[str, Any] | None, source: str) -> TaskReference | None:
    if doc is None:
        return None
    e, r = _number(doc.get("expert_return")), _number(doc.get("random_return"))
    return None if e is None or r is None else TaskReference(e, r, abs(e - r), source)


def _from_convergence(run: Path) -> TaskReference | None:
    """The references a run's ``convergence.json`` recorded: ``expert_return`` and ``random_return`` where
    there, else ``tolerance_per_100k / fraction``; ``None`` without the file or without a reference in it."""
    p = run / CONVERGENCE_LOG
    if not os.path.lexists(p):  # a FIFO or a link to a device is refused in the read, not skipped
        return None
    try:
        doc = inputs.json_text(read_log_text(f"runs: {p}", p, CONFIG_MAX_BYTES), f"runs: {p}")
    except (OSError, ValueError) as e:
        if isinstance(e, FdivError):
            raise
        raise FdivError(f"runs: cannot read {str(p)!r}: {type(e).__name__}") from None
    if not isinstance(doc, dict):
        raise FdivError(f"runs: {p} is not a convergence check (got {type(doc).__name__})")
    full = _from_expert(doc, str(p))
    if full is not None:
        return full
    tol, frac = _number(doc.get("tolerance_per_100k")), _number(doc.get("fraction"))
    if tol is None or frac is None or tol < 0 or frac <= 0:
        return None
    return TaskReference(None, None, tol / frac, str(p))


def task_references(runs: Iterable[str | Path], others: Iterable[str | Path] = ()) -> dict[str, TaskReference]:
    """``{task: TaskReference}`` for the tasks of ``runs`` (run directories in a sweep's layout,
    ``OUT/<task>/<run>/``): the first of the run's own results directory's ``<task>/expert/expert.json``, the
    same file in one of ``others`` (results directories), or the runs' ``convergence.json`` (module text).
    Tasks with none are left out."""
    runs = sorted(Path(r) for r in runs)
    roots = [Path(o) for o in others]
    out: dict[str, TaskReference] = {}
    by_task: dict[str, list[Path]] = {}
    for run in runs:
        by_task.setdefault(load_config(run)["env"], []).append(run)
    for task, rs in by_task.items():
        folder = rs[0].parent.name  # the task's folder (check_folders: its config's env)
        own = list(dict.fromkeys(r.parent.parent for r in rs))
        ref = next((x for root in own + roots if (x := _from_expert(expert_summary([root], folder),
                                                                      str(root / folder / "expert" / "expert.json")))
                    is not None), None)
        if ref is None:
            ref = next((x for x in map(_from_convergence, rs) if x is not None), None)
        if ref is not None:
            out[task] = ref
    return out


def result_margin(ref: TaskReference | None, share: float = RESULT_MARGIN_SHARE) -> Margin:
    """The readings' margin for a task: ``share`` of ``|expert - random|`` (absolute, no relative part), with
    its reason; 0 without references (:data:`NO_REFERENCE`)."""
    if ref is None:
        return Margin(0.0, 0.0, NO_REFERENCE)
    return Margin(0.0, share * ref.span, f"{share:.0%} of |expert - random| = {ref.span:.4g} ({ref.source})")
