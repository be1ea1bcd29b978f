"""Statements of appendices C-E that ``fdiv check`` does not test case by case, each a study over readings.

* :func:`dagger_identity_study`: appendix C writes DAgger's problem as
  ``argmin_pi E_{s ~ rho_pi, a ~ pi*}[-log pi(a|s)] = argmin_pi E_{s ~ rho_pi}[KL(pi*(.|s) || pi(.|s))]``.  The
  two objectives differ by ``E_{s ~ rho_pi}[H(pi*(.|s))]``, which depends on ``pi`` through ``rho_pi``; the
  study compares the two argmin sets exactly, by brute force over small classes on random MDPs, under the
  learner's own state distribution (as printed) and under a fixed one (DAgger's aggregated data).
* :func:`epsilon_class_study`: appendix E, "if pi* is in the class, epsilon_class = 0", on interactive
  DRE's runs on the bandit (``l_n(pi*) = 0`` exactly, so the class with pi* added has
  ``epsilon_class = min(epsilon_class(Pi), 0)``).
* :func:`ivim_variance_study`: section 4.2, i-VIM's estimator "is far easier to approximate than RKL-VIM's":
  the spread of each objective's estimate at its optimal discriminator, from the same learner samples,
  across sample sizes, with bootstrap intervals.

Every comparison goes through :mod:`tabular_fdiv.margins`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.special import rel_entr, xlogy

from ..margins import EXACT, argmin, compare, compare_interval
from ..mdp import FiniteMDP
from ..occupancy import state_action_distribution, state_distribution
from ..problems.bandit import bandit
from ..problems.gridworld import gridworld
from ..problems.random_mdps import random_mdp, random_policies
from .readings import Outcome

__all__ = ["dagger_objectives", "dagger_identity_study", "epsilon_class_study", "ivim_variance_study",
           "IDENTITY_INSTANCES", "IVIM_SIZES"]

#: Random instances per reading of the identity study (each: an MDP, an expert and a class of 4 learners).
IDENTITY_INSTANCES = 200


def dagger_objectives(mdp: FiniteMDP, expert: np.ndarray, pis: np.ndarray,
                      rho: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """``{"log_loss", "kl", "entropy"}`` per learner ``pis[n]``: ``E_s E_{a ~ pi*}[-log pi]``, ``E_s KL(pi* || pi)``
    and ``E_s H(pi*)``, ``s`` from each learner's own average state distribution (``rho`` ``None``) or ``rho[s]``."""
    rhos = state_distribution(mdp, pis) if rho is None else np.broadcast_to(rho, (len(pis), mdp.n_states))
    nll = -np.sum(xlogy(expert[None], pis), axis=-1)  # inf where pi = 0 < pi*
    kl = np.sum(rel_entr(expert[None], pis), axis=-1)
    ent = -np.sum(xlogy(expert, expert), axis=-1)
    weigh = lambda x: np.sum(np.where(rhos > 0, rhos * np.where(rhos > 0, x, 0.0), 0.0), axis=-1)
    return {"log_loss": weigh(nll), "kl": weigh(kl), "entropy": weigh(np.broadcast_to(ent, nll.shape))}


