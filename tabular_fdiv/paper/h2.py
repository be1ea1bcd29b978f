"""H2 (section 6.1): sample estimates against the truth for every policy of a class.

The estimators themselves are general (:mod:`tabular_fdiv.estimation`); this is
the paper's experiment over them and its statistics (relative bias, the
normalised axes of the true-against-estimated figure).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
import math
from typing import Any

import numpy as np

from ..divergences import get_divergence, parse_divergences
from ..errors import FdivError
from ..estimation import check_positive, get_estimator, sample_counts, state_action_features
from ..occupancy import state_action_distribution
from ..problem import Problem
from ..resources import FLOAT, require

__all__ = ["H2Result", "h2_experiment", "h2_summary", "normalise", "extended_mean", "f_at_one"]


@dataclass(frozen=True)
class H2Result:
    """True against estimated divergence for every policy of a class.

    Attributes:
        names: the policies evaluated (a sample of the class if it is large).
        divergences: the keys.
        true: ``{key: true state-action divergence[n]}``.
        estimates: ``{key: estimates[n, R]}``.
        preferred: ``{key: indices of the preferred policies}``: those with an
            estimate in the lowest ``percentile`` % of all estimates.
        samples, repeats, estimator, mode, seed, percentile: the settings.
    """

    names: tuple[str, ...]
    divergences: tuple[str, ...]
    true: dict[str, np.ndarray]
    estimates: dict[str, np.ndarray]
    preferred: dict[str, np.ndarray]
    samples: int
    repeats: int
    estimator: str
    mode: str
    seed: int
    percentile: float

    def mean(self, key: str) -> np.ndarray:
        """Mean estimate per policy (``inf`` if any repetition is infinite; ``-inf`` wins over ``inf``)."""
        return extended_mean(self.estimates[key], axis=1)

    def std(self, key: str) -> np.ndarray:
        """Standard deviation of the estimates per policy (0 where they are all infinite)."""
        e = self.estimates[key]
        finite = np.isfinite(e).all(axis=1)
        out = np.full(e.shape[0], math.inf)
        out[finite] = e[finite].std(axis=1, ddof=1) if e.shape[1] > 1 else 0.0
        out[np.isinf(e).all(axis=1)] = 0.0
        return out

    def to_dict(self) -> dict[str, Any]:
        """``{"samples", "repeats", "estimator", "mode", "seed", "n_policies", "results": [{"policy",
        "divergence", "true", "estimate_mean", "estimate_std", "true_normalised", "estimate_normalised"}],
        "preferred": {key: [policy]}, "summary": {key: {...}}}``; normalised values are
        ``(x - f(1)) / max(x - f(1))`` over the finite values (the H2 figure's axes)."""
        results = []
        for key in self.divergences:
            mean, std, f1 = self.mean(key), self.std(key), f_at_one(key)
            tn, en = normalise(self.true[key] - f1), normalise(mean - f1)
            for i, name in enumerate(self.names):
                results.append({"policy": name, "divergence": key, "true": float(self.true[key][i]),
                                "estimate_mean": float(mean[i]), "estimate_std": float(std[i]),
                                "true_normalised": float(tn[i]), "estimate_normalised": float(en[i])})
        return {"samples": self.samples, "repeats": self.repeats, "estimator": self.estimator, "mode": self.mode,
                "seed": self.seed, "n_policies": len(self.names), "results": results,
                "preferred": {k: [self.names[i] for i in v] for k, v in self.preferred.items()},
                "summary": h2_summary(self)}

    def relative_bias(self, key: str) -> np.ndarray:
        """``(mean estimate - truth) / (truth - f(1))`` per policy (negative: underestimation).

        Relative to the divergence above its least value ``f(1)`` (``D_f >= f(1)``
        with equality iff ``p = q``): ``f(1) = 0`` for every row but ``gan``,
        whose ``D_gan = js - log 4`` is negative, so that dividing by the truth
        itself flips the sign and (the old rule, ``truth > 0`` only) left no
        policy at all.  Every entry is defined, by its limit, never ``nan``:

        * infinite truth: 0 for an infinite estimate (both right), -1 for a
          finite one (0 % of the truth);
        * infinite estimate of a finite truth: ``+inf``; an estimate of ``-inf``
          (no feasible estimator): ``-inf``;
        * truth at its minimum ``f(1)`` (the policy is the expert): 0 for an
          exact estimate, ``+inf`` / ``-inf`` for one above / below.
        """
        f1 = f_at_one(key)
        t = np.maximum(np.asarray(self.true[key], dtype=float) - f1, 0.0)  # >= 0; rounding can dip below
        m = np.asarray(self.mean(key), dtype=float) - f1
        regular = np.isfinite(m) & np.isfinite(t) & (t > 0)
        ratio = np.zeros(t.shape)
        np.divide(m - np.where(regular, t, 0.0), t, out=ratio, where=regular)
        return np.select(
            [regular, m == -math.inf, np.isinf(t), m == math.inf, m == t],
            [ratio, -math.inf, np.where(m == math.inf, 0.0, -1.0), math.inf, 0.0],
            default=np.where(m > 0, math.inf, -math.inf))  # t == 0 != m


def f_at_one(key: str) -> float:
    """``f(1)`` of a result key (``gan``: ``-log 4``); 0 for a record outside the registry."""
    try:
        return get_divergence(key).f_at_one
    except FdivError:
        return 0.0


def extended_mean(x: np.ndarray, axis: int | None = None) -> np.ndarray | float:
    """Mean over extended reals, never ``nan``: any ``-inf`` gives ``-inf``, else any ``inf`` gives ``inf``.

    ``inf - inf`` is resolved as ``-inf`` (inf-addition), the rule of
    :func:`~tabular_fdiv.divergences.variational_bound`.
    """
    x = np.asarray(x, dtype=float)
    with np.errstate(over="ignore"):
        m = np.mean(np.where(x == math.inf, 0.0, x), axis=axis)  # finite or -inf
    out = np.where(np.any(x == math.inf, axis=axis) & (m > -math.inf), math.inf, m)
    return float(out) if out.ndim == 0 else out


def normalise(x: np.ndarray) -> np.ndarray:
    """``x / max(x)`` over the finite values (the H2 figure's axes); ``inf`` stays ``inf``.

    Meant for values whose least possible value is 0: for ``gan`` (``f(1) = -log 4``)
    pass ``x - f(1)`` (as :func:`h2_summary` does); with no positive finite value
    ``x`` is returned as it is (a maximum of 0 or below is no scale).
    """
    fin = np.isfinite(x)
    top = np.max(x[fin]) if fin.any() else 1.0
    return x / top if top > 0 else x


def h2_experiment(problem: Problem, *, divergences: str | Sequence[str] | None = "kl,rkl,js",
                  samples: int = 1000, repeats: int = 20, estimator: str = "tabular", seed: int = 0,
                  mode: str = "rollouts", max_policies: int = 200, percentile: float = 1.0,
                  progress: Any = None, **estimator_options: Any) -> H2Result:
    """The paper's H2: sample estimates against the true divergence for every policy.

    One expert dataset per repetition is shared by all policies; each policy
    gets its own learner samples.  Classes larger than ``max_policies`` are
    subsampled uniformly (seeded).  The truth is the exact state-action divergence.
    ``estimator`` is a name of :data:`~tabular_fdiv.estimation.ESTIMATOR_REGISTRY`
    (its options, e.g. ``bound`` or ``steps``, as keywords).
    """
    divs = parse_divergences(divergences)
    est_fn = get_estimator(estimator)
    if not 0 < percentile <= 100:
        raise FdivError(f"percentile: must lie in (0, 100], got {percentile!r}")
    samples, repeats = check_positive("samples", samples), check_positive("repeats", repeats)
    max_policies = check_positive("max_policies", max_policies)
    rng = np.random.default_rng(int(seed))
    pc = problem.policy_class
    n_all = pc.size
    mdp = problem.mdp
    n_pol = min(n_all, max_policies)
    X = mdp.n_states * mdp.n_actions
    per = -(-samples // mdp.horizon) * (mdp.horizon + 1) if mode == "rollouts" else samples * (mdp.horizon + 1)
    require("samples, repeats", float(repeats) * (3.0 * (n_pol + 1) * X + 3.0 * per + 2.0 * samples) * FLOAT,
            f"{repeats} repetitions of {samples} samples for {n_pol} policies and the expert")
    idx = np.arange(n_all) if n_all <= max_policies else np.sort(rng.choice(n_all, max_policies, replace=False))
    pols = np.concatenate([pc.chunk(int(i), int(i) + 1)[0] for i in idx])
    p_true = state_action_distribution(mdp, problem.expert).ravel()
    q_true = state_action_distribution(mdp, pols).reshape(len(idx), -1)
    expert_counts = sample_counts(mdp, problem.expert, samples, repeats, rng, mode=mode)  # (R, X)
    total = len(idx) + len(divs)

    def sample(i: int, pi: np.ndarray) -> np.ndarray:
        counts = sample_counts(mdp, pi, samples, repeats, rng, mode=mode)
        if progress is not None:
            progress(i + 1, total, "sampling")
        return counts

    learner_counts = np.stack([sample(i, pi) for i, pi in enumerate(pols)])  # (n, R, X)
    p_hat = expert_counts / samples
    q_hat = learner_counts / samples
    F = state_action_features(mdp.n_states, mdp.n_actions)
    true, est, preferred = {}, {}, {}
    for d in divs:
        true[d.key] = d(p_true, q_true, axis=-1)
        e = est_fn(d, p_hat, q_hat, F, **estimator_options)
        est[d.key] = e
        if progress is not None:
            progress(len(idx) + len(est), total, f"estimating {d.key}")
        flat = e[np.isfinite(e)]
        cut = np.percentile(flat, percentile) if flat.size else math.inf
        preferred[d.key] = np.flatnonzero((e <= cut).any(axis=1))
    names = tuple(pc.name_of(int(i)) for i in idx)
    return H2Result(names, tuple(d.key for d in divs), true, est, preferred, samples, repeats, est_fn.name, mode,
                    int(seed), float(percentile))


def h2_summary(res: H2Result) -> dict[str, dict[str, float]]:
    """Per divergence: mean relative bias over policies (all, and the preferred ones), share underestimated."""
    out = {}
    for key in res.divergences:
        rb = res.relative_bias(key)  # defined for every policy (limits), see H2Result.relative_bias
        pref = np.zeros(rb.size, dtype=bool)
        pref[res.preferred[key]] = True
        f1 = f_at_one(key)
        est_n, true_n = normalise(res.mean(key) - f1), normalise(res.true[key] - f1)
        same = est_n == true_n  # equal infinities included: no gap
        gap = np.where(same, 0.0, est_n - np.where(same, 0.0, true_n))
        out[key] = {
            "mean_relative_bias": extended_mean(rb),
            "preferred_mean_relative_bias": extended_mean(rb[pref]),
            "share_underestimated": float(np.mean(rb < 0)),
            "infinite_estimates": int(np.isinf(res.estimates[key]).sum()),
            "normalised_gap": extended_mean(gap),
        }
    return out
