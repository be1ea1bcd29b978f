"""Both sides of a claimed relation: the :class:`Sides` every statement of :mod:`.bounds` and :mod:`.vim` returns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mdp import FiniteMDP
from ..occupancy import Trajectories, enumerate_trajectories

__all__ = ["Sides", "RTOL"]

#: Relative tolerance of every comparison: float64 sums over a few thousand terms.
RTOL = 1e-10


@dataclass(frozen=True)
class Sides:
    """Both sides of a claimed relation ``lhs REL rhs`` (arrays compare elementwise).

    Attributes:
        lhs, rhs: floats or arrays of the same shape (``inf`` allowed).
        relation: ``"<="``, ``">="`` or ``"=="``.
        applicable: ``False`` where the statement's hypotheses fail for these
            inputs (e.g. an undefined conditional); such a case is not counted.
    """

    lhs: float | np.ndarray
    rhs: float | np.ndarray
    relation: str
    applicable: bool = True

    def _gap(self) -> np.ndarray:
        """Signed amount by which the relation fails (> 0: violated), elementwise."""
        lhs = np.atleast_1d(np.asarray(self.lhs, dtype=float))
        rhs = np.atleast_1d(np.asarray(self.rhs, dtype=float))
        both_inf = np.isinf(lhs) & np.isinf(rhs) & (np.sign(lhs) == np.sign(rhs))
        with np.errstate(invalid="ignore"):
            if self.relation == "<=":
                gap = lhs - rhs
            elif self.relation == ">=":
                gap = rhs - lhs
            else:
                gap = np.abs(lhs - rhs)
        gap = np.where(both_inf, 0.0, gap)
        scale = 1.0 + np.maximum(np.where(np.isfinite(lhs), np.abs(lhs), 0), np.where(np.isfinite(rhs), np.abs(rhs), 0))
        return gap / scale

    def violation(self) -> float:
        """Largest relative violation (0 when the relation holds exactly; may be inf)."""
        return float(max(0.0, np.max(self._gap())))

    def slack(self) -> float:
        """Smallest relative slack (how far from tight; 0 for equalities that hold)."""
        return float(max(0.0, np.min(-self._gap()))) if self.relation != "==" else 0.0

    def holds(self, rtol: float = RTOL) -> bool:
        """Whether the relation holds to ``rtol`` (relative to ``1 + |side|``)."""
        return self.violation() <= rtol


def pair_trajectories(mdp: FiniteMDP, expert: np.ndarray, learner: np.ndarray,
                      traj: Trajectories | None, limit: int) -> Trajectories:
    """The trajectories of the pair (expert, learner), enumerated unless given."""
    return traj if traj is not None else enumerate_trajectories(mdp, np.stack([expert, learner]), limit=limit)
