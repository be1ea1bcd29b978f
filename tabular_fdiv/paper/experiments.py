"""Small experiments behind the paper's illustrative figures, computed, not drawn by hand.

* :func:`steering_fits`: the introduction's and section 5's cartoon as a real
  computation: a bimodal expert steering distribution (left or right of an
  obstacle) on a fine grid of angles, and the unimodal Gaussian learner (fixed
  width) that minimises each divergence; KL puts it between the modes, on the
  obstacle; RKL on one mode; JS in between depending on the width.
* :func:`dagger_counterexample`: the appendix's track example as an MDP where
  DAgger's TV surrogate (the upper bound ``T E_{s ~ rho_pi} TV(pi*(.|s), pi(.|s))``)
  prefers a learner that leaves the track at once and imitates perfectly off
  it, while trajectory reverse KL prefers the one that stays on the track; every
  objective per learner: DAgger's log-loss, the surrogate, exact trajectory TV and RKL.
* :func:`dagger_search`: the wobbles of the staying learner for which DAgger's own
  log-loss prefers the learner that leaves too (a narrow window); the claim's verdict over its readings is
  :func:`~tabular_fdiv.paper.studies.dagger_study`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np
from scipy.optimize import brentq, minimize_scalar
from scipy.special import xlogy

from ..divergences import DIVERGENCES, get_divergence
from ..mdp import FiniteMDP
from ..occupancy import state_distribution
from ..trajectory import dp_divergence

__all__ = ["SteeringFit", "steering_fits", "DaggerExample", "dagger_counterexample", "DaggerSearch", "dagger_search",
           "DAGGER_OBJECTIVES", "describe"]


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
        dagger_tv: ``{name: T E_{s ~ rho_pi} TV(pi*(.|s), pi(.|s))}``, the TV surrogate of DAgger's objective.
        dagger_kl: ``{name: E_{s ~ rho_pi} KL(pi*(.|s) || pi(.|s))}``, DAgger's log-loss less the expert's entropy.
        rkl: ``{name: trajectory reverse KL}``; tv: ``{name: trajectory TV}`` (exact, by enumeration);
        off_track: ``{name: average mass off the track}``.
        log_loss: ``{name: E_{s ~ rho_pi} E_{a ~ pi*(.|s)} [-log pi(a|s)]}``, the expected negative
            log-likelihood of the expert's actions under the learner's own state distribution: the
            quantity DAgger minimises.
        params: the keyword arguments of :func:`dagger_counterexample` that built it.
    """

    mdp: FiniteMDP
    expert: np.ndarray
    learners: dict[str, np.ndarray]
    dagger_tv: dict[str, float]
    dagger_kl: dict[str, float]
    rkl: dict[str, float]
    tv: dict[str, float]
    off_track: dict[str, float]
    log_loss: dict[str, float] = field(default_factory=dict)
    params: dict[str, float] = field(default_factory=dict)

    def objectives(self) -> dict[str, dict[str, float]]:
        """``{objective: {learner: value}}`` for :data:`DAGGER_OBJECTIVES`."""
        return {"log_loss": self.log_loss, "surrogate_tv": self.dagger_tv, "trajectory_tv": self.tv,
                "trajectory_rkl": self.rkl}

    def prefers_leaving(self) -> dict[str, bool | None]:
        """``{objective: whether it is smaller for the learner that leaves than for the one that stays}``, by the
        exact margin (:func:`~tabular_fdiv.margins.less`: ``None`` where the two learners tie)."""
        from ..margins import less

        return {k: less(v["leaves"], v["stays"]) for k, v in self.objectives().items()}


#: The objectives compared in the DAgger counterexample: DAgger's log-loss, its TV surrogate ``T E[TV]``,
#: the exact trajectory TV and the trajectory reverse KL.
DAGGER_OBJECTIVES = ("log_loss", "surrogate_tv", "trajectory_tv", "trajectory_rkl")


def _track(length: int, horizon: int, expert_drift: float, expert_wobble: float, learner_drift: float,
           sloppy_wobble: float) -> tuple[FiniteMDP, np.ndarray, dict[str, np.ndarray]]:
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
    return mdp, expert, {"leaves": leaves, "stays": stays}


def _log_loss(mdp: FiniteMDP, expert: np.ndarray, pi: np.ndarray) -> float:
    """``E_{s ~ rho_pi} E_{a ~ pi*(.|s)} [-log pi(a|s)]`` (inf where the learner never takes an expert action)."""
    rho = state_distribution(mdp, pi)
    nll = -np.sum(xlogy(expert, pi), axis=-1)
    return float(np.sum(np.where(rho > 0, rho * np.where(rho > 0, nll, 0.0), 0.0)))


