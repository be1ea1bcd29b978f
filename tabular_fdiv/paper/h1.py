"""H1's control-noise sweep on the paper's bandit (the control-noise figure)."""

from __future__ import annotations

from collections.abc import Sequence

from ..divergences import Divergence
from ..envs import bandit
from ..evaluate import SweepResult, sweep_eps

__all__ = ["sweep_bandit"]


def sweep_bandit(eps: Sequence[float], *, divergences: str | Sequence[str | Divergence] | None = None,
                 noise: str = "uniform", level: str = "state_action") -> SweepResult:
    """Each divergence of A, B and M for every eps0 in ``eps``."""
    return sweep_eps(bandit(noise=noise), eps, divergences=divergences, level=level)