def _identity_instances(kind: str, n: int, seed: int) -> list[tuple[FiniteMDP, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng([seed, 0xDA])
    out = []
    for _ in range(n):
        S, A, T = int(rng.integers(2, 4)), int(rng.integers(2, 4)), int(rng.integers(2, 4))
        mdp = random_mdp(rng, S, A, T)
        expert, *learners = random_policies(rng, mdp, 5)
        if kind == "equal expert entropy":  # every state's expert row a permutation of one row
            row = expert[0]
            expert = np.stack([rng.permutation(row) for _ in range(S)])
        out.append((mdp, expert, np.stack(learners)))
    return out


def dagger_identity_study(instances: int = IDENTITY_INSTANCES, seed: int = 0) -> list[Outcome]:
    """Whether the log-loss and the KL objectives of appendix C have the same argmin over a class.

    Readings: ``states`` (``learner's own``: ``s ~ rho_pi``, as printed, the default; ``fixed``: ``s ~ rho`` of
    the first learner, as in one DAgger iteration on aggregated data) x ``instances`` (``random``: random
    MDPs, experts and classes of 4 learners; ``equal expert entropy``: the expert's entropy the same in
    every state; ``bandit``: the paper's bandit, class {A, B, M}).  A reading holds when the argmin sets
    (:func:`~tabular_fdiv.margins.argmin`, exact margin) agree on every instance; ``measured`` counts the
    instances where they differ and gives the first as a counterexample.
    """
    b = bandit()
    pools = {"random": _identity_instances("random", instances, seed),
             "equal expert entropy": _identity_instances("equal expert entropy", instances, seed),
             "bandit": [(b.mdp, b.expert, b.policies.pi)]}
    out = []
    for states in ("learner's own", "fixed"):
        for kind, pool in pools.items():
            differ, first, worst_gap = 0, None, 0.0
            for i, (mdp, expert, pis) in enumerate(pool):
                rho = None if states == "learner's own" else state_distribution(mdp, pis[0])
                obj = dagger_objectives(mdp, expert, pis, rho)
                a, k = argmin(obj["log_loss"]), argmin(obj["kl"])
                worst_gap = max(worst_gap, float(np.max(np.abs(obj["log_loss"] - obj["kl"] - obj["entropy"]))))
                if a != k:
                    differ += 1
                    if first is None:
                        first = {"instance": i, "states": mdp.n_states, "actions": mdp.n_actions,
                                 "horizon": mdp.horizon, "argmin_log_loss": list(a), "argmin_kl": list(k),
                                 "log_loss": obj["log_loss"].tolist(), "kl": obj["kl"].tolist()}
            out.append(Outcome({"states": states, "instances": kind}, states == "learner's own" and kind == "random",
                               differ == 0, {"instances": len(pool), "argmins_differ": differ,
                                             "counterexample": first, "identity_residual": worst_gap}))
    return out


def epsilon_class_study(runs: Sequence[tuple[int, int]] = ((100_000, 0), (100_000, 1), (1_000, 0), (1_000, 1)),
                        iterations: int = 20) -> list[Outcome]:
    """Appendix E: "if pi* is in the class, epsilon_class = 0", on interactive DRE's bandit runs.

    ``l_n(pi*) = E_{rho_n} sum_a pi*(a|s) (pi_n(a|s)/pi*(a|s) - 1) = 0``, so adding pi* to the class gives
    ``epsilon_class = min(epsilon_class(Pi), 0)``.  Readings: the statement (``equals 0`` as printed, the
    default; ``at most 0``) x the run (samples, seed).  ``equals 0`` holds where the value ties 0 (exact
    margin), ``at most 0`` where it is below 0 or ties it (a tie is what both statements assert).
    """
    from ..analysis.learning import train

    values = {}
    for samples, seed in runs:
        e = train(bandit(), "dre", samples=int(samples), seed=int(seed), iterations=int(iterations)).extras
        values[(samples, seed)] = (float(e["epsilon_class"]), min(float(e["epsilon_class"]), 0.0))
    out = []
    for statement in ("equals 0", "at most 0"):
        for j, (samples, seed) in enumerate(runs):
            eps, with_expert = values[(samples, seed)]
            order = compare(with_expert, 0.0, EXACT).order
            holds = order == "tie" if statement == "equals 0" else order != "greater"
            out.append(Outcome({"statement": statement, "samples": samples, "seed": seed},
                               statement == "equals 0" and j == 0, holds,
                               {"epsilon_class": eps, "epsilon_class_with_expert": with_expert, "order": order}))
    return out


#: The sample sizes of the i-VIM / RKL-VIM comparison.
IVIM_SIZES = (100, 1_000, 10_000)


def _spread(est: np.ndarray, truth: float, rng: np.random.Generator, boots: int) -> tuple[float, np.ndarray]:
    """The relative standard deviation ``sd / |truth|`` of the estimates and its bootstrap draws."""
    R = est.shape[0]
    idx = rng.integers(0, R, size=(boots, R))
    return float(est.std(ddof=1) / abs(truth)), est[idx].std(axis=1, ddof=1) / abs(truth)


def _ivim_estimates(mdp: FiniteMDP, expert: np.ndarray, pi: np.ndarray, n: int, repeats: int,
                    rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, float, float]:
    """RKL-VIM's and i-VIM's estimates of their objectives at the optimal discriminators, ``repeats`` times.

    The learner's ``n`` state-action pairs are shared: RKL-VIM adds ``n`` expert pairs (demonstrations),
    i-VIM one expert action queried at each of the learner's states.  Returns the estimates of
    ``D_RKL(rho*(s, a), rho(s, a))`` and of ``E_{rho_pi} KL(pi || pi*)`` and the two true values.
    """
    p = state_action_distribution(mdp, expert).ravel()
    q = state_action_distribution(mdp, pi).ravel()
    rho = state_distribution(mdp, pi)
    with np.errstate(divide="ignore"):
        phi = np.where(q > 0, -q / np.where(p > 0, p, 1.0), 0.0)  # f'(p/q) for rkl, f(u) = -log u
        fstar = np.where(q > 0, -1.0 - np.log(np.where(q > 0, q, 1.0) / np.where(p > 0, p, 1.0)), 0.0)
        v = np.where(pi > 0, np.log(np.where(pi > 0, pi, 1.0) / expert), 0.0)  # i-VIM's V* = log(pi / pi*)
    S = pi.shape[0]
    rkl_vim, ivim = np.empty(repeats), np.empty(repeats)
    for r in range(repeats):
        m = rng.multinomial(n, rho)
        learner = np.stack([rng.multinomial(m[s], pi[s]) for s in range(S)]).ravel()
        queries = np.stack([rng.multinomial(m[s], expert[s]) for s in range(S)])
        demos = rng.multinomial(n, p)
        rkl_vim[r] = (demos @ phi - learner @ fstar) / n
        ivim[r] = (np.sum(queries * -np.exp(v)) + learner @ v.ravel()) / n + 1.0
    truth_sa = float(np.sum(rel_entr(q, p)))
    truth_i = float(rho @ np.sum(rel_entr(pi, expert), axis=-1))
    return rkl_vim, ivim, truth_sa, truth_i


def ivim_variance_study(sizes: Sequence[int] = IVIM_SIZES, repeats: int = 200, boots: int = 500,
                        seed: int = 0) -> list[Outcome]:
    """Section 4.2: i-VIM's estimate is easier to approximate than RKL-VIM's, per problem and sample size.

    Each objective is estimated at its optimal discriminator (RKL-VIM: ``phi* = f'(p/q) = -q/p`` over
    state-action pairs; i-VIM: ``V* = log(pi/pi*)``) from the same ``n`` learner pairs, ``repeats`` times;
    the statistic is the relative standard deviation of the estimate (over its true value, the two
    objectives estimating different multiples of the divergence), its interval the percentile bootstrap
    over repetitions.  A reading holds where the 95% interval of the ratio ``i-VIM / RKL-VIM`` lies below 1
    (:func:`~tabular_fdiv.margins.compare_interval`), fails above, and ties where it contains 1 (the
    bandit: one state, where the two estimators are the same estimator).  Learners: the gridworld's RKL
    optimum and the bandit's M (both with the expert's support).
    """
    from ..analysis.evaluate import evaluate_class

    g, b = gridworld(), bandit()
    pi_g = g.policies.pi[evaluate_class(g, divergences="rkl").optimal["rkl"]]
    problems = {"gridworld": (g.mdp, g.expert, pi_g), "bandit": (b.mdp, b.expert, b.policies.pi[2])}
    out = []
    for env, (mdp, expert, pi) in problems.items():
        for n in sizes:
            rng = np.random.default_rng([seed, int(n), 0x1F])
            r_est, i_est, t_r, t_i = _ivim_estimates(mdp, expert, pi, int(n), int(repeats), rng)
            sr, sr_b = _spread(r_est, t_r, np.random.default_rng([seed, int(n), 1]), boots)
            si, si_b = _spread(i_est, t_i, np.random.default_rng([seed, int(n), 1]), boots)
            ratio_b = si_b / sr_b
            ci = [float(x) for x in np.quantile(ratio_b, [0.025, 0.975])]
            holds = compare_interval(ci, 1.0, value=si / sr).means("less")
            out.append(Outcome.of({"env": env, "n": int(n)}, env == "gridworld" and n == sizes[0], holds,
                                  {"rkl_vim_rel_sd": sr, "ivim_rel_sd": si, "ratio": si / sr, "ratio_ci": ci,
                                   "rkl_vim_ci": [float(x) for x in np.quantile(sr_b, [0.025, 0.975])],
                                   "ivim_ci": [float(x) for x in np.quantile(si_b, [0.025, 0.975])],
                                   "truth": {"rkl_vim": t_r, "ivim": t_i}}))
    return out