def dagger_counterexample(length: int = 4, horizon: int = 8, expert_drift: float = 1e-3, expert_wobble: float = 0.1,
                          learner_drift: float = 0.99, sloppy_wobble: float = 0.5) -> DaggerExample:
    """A track the expert stays on, an off-track lane, and two learners.

    Actions: ``stay`` and ``wobble`` move along the current lane, ``drift``
    switches lanes.  The expert stays (wobbles with probability
    ``expert_wobble``) and drifts with the tiny probability ``expert_drift``,
    on the track and off it.  Learner "leaves" drifts off at the first state
    with probability ``learner_drift`` and then imitates the expert perfectly;
    learner "stays" never leaves more often than the expert but wobbles with
    probability ``sloppy_wobble`` on the track.  DAgger's TV surrogate, which pays at most 1
    per visited state, prefers "leaves"; trajectory reverse KL, which pays
    ``log(pi / pi*)`` for the rare drift, prefers "stays".  At the default wobble
    DAgger's own log-loss and the exact trajectory TV prefer "stays" too;
    :func:`dagger_search` finds the wobbles where the log-loss prefers "leaves".
    """
    params = {"length": length, "horizon": horizon, "expert_drift": expert_drift, "expert_wobble": expert_wobble,
              "learner_drift": learner_drift, "sloppy_wobble": sloppy_wobble}
    mdp, expert, learners = _track(length, horizon, expert_drift, expert_wobble, learner_drift, sloppy_wobble)
    kl, tvd = DIVERGENCES["kl"], DIVERGENCES["tv"]
    dtv, dkl, rkl, tv, off, nll = {}, {}, {}, {}, {}, {}
    from ..occupancy import enumerate_trajectories

    for name, pi in learners.items():
        rho = state_distribution(mdp, pi)
        dtv[name] = float(horizon * np.sum(rho * tvd(expert, pi, axis=-1)))
        dkl[name] = float(np.sum(rho * kl(expert, pi, axis=-1)))
        rkl[name] = float(dp_divergence(mdp, expert, pi, "rkl"))
        t = enumerate_trajectories(mdp, np.stack([expert, pi]))
        tv[name] = float(tvd(t.prob[0], t.prob[1]))
        off[name] = float(rho[length:].sum())
        nll[name] = _log_loss(mdp, expert, pi)
    return DaggerExample(mdp, expert, learners, dtv, dkl, rkl, tv, off, nll, params)


@dataclass(frozen=True)
class DaggerSearch:
    """Where, over the staying learner's wobble, DAgger's log-loss prefers the learner that leaves.

    Attributes:
        wobbles: the scanned wobbles (``sloppy_wobble``), shape (K,).
        log_loss_gap: ``log_loss(leaves) - log_loss(stays)`` on the scan (negative: prefers leaving).
        rkl_gap: ``rkl(leaves) - rkl(stays)`` on the scan (positive: RKL prefers staying).
        window: ``(lo, hi)``, the wobbles (edges by root finding) where the log-loss prefers leaving
            while trajectory RKL prefers staying, or ``None`` when there are none.
        example: the instance at the window's midpoint (every objective), or ``None``.
    """

    wobbles: np.ndarray
    log_loss_gap: np.ndarray
    rkl_gap: np.ndarray
    window: tuple[float, float] | None
    example: DaggerExample | None

    @property
    def wobble(self) -> float | None:
        """The found instance's wobble (the window's midpoint)."""
        return None if self.window is None else 0.5 * (self.window[0] + self.window[1])


def dagger_search(step: float = 1e-3, **params: float) -> DaggerSearch:
    """Scan the staying learner's wobble over (0, 1 - expert_drift) for a log-loss counterexample.

    The learner that leaves does not depend on the wobble; the one that stays pays more log-loss and
    more reverse KL as it wobbles more.  The log-loss prefers leaving above one wobble, trajectory RKL
    prefers staying below another; where the first lies below the second, the window between them
    (edges by ``scipy.optimize.brentq`` between scan points) holds the instances where DAgger's own
    objective prefers the learner that leaves while reverse KL penalises it.  ``params`` are the other
    keyword arguments of :func:`dagger_counterexample`.
    """
    base: dict[str, Any] = {"length": 4, "horizon": 8, "expert_drift": 1e-3, "expert_wobble": 0.1,
                            "learner_drift": 0.99} | params
    base.pop("sloppy_wobble", None)
    d = base["expert_drift"]
    wobbles = np.round(np.arange(step, 1.0 - d - step / 2, step), 12)

    def gaps(w: float) -> tuple[float, float]:
        mdp, expert, learners = _track(sloppy_wobble=float(w), **base)
        ll = {k: _log_loss(mdp, expert, pi) for k, pi in learners.items()}
        rk = {k: float(dp_divergence(mdp, expert, pi, "rkl")) for k, pi in learners.items()}
        return ll["leaves"] - ll["stays"], rk["leaves"] - rk["stays"]

    g = np.array([gaps(w) for w in wobbles])
    good = (g[:, 0] < 0) & (g[:, 1] > 0)
    window = example = None
    if good.any():
        idx = np.flatnonzero(good)
        i, j = int(idx[0]), int(idx[-1])

        def edge(k: int, col: int, a: int, b: int) -> float:
            if a < 0 or b >= wobbles.size:
                return float(wobbles[k])
            return float(brentq(lambda w: gaps(w)[col], wobbles[a], wobbles[b], xtol=1e-14))

        lo = edge(i, 0 if g[i - 1, 0] >= 0 else 1, i - 1, i) if i > 0 else float(wobbles[i])
        hi = edge(j, 1 if g[j + 1, 1] <= 0 else 0, j, j + 1) if j + 1 < wobbles.size else float(wobbles[j])
        window = (lo, hi)
        example = dagger_counterexample(**base, sloppy_wobble=0.5 * (lo + hi))
    return DaggerSearch(wobbles, g[:, 0], g[:, 1], window, example)


def describe(ex: DaggerExample) -> dict[str, Any]:
    """Plain numbers for reports: every objective per learner, and which ones prefer leaving."""
    return {"dagger_tv": ex.dagger_tv, "dagger_kl": ex.dagger_kl, "log_loss": ex.log_loss, "rkl": ex.rkl,
            "tv": ex.tv, "off_track": ex.off_track, "prefers_leaving": ex.prefers_leaving(), "params": ex.params}
