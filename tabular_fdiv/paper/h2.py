"""H2 (section 6.1): sample estimates against the truth for every policy of a class.

The estimators themselves are general (:mod:`tabular_fdiv.analysis.estimation`); this is
the paper's experiment over them and its statistics (relative bias, the
normalised axes of the true-against-estimated figure).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any, overload

import numpy as np

from ..divergences import get_divergence, parse_divergences
from ..errors import FdivError
from ..analysis.estimation import box_interval, check_positive, get_estimator, sample_counts, state_action_features
from ..margins import compare_interval
from ..occupancy import state_action_distribution
from ..problems.record import Problem
from ..resources import FLOAT, require

__all__ = ["H2Result", "h2_experiment", "h2_summary", "normalise", "extended_mean", "f_at_one",
           "H2_READINGS", "H2Study", "h2_study", "h2_study_quick", "h2_matrix_figure"]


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
        return np.asarray(extended_mean(self.estimates[key], axis=1))  # [policies]: an array already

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


@overload
def extended_mean(x: np.ndarray, axis: None = None) -> float: ...
@overload
def extended_mean(x: np.ndarray, axis: int) -> np.ndarray | float: ...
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
    ``estimator`` is a name of :data:`~tabular_fdiv.analysis.estimation.ESTIMATOR_REGISTRY`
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


# ------------------------------------------------------------------ the H2 study over readings
#: The readings of H2 (the choices the paper leaves open); the first value of each is the default reading,
#: the paper's most literal one: the gridworld, its section-4 estimator ``phi = g_f(V)`` with ``V`` bounded,
#: estimates on the samples they were fitted to, the preferred (1 percentile) policies of its figure, and
#: the figure's normalised axes.  64 readings; a study takes every one (or the sub-space it is given;
#: e.g. ``readings={"bound": (5.0, 1.0, 30.0)}`` adds a third box size).
H2_READINGS: dict[str, tuple[Any, ...]] = {
    "env": ("gridworld", "bandit"),
    "box": ("V", "phi"),
    "bound": (5.0, 30.0),
    "evaluation": ("in-sample", "held-out"),
    "policies": ("preferred", "all"),
    "statistic": ("normalised", "relative"),
}

#: The paper's H2 (section 5): "The sample-based estimator for KL and JS underestimates the divergence
#: more than RKL": each of these is compared with ``rkl``.
H2_CLAIMED = ("kl", "js")
H2_DIVERGENCES = ("kl", "rkl", "js")
#: Outcome labels of the verdict matrix.
H2_OUTCOMES = {True: "holds", False: "does not hold", None: "tie"}  # tie: the interval contains 0


@dataclass(frozen=True)
class H2Study:
    """H2 evaluated under every reading of :data:`H2_READINGS` (or the sub-space given).

    Attributes:
        outcomes: one :class:`~tabular_fdiv.paper.readings.Outcome` per reading, in :func:`readings.grid`
            order; ``measured`` carries ``{"stat": {div: {"value", "ci", "seeds"}}, "diff": {div: {"value",
            "ci", "seed_min", "seed_max", "seeds_below"}}, "cells": {div: True/False/None}}``.
        verdict: :func:`~tabular_fdiv.paper.readings.verdict` of the outcomes.
        settings: what was run (seeds, samples, repeats, resamples, level, tie, sampling, policies per env).
    """

    outcomes: tuple[Any, ...]
    verdict: dict[str, Any]
    settings: dict[str, Any]

    @property
    def readings(self) -> list[dict[str, Any]]:
        return [dict(o.reading) for o in self.outcomes]

    def matrix(self) -> dict[str, Any]:
        """The verdict matrix: ``{"rows": [reading labels], "columns": [*H2_CLAIMED, "h2"],
        "cells": [[True/False/None, ...]]}`` (a cell for each claimed divergence against rkl, then the reading)."""
        from .readings import reading_label

        cols = [*H2_CLAIMED, "h2"]
        cells = [[o.measured["cells"][d] for d in H2_CLAIMED] + [o.holds] for o in self.outcomes]
        return {"rows": [reading_label(o.reading) for o in self.outcomes], "columns": cols, "cells": cells}

    def to_dict(self) -> dict[str, Any]:
        return {"settings": self.settings, "verdict": {k: v for k, v in self.verdict.items() if k != "outcomes"},
                "matrix": self.matrix(), "outcomes": [o.to_dict() for o in self.outcomes]}

    def markdown(self) -> str:
        """The verdict matrix as a markdown table (deterministic for fixed settings), then the verdict line."""
        keys = list(self.outcomes[0].reading)
        head = keys + [f"{d} − rkl [{self.settings['level']:.0%} CI]" for d in H2_CLAIMED] + \
            [f"seeds {d} < rkl" for d in H2_CLAIMED] + ["H2"]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        n_seeds = len(self.settings["seeds"])
        for o in self.outcomes:
            m = o.measured["diff"]
            row = [_fmt_choice(o.reading[k]) for k in keys]
            row += [f"{_fmt(m[d]['value'])} [{_fmt(m[d]['ci'][0])}, {_fmt(m[d]['ci'][1])}]" for d in H2_CLAIMED]
            row += [f"{m[d]['seeds_below']}/{n_seeds}" for d in H2_CLAIMED]
            row += [("**" if o.default else "") + H2_OUTCOMES[o.holds] + (" (default)**" if o.default else "")]
            lines.append("| " + " | ".join(row) + " |")
        v = self.verdict
        lines.append("")
        lines.append(f"Verdict: **{v['verdict']}** (holds under {v['readings']['holds']} of {v['readings']['total']} "
                     f"readings, {v['readings']['decided']} decided, {v['readings']['ties']} tied; "
                     f"default: {v['default']}).")
        return "\n".join(lines)


def _fmt(x: float) -> str:
    return "nan" if math.isnan(x) else ("+inf" if x == math.inf else ("-inf" if x == -math.inf else f"{x:+.3f}"))


def _fmt_choice(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _iid_counts(n: int, rho: np.ndarray, repeats: int, rng: np.random.Generator) -> np.ndarray:
    """Multinomial counts ``[m, R, X]`` of ``n`` i.i.d. draws from each row of ``rho[m, X]``, all at once.

    Exact: the multinomial as a chain of conditional binomials ``c_x ~ Bin(n - c_<x, rho_x / rho_>=x)``,
    vectorised over the rows and repetitions (numpy's multinomial takes one row of probabilities a call).
    """
    m, X = rho.shape
    out = np.empty((m, repeats, X), dtype=np.int32)
    left = np.full((m, repeats), n, dtype=np.int64)
    rest = np.ones(m)
    for x in range(X - 1):
        px = np.clip(rho[:, x], 0.0, None)
        cond = np.clip(np.divide(px, rest, out=np.zeros(m), where=rest > 1e-300), 0.0, 1.0)
        c = rng.binomial(left, cond[:, None])
        out[:, :, x] = c
        left -= c
        rest = rest - px
    out[:, :, X - 1] = left
    return out


def _contribution_tables(d: Any, n: int, wp: int, wq: int, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """Per outcome with counts ``(c_p, c_q)``: the clipped optimal ``phi`` and ``f*(phi)``, ``[c_p, c_q]``."""
    cp, cq = np.meshgrid(np.arange(wp) / n, np.arange(wq) / n, indexing="ij")
    phi = np.clip(d.optimal_estimator(cp, cq), lo, hi)
    return phi, d.conjugate(phi)  # finite: phi lies in the (pulled-in) closure of dom f*


def _keys(cp: np.ndarray, cqx: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """Look-up keys ``c_p * wq + c_q`` of every (outcome, policy, repetition), in-sample ``[X, m, R]`` and
    held-out (the fitting repetitions ``2k``) ``[X, m, R // 2]``, shared by every divergence and box."""
    wq = int(cqx.max()) + 1
    k = cqx.shape[2] // 2
    key_in = (cp.T[:, None, :].astype(np.int32) * wq + cqx).astype(np.int32)
    return wq, key_in, np.ascontiguousarray(key_in[:, :, 0:2 * k:2])


def _estimates(d: Any, n: int, cp: np.ndarray, cqx: np.ndarray, keys: tuple, lo: float, hi: float,
               pairs: bool) -> np.ndarray:
    """Boxed tabular estimates ``[m, R]`` (in-sample) or ``[m, R // 2]`` (held-out: fitted on repetition
    ``2k``, evaluated on ``2k + 1``): the closed form of
    :func:`~tabular_fdiv.analysis.estimation.clipped_table_estimate`, by table look-up of each outcome's term.

    Args:
        cp: expert counts ``[R, X]``; cqx: learner counts outcome-major, ``[X, m, R]``; keys: :func:`_keys`.
    """
    X, m, R = cqx.shape
    wq, key_in, key_fit = keys
    wp = int(cp.max()) + 1
    phi_t, fs_t = _contribution_tables(d, n, wp, wq, lo, hi)
    if not pairs:
        a_p, a_q = np.arange(wp)[:, None] / n, np.arange(wq)[None, :] / n
        h = (np.where(a_p > 0, a_p * phi_t, 0.0) - np.where(a_q > 0, a_q * fs_t, 0.0)).ravel()
        out = np.zeros((m, R))
        for x in range(X):
            out += h[key_in[x]]
        return out
    k = R // 2
    phi_f, fs_f = phi_t.ravel(), fs_t.ravel()
    out = np.zeros((m, k))
    for x in range(X):
        out += (cp[1:2 * k:2, x] / n) * phi_f[key_fit[x]]
        out -= (cqx[x][:, 1:2 * k:2] / n) * fs_f[key_fit[x]]
    return out


def _statistics(est: np.ndarray, true: np.ndarray, f1: float, weights: np.ndarray, k_pref: int,
                block: int = 100) -> dict[tuple[str, str], np.ndarray]:
    """The four statistics at the point estimate (index 0) and at each bootstrap resample (weights ``[B, R]``).

    ``(policies, statistic)``: mean over the policies (all, or the ``k_pref`` with the lowest mean estimate,
    chosen again in every resample) of the relative bias ``(m - t) / (t - f(1))`` or of the normalised gap
    ``(m - f(1)) / max(m - f(1)) - (t - f(1)) / max(t - f(1))`` (the H2 figure's axes).  The preferred set
    is searched among the policies that can enter it in some resample (exact pruning: a policy whose least
    repetition is above the ``k``-th smallest of the policies' largest repetitions never can).
    """
    m, R = est.shape
    W = np.vstack([np.ones((1, R)), weights]) / R  # [1 + B, R]
    t = true - f1
    tn = t / np.max(t)
    inv_t = 1.0 / t
    out = {(p, s): np.empty(W.shape[0]) for p in ("all", "preferred") for s in ("relative", "normalised")}
    out["all", "relative"][:] = ((inv_t @ (est - f1)) @ W.T) / m - 1.0
    if k_pref < m:
        upper = np.partition(est.max(axis=1), k_pref - 1)[k_pref - 1]
        cand = np.flatnonzero(est.min(axis=1) <= upper)
    else:
        cand = np.arange(m)
    ec, tc, tnc = est[cand], t[cand], tn[cand]
    # the same exact pruning for the largest resampled mean (the normalisation): only a policy whose
    # largest repetition reaches the largest least repetition can be the top
    et = est[est.max(axis=1) >= est.min(axis=1).max()]
    for a in range(0, W.shape[0], block):
        Wb = W[a:a + block].T
        top = (et @ Wb).max(axis=0) - f1  # resampled largest mean estimate above f(1)
        out["all", "normalised"][a:a + block] = ((est.sum(axis=0) @ Wb) / m - f1) / top - tn.mean()
        M = ec @ Wb - f1  # [candidates, b]
        sel = np.argpartition(M, k_pref - 1, axis=0)[:k_pref] if k_pref < M.shape[0] else \
            np.broadcast_to(np.arange(M.shape[0])[:, None], M.shape)
        Ms = np.take_along_axis(M, sel, axis=0)
        out["preferred", "relative"][a:a + block] = ((Ms - tc[sel]) / tc[sel]).mean(axis=0)
        out["preferred", "normalised"][a:a + block] = (Ms / top - tnc[sel]).mean(axis=0)
    return out


def h2_study(problems: Any = None, *, readings: Any = None, seeds: Sequence[int] = (0, 1, 2, 3, 4),
             samples: int = 1000, repeats: Any = None, resamples: int = 200, level: float = 0.95,
             percentile: float = 1.0, max_policies: Any = None, tie: bool | None = None,
             progress: Any = None) -> H2Study:
    """H2 under every reading, with bootstrap intervals over repetitions and the spread over seeds.

    For every environment, seed, divergence (kl, rkl, js), box location and size and evaluation, each
    policy's boxed tabular estimates are computed in closed form
    (:func:`~tabular_fdiv.analysis.estimation.clipped_table_estimate`, vectorised over the whole class) from
    ``samples`` i.i.d. expert and learner state-action pairs (multinomial counts of the exact
    distributions: the horizon-1 bandit's rollouts are exactly these; on the gridworld i.i.d. pairs stand
    in for the paper's rollouts, which for 65,536 policies do not fit the time budget), ``repeats`` times
    (one expert sample per repetition shared by all policies).  Held-out evaluation fits on repetition
    ``2k`` and evaluates on ``2k + 1`` (``repeats // 2`` estimates).  The truth is the exact divergence.

    The claim (paper, H2): for each ``d`` in ``kl, js``, ``stat_d < stat_rkl``, where ``stat`` is the
    reading's statistic over the reading's policies (:func:`_statistics`).  **How it is decided**: the
    difference ``stat_d - stat_rkl`` is averaged over the seeds; its ``level`` interval is the percentile
    interval of ``resamples`` stratified bootstrap draws (repetitions resampled with replacement within
    each seed, the same resample for every divergence so the difference is paired; the preferred set is
    chosen again in every resample), averaged over the seeds.  A cell (``d`` against rkl) *holds* when the
    whole interval is below 0, *does not hold* when it is entirely above 0, and is ``tie`` when it
    contains 0 (:func:`~tabular_fdiv.margins.compare_interval`): ``None`` by default, a tie that decides
    nothing (``tie=False`` reads it as "not shown to hold", the old default).  A reading holds
    when both cells hold, does not when either does not, and is undecided otherwise.  ``seeds_below``
    counts the seeds whose own interval is below 0; ``seed_min`` / ``seed_max`` are the seeds' point values.

    Args:
        problems: ``{env name: Problem}`` (default: the paper's gridworld and bandit).
        readings: ``{choice: values}`` overriding :data:`H2_READINGS` (a declared sub-space; the first value
            of each is the default reading).
        repeats: repetitions per seed, an int or ``{env: int}`` (default: bandit 100, gridworld 10).
        max_policies: ``None`` (the whole class; the gridworld's 65,536), an int (a seeded uniform sample),
            or ``{env: int | None}``.
        percentile: the preferred policies are the lowest ``percentile`` % by mean estimate (at least one).

    Returns:
        :class:`H2Study`.
    """
    from .readings import grid, verdict

    space, problems, seeds, samples, resamples = _study_inputs(problems, readings, seeds, samples, resamples, level,
                                                               percentile)
    reps = {"bandit": 100, "gridworld": 10} if repeats is None else repeats
    caps = max_policies if isinstance(max_policies, dict) else {e: max_policies for e in space["env"]}
    measured: dict[tuple, dict] = {}  # (env, box, bound, evaluation, div) -> {(policies, stat): [seeds, 1 + B]}
    settings: dict[str, Any] = {"seeds": list(seeds), "samples": samples, "resamples": resamples, "level": level,
                                "percentile": percentile, "tie": tie, "sampling": "iid", "repeats": {},
                                "policies": {}, "readings_total": len(grid(**space))}
    steps = len(space["env"]) * len(seeds)
    for e, env in enumerate(space["env"]):
        R = check_positive("repeats", reps[env] if isinstance(reps, dict) else reps)
        if "held-out" in space["evaluation"] and R < 4:
            raise FdivError(f"repeats: held-out evaluation needs at least 4 repetitions, got {R}")
        p_true, q_true, n_all = _exact_distributions(problems[env], R, caps.get(env))
        settings["repeats"][env] = R
        settings["policies"][env] = {"evaluated": int(len(q_true)), "class": int(n_all)}
        k_pref = max(1, math.ceil(percentile / 100.0 * len(q_true)))
        truth = {key: get_divergence(key)(p_true, q_true, axis=-1) for key in H2_DIVERGENCES}
        for si, seed in enumerate(seeds):
            at_seed = _seed_statistics(space, seed, samples, R, resamples, p_true, q_true, truth, k_pref)
            for (box, B, ev, key), stats in at_seed.items():
                slot = measured.setdefault((env, box, B, ev, key), {})
                for stat_key, v in stats.items():
                    slot.setdefault(stat_key, np.empty((len(seeds), 1 + resamples)))[si] = v
            if progress is not None:
                progress(e * len(seeds) + si + 1, steps, f"H2 {env} seed {seed}")
    alpha = (1.0 - level) / 2.0
    outcomes = [_reading_outcome(r, reading, measured, alpha, level, tie) for r, reading in enumerate(grid(**space))]
    return H2Study(tuple(outcomes), verdict(outcomes), settings)


def _study_inputs(problems: Any, readings: Any, seeds: Sequence[int], samples: int, resamples: int, level: float,
                  percentile: float) -> tuple[dict[str, tuple], Any, tuple[int, ...], int, int]:
    """:func:`h2_study`'s arguments checked: ``(space, problems, seeds, samples, resamples)``, the space
    :data:`H2_READINGS` with the choices ``readings`` overrides, the problems defaulting to the paper's."""
    from .. import bandit, gridworld

    space = dict(H2_READINGS)
    space.update({k: tuple(v) for k, v in (readings or {}).items()})
    unknown = set(space) - set(H2_READINGS)
    if unknown:
        raise FdivError(f"readings: unknown choices {sorted(unknown)} (known: {', '.join(H2_READINGS)})")
    if problems is None:
        problems = {name: {"gridworld": gridworld, "bandit": bandit}[name]() for name in space["env"]}
    missing = [e for e in space["env"] if e not in problems]
    if missing:
        raise FdivError(f"problems: no problem for env {missing}")
    seeds = tuple(int(s) for s in seeds)
    if not seeds:
        raise FdivError("seeds: need at least one seed")
    samples, resamples = check_positive("samples", samples), check_positive("resamples", resamples)
    if not 0 < level < 1:
        raise FdivError(f"level: must lie in (0, 1), got {level!r}")
    if not 0 < percentile <= 100:
        raise FdivError(f"percentile: must lie in (0, 100], got {percentile!r}")
    return space, problems, seeds, samples, resamples


def _exact_distributions(pb: Any, R: int, cap: int | None) -> tuple[np.ndarray, np.ndarray, int]:
    """``(p_true [X], q_true [m, X], class size)``: the exact state-action distributions of the expert and of the
    evaluated policies (the whole class, or a seeded uniform sample of ``cap``), after the memory check of
    ``R`` repetitions of counts."""
    mdp, pc = pb.mdp, pb.policy_class
    n_all = pc.size
    idx = np.arange(n_all) if cap is None or n_all <= cap else \
        np.sort(np.random.default_rng(0).choice(n_all, int(cap), replace=False))
    pols = np.concatenate([pc.chunk(int(a), int(a) + 1)[0] for a in idx]) if len(idx) < n_all else \
        pc.chunk(0, n_all)[0]
    require("policies", float(len(idx)) * R * mdp.n_states * mdp.n_actions * 16.0,
            f"{len(idx)} policies x {R} repetitions of counts")
    q_true = state_action_distribution(mdp, pols).reshape(len(idx), -1)
    p_true = state_action_distribution(mdp, pb.expert).ravel()
    return p_true, q_true, n_all


def _seed_statistics(space: Mapping[str, tuple], seed: int, samples: int, R: int, resamples: int,
                     p_true: np.ndarray, q_true: np.ndarray, truth: Mapping[str, np.ndarray],
                     k_pref: int) -> dict[tuple, dict[tuple[str, str], np.ndarray]]:
    """One seed's samples and bootstrap weights, and :func:`_statistics` of every divergence, box and
    evaluation: ``{(box, bound, evaluation, div): {(policies, stat): [1 + B]}}`` (a box whose interval is
    another's shares its statistics)."""
    rng = np.random.default_rng([int(seed), 0x42])
    cp = _iid_counts(samples, p_true[None], R, rng)[0]  # [R, X]
    cq = np.ascontiguousarray(np.moveaxis(_iid_counts(samples, q_true, R, rng), -1, 0))  # [X, m, R]
    w_in = rng.multinomial(R, np.full(R, 1.0 / R), size=resamples)
    w_out = rng.multinomial(R // 2, np.full(R // 2, 1.0 / (R // 2)), size=resamples) if R >= 2 else None
    keys = _keys(cp, cq)
    out: dict[tuple, dict[tuple[str, str], np.ndarray]] = {}
    for key in H2_DIVERGENCES:
        d = get_divergence(key)
        done: dict[tuple, dict[tuple[str, str], np.ndarray]] = {}
        for (box, B) in [(b, B) for b in space["box"] for B in space["bound"]]:
            lo, hi = box_interval(d, B, box)
            for ev in space["evaluation"]:
                if (lo, hi, ev) not in done:
                    e = _estimates(d, samples, cp, cq, keys, lo, hi, pairs=ev == "held-out")
                    w = w_out if ev == "held-out" else w_in
                    if w is None:  # h2_study refuses held-out evaluation below 4 repetitions before this
                        raise FdivError(f"repeats: held-out evaluation needs at least 4 repetitions, got {R}")
                    done[lo, hi, ev] = _statistics(e, truth[key], d.f_at_one, w, k_pref)
                out[box, B, ev, key] = done[lo, hi, ev]
    return out


def _reading_outcome(r: int, reading: Mapping[str, Any], measured: Mapping[tuple, dict], alpha: float,
                     level: float, tie: bool | None) -> Any:
    """The :class:`~tabular_fdiv.paper.readings.Outcome` of reading number ``r``: each divergence's statistic
    pooled over the seeds, and each claimed cell's paired difference against rkl, decided by its interval."""
    from .readings import Outcome

    at = (reading["env"], reading["box"], reading["bound"], reading["evaluation"])
    sk = (reading["policies"], reading["statistic"])
    stat: dict[str, dict[str, Any]] = {}
    diff: dict[str, dict[str, Any]] = {}
    cells: dict[str, bool | None] = {}
    for key in H2_DIVERGENCES:
        a = measured[(*at, key)][sk]
        pooled = a.mean(axis=0)
        stat[key] = {"value": float(pooled[0]), "ci": _interval(pooled[1:], alpha),
                     "seeds": [float(v) for v in a[:, 0]]}
    rkl = measured[(*at, "rkl")][sk]
    for key in H2_CLAIMED:
        dd = measured[(*at, key)][sk] - rkl  # [seeds, 1 + B]
        pooled = dd.mean(axis=0)
        ci = _interval(pooled[1:], alpha)
        per_seed_hi = np.quantile(dd[:, 1:], 1.0 - alpha, axis=1)
        diff[key] = {"value": float(pooled[0]), "ci": ci, "seed_min": float(dd[:, 0].min()),
                     "seed_max": float(dd[:, 0].max()), "seeds_below": int(np.sum(per_seed_hi < 0))}
        order = compare_interval(ci, 0.0, value=diff[key]["value"], level=level).order
        cells[key] = True if order == "less" else (False if order == "greater" else tie)
    cs = [cells[k] for k in H2_CLAIMED]
    holds = False if False in cs else (True if all(c is True for c in cs) else None)
    return Outcome(reading, r == 0, holds, {"stat": stat, "diff": diff, "cells": cells},
                   tie=holds is None)  # an interval containing 0 decides nothing


def _interval(draws: np.ndarray, alpha: float) -> list[float]:
    lo, hi = np.quantile(draws, [alpha, 1.0 - alpha])
    return [float(lo), float(hi)]


def h2_study_quick(progress: Any = None, **overrides: Any) -> H2Study:
    """A quick :func:`h2_study` (under ~10 s): 3 seeds, 4,096 gridworld policies (a declared seeded sample),
    fewer repetitions and resamples (a cell whose interval contains 0 is a tie, as in the full study)."""
    kw: dict[str, Any] = {"seeds": (0, 1, 2), "repeats": {"bandit": 40, "gridworld": 6}, "resamples": 100,
                          "max_policies": {"gridworld": 4096, "bandit": None}, "tie": None}
    kw.update(overrides)
    return h2_study(progress=progress, **kw)


#: Okabe-Ito colours of the matrix's outcomes (as in :mod:`tabular_fdiv.paper.figures`).
H2_OUTCOME_COLOURS = {True: "#009E73", False: "#D55E00", None: "#BBBBBB"}


def h2_matrix_figure(study: H2Study, *, rows: Sequence[str] = ("env", "box", "bound"),
                     ax: Any = None) -> Any:
    """The verdict matrix as a heat map: one cell per reading, coloured by whether H2 holds there.

    Rows are the combinations of the choices ``rows``, columns those of the other choices; each cell is
    bluish green (holds), vermillion (does not hold) or grey (undecided) and marked with the kl and js
    cells (``K`` / ``J``: ``+`` holds, ``-`` does not, ``?`` undecided); the default reading is outlined.

    Returns:
        A matplotlib ``Figure`` (made without pyplot).
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch, Rectangle

    from .readings import reading_label

    keys = list(study.outcomes[0].reading)
    rk = [k for k in keys if k in rows]
    ck = [k for k in keys if k not in rows]
    row_labels = list(dict.fromkeys(reading_label({k: o.reading[k] for k in rk}) for o in study.outcomes))
    col_labels = list(dict.fromkeys(reading_label({k: o.reading[k] for k in ck}) for o in study.outcomes))
    code = {True: 2, None: 1, False: 0}
    grid_ = np.full((len(row_labels), len(col_labels)), np.nan)
    if ax is None:
        fig = Figure(figsize=(1.1 + 0.95 * len(col_labels), 1.6 + 0.36 * len(row_labels)))
        ax = fig.add_subplot(1, 1, 1)
    else:
        fig = ax.figure
    mark = {True: "+", False: "-", None: "?"}
    for o in study.outcomes:
        i = row_labels.index(reading_label({k: o.reading[k] for k in rk}))
        j = col_labels.index(reading_label({k: o.reading[k] for k in ck}))
        grid_[i, j] = code[o.holds]
        c = o.measured["cells"]
        ax.text(j, i, " ".join(f"{d[0].upper()}{mark[c[d]]}" for d in H2_CLAIMED), ha="center", va="center",
                fontsize=7, color="white" if o.holds is not None else "black")
        if o.default:
            ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="#000000", linewidth=2.0))
    cmap = ListedColormap([H2_OUTCOME_COLOURS[False], H2_OUTCOME_COLOURS[None], H2_OUTCOME_COLOURS[True]])
    ax.imshow(grid_, cmap=cmap, vmin=-0.5, vmax=2.5, aspect="auto")
    short = lambda lab: [part.split("=", 1)[1] for part in lab.split(", ")] if lab else []  # noqa: E731
    ax.set_xticks(range(len(col_labels)), ["\n".join(short(lab)) for lab in col_labels], fontsize=6)
    ax.set_yticks(range(len(row_labels)), [" ".join(short(lab)) for lab in row_labels], fontsize=7)
    ax.set_xlabel(" / ".join(ck), fontsize=7)
    ax.set_ylabel(" / ".join(rk), fontsize=7)
    ax.tick_params(length=0)
    v = study.verdict
    ax.set_title(f"H2 over readings: {v['verdict']} ({v['readings']['holds']} of {v['readings']['total']} hold)",
                 fontsize=9)
    ax.legend(handles=[Patch(color=H2_OUTCOME_COLOURS[k], label=H2_OUTCOMES[k]) for k in (True, False, None)],
              loc="upper center", bbox_to_anchor=(0.5, -0.02 - 0.9 / max(len(row_labels), 1)), ncol=3, fontsize=7,
              frameon=False)
    fig.tight_layout()
    return fig
