"""Small experiments behind the paper's illustrative figures, computed, not drawn by hand.

* :func:`steering_fits`: the introduction's and section 5's cartoon as a real
  computation: a bimodal expert steering distribution (left or right of an
  obstacle) on a fine grid of angles, and the unimodal Gaussian learner (fixed
  width) that minimises each divergence; KL puts it between the modes, on the
  obstacle; RKL on one mode; JS in between depending on the width.
* :func:`dagger_counterexample`: the appendix's track example as an MDP where
  DAgger's objective (the TV upper bound ``T E_{s ~ rho_pi} TV(pi*(.|s), pi(.|s))``)
  prefers a learner that leaves the track at once and imitates perfectly off
  it, while trajectory reverse KL prefers the one that stays on the track.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from ..divergences import DIVERGENCES, get_divergence
from ..mdp import FiniteMDP
from ..occupancy import state_distribution
from ..trajectory import dp_divergence

__all__ = ["SteeringFit", "steering_fits", "DaggerExample", "dagger_counterexample", "describe"]


@dataclass(frozen=True)
class SteeringFit:
    """Expert and fitted learners over steering angles.

    Attributes:
        angle: the grid of angles (radians), shape (K,).
        expert: the expert's probabilities on the grid.
        learners: ``{key: learner probabilities}`` at each divergence's optimum.
        means: ``{key: optimal learner mean}``; width: the learner's fixed width.
        obstacle: the half-width of the obstacle around angle 0.
        crash: ``{key: learner probability of steering into the obstacle}``.
    """

    angle: np.ndarray
    expert: np.ndarray
    learners: dict[str, np.ndarray]
    means: dict[str, float]
    width: float
    obstacle: float
    crash: dict[str, float]


def _gauss(x: np.ndarray, mu: float, sd: float) -> np.ndarray:
    w = np.exp(-0.5 * ((x - mu) / sd) ** 2)
    return w / w.sum()


def steering_fits(divergences: tuple[str, ...] = ("rkl", "js", "kl"), *, modes: float = 0.6, spread: float = 0.15,
                  width: float = 0.35, obstacle: float = 0.2, points: int = 1201) -> SteeringFit:
    """Fit a fixed-width Gaussian learner to a two-mode expert by each divergence (grid, then refinement).

    The expert steers to ``-modes`` or ``+modes`` (radians) with probability 1/2,
    each mode a Gaussian of ``spread``; the learner is a Gaussian of ``width``
    whose mean is chosen to minimise ``D_f(expert, learner)`` over the grid of
    ``points`` angles in [-pi/2, pi/2] (exact sums over the grid).
    """
    x = np.linspace(-math.pi / 2, math.pi / 2, int(points))
    expert = 0.5 * _gauss(x, -modes, spread) + 0.5 * _gauss(x, modes, spread)
    learners, means, crash = {}, {}, {}
    for key in divergences:
        d = get_divergence(key)
        objective = lambda mu: float(d(expert, _gauss(x, mu, width)))  # noqa: E731
        grid = np.linspace(-1.2 * modes, 1.2 * modes, 241)
        vals = np.array([objective(m) for m in grid])
        i = int(np.argmin(vals))
        res = minimize_scalar(objective, bounds=(grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]),
                              method="bounded", options={"xatol": 1e-9})
        mu = float(res.x)
        if mu < 0 and objective(-mu) <= objective(mu) + 1e-15:  # the two modes tie: report the right one
            mu = -mu
        means[d.key] = mu
        learners[d.key] = _gauss(x, mu, width)
        crash[d.key] = float(learners[d.key][np.abs(x) < obstacle].sum())
    return SteeringFit(x, expert, learners, means, width, obstacle, crash)


@dataclass(frozen=True)
class DaggerExample:
    """The track MDP and the two learners of the DAgger counterexample.

    Attributes:
        mdp: the MDP (states ``track0..``, ``off0..``; actions ``stay``, ``wobble``, ``drift``).
        expert: ``pi*[s, a]``; learners: ``{"leaves": ..., "stays": ...}``.
        dagger_tv: ``{name: T E_{s ~ rho_pi} TV(pi*(.|s), pi(.|s))}``, the DAgger (TV) objective.
        dagger_kl: ``{name: E_{s ~ rho_pi} KL(pi*(.|s) || pi(.|s))}``, DAgger's log-loss form.
        rkl: ``{name: trajectory reverse KL}``; tv: ``{name: trajectory TV}``;
        off_track: ``{name: average mass off the track}``.
    """

    mdp: FiniteMDP
    expert: np.ndarray
    learners: dict[str, np.ndarray]
    dagger_tv: dict[str, float]
    dagger_kl: dict[str, float]
    rkl: dict[str, float]
    tv: dict[str, float]
    off_track: dict[str, float]


def dagger_counterexample(length: int = 4, horizon: int = 8, expert_drift: float = 1e-3, expert_wobble: float = 0.1,
                          learner_drift: float = 0.99, sloppy_wobble: float = 0.5) -> DaggerExample:
    """A track the expert stays on, an off-track lane, and two learners.

    Actions: ``stay`` and ``wobble`` move along the current lane, ``drift``
    switches lanes.  The expert stays (wobbles with probability
    ``expert_wobble``) and drifts with the tiny probability ``expert_drift``,
    on the track and off it.  Learner "leaves" drifts off at the first state
    with probability ``learner_drift`` and then imitates the expert perfectly;
    learner "stays" never leaves more often than the expert but wobbles with
    probability ``sloppy_wobble``.  DAgger's TV objective, which pays at most 1
    per visited state, prefers "leaves"; trajectory reverse KL, which pays
    ``log(pi / pi*)`` for the rare drift, prefers "stays".
    """
    S, A = 2 * length, 3
    P = np.zeros((S, A, S))
    for i in range(length):
        on, off = i, length + i
        nxt = min(i + 1, length - 1)
        for a in (0, 1):
            P[on, a, nxt] = 1.0
            P[off, a, length + nxt] = 1.0
        P[on, 2, length + nxt] = 1.0
        P[off, 2, nxt] = 1.0
    rho0 = np.zeros(S)
    rho0[0] = 1.0
    labels = tuple(f"track{i}" for i in range(length)) + tuple(f"off{i}" for i in range(length))
    mdp = FiniteMDP(P, rho0, horizon, states=labels, actions=("stay", "wobble", "drift"), name="dagger-track")
    expert = np.tile([1 - expert_wobble - expert_drift, expert_wobble, expert_drift], (S, 1))
    leaves = expert.copy()
    rest = (1 - learner_drift) / 2
    leaves[0] = [rest, rest, learner_drift]
    stays = expert.copy()
    stays[:length] = [1 - sloppy_wobble - expert_drift, sloppy_wobble, expert_drift]
    learners = {"leaves": leaves, "stays": stays}
    kl, tvd = DIVERGENCES["kl"], DIVERGENCES["tv"]
    dtv, dkl, rkl, tv, off = {}, {}, {}, {}, {}
    from ..occupancy import enumerate_trajectories

    for name, pi in learners.items():
        rho = state_distribution(mdp, pi)
        dtv[name] = float(horizon * np.sum(rho * tvd(expert, pi, axis=-1)))
        dkl[name] = float(np.sum(rho * kl(expert, pi, axis=-1)))
        rkl[name] = float(dp_divergence(mdp, expert, pi, "rkl"))
        t = enumerate_trajectories(mdp, np.stack([expert, pi]))
        tv[name] = float(tvd(t.prob[0], t.prob[1]))
        off[name] = float(rho[length:].sum())
    return DaggerExample(mdp, expert, learners, dtv, dkl, rkl, tv, off)


def describe(ex: DaggerExample) -> dict[str, Any]:
    """Plain numbers for reports."""
    return {"dagger_tv": ex.dagger_tv, "dagger_kl": ex.dagger_kl, "rkl": ex.rkl, "tv": ex.tv,
            "off_track": ex.off_track}
