"""JSON-ready reports behind the ``fdiv`` commands: one function per command.

Each function validates its inputs, runs the computation and returns plain
Python data (dicts, lists, floats, strings) in the shape the command prints
with ``--json``; floats stay floats here (``inf`` included) and
:func:`jsonable` turns infinities into the strings ``"inf"`` / ``"-inf"``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import math
from pathlib import Path
from typing import Any

import numpy as np

from .divergences import NAMES, parse_divergences
from .envs import GRID_ACTIONS, ImitationProblem, load_mdp_json, make_env
from .errors import FdivError
from .evaluate import LEVELS, divergence_table, evaluate_class, level_distributions, sweep_bandit, trajectory_table
from .optimize import optimize
from .occupancy import DEFAULT_TRAJECTORY_LIMIT, state_action_distribution, state_distribution, state_per_time
from .trajectory import monte_carlo_divergence, supports_dp

__all__ = [
    "jsonable",
    "enumerate_report",
    "sweep_report",
    "occupancy_report",
    "divergence_report",
    "grid_arrows",
    "optimize_report",
    "estimate_report",
    "landscape_report",
    "train_report",
    "h3_report",
]

ARROWS = {"up": "\u2191", "right": "\u2192", "down": "\u2193", "left": "\u2190"}


def jsonable(x: Any) -> Any:
    """Plain JSON data: numpy scalars and arrays to Python, infinities to strings.

    Raises:
        FdivError: on ``nan`` (never expected: it would signal a bug upstream).
    """
    if isinstance(x, Mapping):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        if math.isnan(v):
            raise FdivError("internal: a nan reached the output")
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    return x


def _check_level(level: str) -> str:
    if level not in LEVELS:
        raise FdivError(f"level: unknown level {level!r} (known: {', '.join(LEVELS)})")
    return level


def _check_top(top: int) -> int:
    if int(top) < 1:
        raise FdivError(f"top: must be >= 1, got {top!r}")
    return int(top)


def grid_arrows(problem: ImitationProblem, index: int) -> dict[str, Any]:
    """For a gridworld policy: the start action and ``{"row,col": action}`` per free state."""
    if problem.grid_shape is None:
        return {}
    pc = problem.policy_class
    choice = pc.choices(index)
    sizes = pc.sizes
    actions = {problem.mdp.states[s]: GRID_ACTIONS[a] for s, a in enumerate(choice) if sizes[s] == len(GRID_ACTIONS)}
    return {"start_action": GRID_ACTIONS[choice[problem.start]], "actions": actions}


def enumerate_report(env: str, *, level: str = "state_action", divergences: str | Sequence[str] | None = None,
                     top: int = 10, trajectory_limit: int = DEFAULT_TRAJECTORY_LIMIT,
                     **env_settings: Any) -> dict[str, Any]:
    """H1: evaluate a whole policy class exactly; each divergence's optimum.

    Args:
        env: ``bandit`` or ``gridworld``.
        level: one of :data:`~tabular_fdiv.evaluate.LEVELS`.
        divergences: names; ``None`` for every registry row.
        top: for classes larger than ``top``, ``policies`` lists the union of
            each divergence's ``top`` best policies (ordered by the first
            divergence); smaller classes are listed whole, in class order.
        trajectory_limit: cap for ``level="trajectory"``.
        env_settings: settings for the environment (``eps``; ``eps1``, ``eps2``,
            ``horizon``, ... for the gridworld), defaults where absent.

    Returns:
        ``{"env", "level", "eps", "noise", "settings", "n_policies",
        "policies": [{"name", "divergences"}], "optimal": {key: {"policy",
        "value", "ties", ...}}}``; gridworld optima carry ``start_action`` and
        ``actions``.
    """
    level = _check_level(level)
    top = _check_top(top)
    problem = make_env(env, **{k: v for k, v in env_settings.items() if v is not None})
    result = evaluate_class(problem, level=level, divergences=divergences, trajectory_limit=trajectory_limit,
                            top=top)
    keys = list(result.optimal)
    n = result.size
    if n <= top:
        listed = list(range(n))
    else:
        chosen: set[int] = set()
        for k in keys:
            chosen.update(result.top[k][0].tolist())
        first = dict(zip(*(a.tolist() for a in result.top[keys[0]])))
        listed = sorted(chosen, key=lambda i: (first.get(i, math.inf), i))

    def value(k: str, i: int) -> float:
        if result.values is not None:
            return float(result.values[k][i])
        idx, vals = result.top[k]
        hit = np.flatnonzero(idx == i)
        return float(vals[hit[0]]) if hit.size else float("nan")

    policies = [{"name": result.name(i), "divergences": {k: value(k, i) for k in keys
                                                         if not math.isnan(value(k, i))}}
                for i in listed]
    optimal = {}
    for k in keys:
        i = result.optimal[k]
        entry: dict[str, Any] = {"policy": result.name(i), "value": value(k, i),
                                 "ties": [result.name(j) for j in result.ties[k][:100]],
                                 "n_ties": int(result.ties[k].size)}
        entry.update(grid_arrows(problem, i))
        optimal[k] = entry
    settings = dict(problem.settings)
    eps = settings.get("eps", settings.get("eps1"))
    return {"env": settings["env"], "level": level, "eps": eps, "noise": settings["noise"],
            "settings": settings, "n_policies": n, "policies": policies, "optimal": optimal}


def sweep_report(env: str = "bandit", *, eps_from: float = 0.01, eps_to: float = 0.49, steps: int = 49,
                 divergences: str | Sequence[str] | None = None, noise: str = "uniform",
                 level: str = "state_action") -> dict[str, Any]:
    """The bandit's divergences and optimum as a function of eps0 (control-noise figure).

    Returns:
        ``{"eps": [...], "optimal": {key: [policy per eps]},
        "values": {key: {policy: [...]}}}``.
    """
    if str(env).strip().lower() != "bandit":
        raise FdivError(f"env: the eps0 sweep runs on the bandit only, got {env!r}")
    if int(steps) < 1:
        raise FdivError(f"steps: must be >= 1, got {steps!r}")
    for name, v in (("eps_from", eps_from), ("eps_to", eps_to)):
        if not (math.isfinite(float(v)) and 0.0 <= float(v) <= 0.5):
            raise FdivError(f"{name}: must lie in [0, 0.5] (M needs 1 - 2 eps >= 0), got {v!r}")
    if float(eps_from) > float(eps_to):
        raise FdivError(f"eps_from: must not exceed eps_to, got {eps_from!r} > {eps_to!r}")
    eps = np.linspace(float(eps_from), float(eps_to), int(steps))
    res = sweep_bandit(eps, divergences=divergences, noise=noise, level=_check_level(level))
    values = {k: {name: v[:, j].tolist() for j, name in enumerate(res.names)} for k, v in res.values.items()}
    return {"eps": eps.tolist(), "optimal": {k: list(v) for k, v in res.optimal.items()}, "values": values}


def _load(mdp_path: str | Path, *names: tuple[str, str]) -> tuple[Any, list[np.ndarray]]:
    mdp, policies = load_mdp_json(mdp_path)
    picked = []
    for field_name, name in names:
        if name not in policies:
            raise FdivError(f"{field_name}: unknown policy {name!r} (in the file: {', '.join(policies)})")
        picked.append(policies[name])
    return mdp, picked


def occupancy_report(mdp_path: str | Path, policy: str) -> dict[str, Any]:
    """Exact distributions of one policy of an MDP file.

    Returns:
        ``{"state_per_time": [[...]] (T + 1 rows), "state": [...],
        "state_action": [[...]], "states", "actions"}``.
    """
    mdp, (pi,) = _load(mdp_path, ("policy", policy))
    return {"state_per_time": state_per_time(mdp, pi).tolist(), "state": state_distribution(mdp, pi).tolist(),
            "state_action": state_action_distribution(mdp, pi).tolist(),
            "states": list(mdp.states), "actions": list(mdp.actions)}


def divergence_report(mdp_path: str | Path, expert: str, learner: str, *,
                      divergences: str | Sequence[str] | None = None,
                      trajectory_limit: int = DEFAULT_TRAJECTORY_LIMIT,
                      mc_samples: int = 20_000, seed: int = 0) -> dict[str, Any]:
    """Every divergence between two policies of an MDP file, at three levels.

    At the trajectory level, kl, rkl, jeffreys, hellinger, pearson, neyman and
    alpha are exact at any horizon (recursions in :mod:`tabular_fdiv.trajectory`);
    the others are exact by enumeration up to ``trajectory_limit`` trajectories
    and beyond it Monte Carlo estimates (``mc_samples`` trajectories, ``seed``),
    listed under ``trajectory_estimates`` with ``"exact": false`` and ``ci95``.

    Returns:
        ``{"trajectory": {key: value}, "trajectory_estimates": {key: {"exact",
        "ci95", "samples"}}, "state_action": {...}, "state": {...}}``.
    """
    mdp, (pe, pl) = _load(mdp_path, ("expert", expert), ("learner", learner))
    divs = parse_divergences(divergences)
    out: dict[str, Any] = {"trajectory": {}, "trajectory_estimates": {}}
    exact = [d for d in divs if supports_dp(d)]
    rest = [d for d in divs if not supports_dp(d)]
    values = trajectory_table(mdp, pe, pl, exact) if exact else {}
    if rest:
        try:
            values.update(trajectory_table(mdp, pe, pl, rest, trajectory_limit=trajectory_limit))
        except FdivError:
            rng = np.random.default_rng(int(seed))
            for d in rest:
                est = monte_carlo_divergence(mdp, pe, pl, d, samples=mc_samples, rng=rng)
                values[d.key] = np.array([est.value])
                out["trajectory_estimates"][d.key] = {"exact": False, "ci95": list(est.ci95),
                                                      "samples": est.samples}
    out["trajectory"] = {d.key: float(np.asarray(values[d.key]).ravel()[0]) for d in divs}
    for level in ("state_action", "state"):
        p, q = level_distributions(mdp, pe, pl, level)
        out[level] = {k: float(v[0]) for k, v in divergence_table(p, q, divs).items()}
    return out


def optimize_report(env: str, *, divergence: str, klass: str = "deterministic", time_indexed: bool = False,
                    max_nodes: int = 100_000, **env_settings: Any) -> dict[str, Any]:
    """Global optimum of trajectory-level kl or rkl over the class, without enumeration.

    Returns:
        ``{"env", "settings", "divergence", "class", "time_indexed", "value",
        "certified", "lower_bound", "time_indexed_value", "nodes", "policy"}``;
        ``policy`` is ``{"row,col": action}`` for deterministic gridworld optima
        (per time step ``t`` under ``"per_time"`` when time-indexed) and the
        action probabilities ``[[...]]`` otherwise.
    """
    problem = make_env(env, **{k: v for k, v in env_settings.items() if v is not None})
    opt = optimize(problem, divergence, klass=klass, time_indexed=bool(time_indexed), max_nodes=int(max_nodes))
    out: dict[str, Any] = {
        "env": problem.settings["env"], "settings": dict(problem.settings), "divergence": opt.divergence,
        "class": opt.policy_class, "time_indexed": opt.time_indexed, "value": opt.value,
        "certified": opt.certified, "lower_bound": opt.lower_bound, "time_indexed_value": opt.time_indexed_value,
        "nodes": opt.nodes,
    }
    pc = problem.policy_class
    labels = problem.mdp.states
    if opt.choices is not None and problem.grid_shape is not None:
        def grid(choice: np.ndarray) -> dict[str, str]:
            return {labels[s]: GRID_ACTIONS[int(k)] for s, k in enumerate(choice) if pc.sizes[s] == 4}
        if opt.time_indexed:
            out["policy"] = {"per_time": [grid(c) for c in opt.choices]}
        else:
            out["policy"] = grid(opt.choices)
            out["policy_name"] = pc.name(opt.choices)
    elif opt.choices is not None:
        names = [pc.labels[s][int(k)] for s, k in enumerate(np.atleast_2d(opt.choices)[0])]
        out["policy"] = names
    else:
        out["policy"] = opt.policy.tolist()
    return out


def estimate_report(env: str, *, divergences: str | Sequence[str] | None = "kl,rkl,js", samples: int = 1000,
                    repeats: int = 20, estimator: str = "tabular", seed: int = 0, mode: str = "rollouts",
                    max_policies: int = 200, percentile: float = 1.0, **env_settings: Any) -> dict[str, Any]:
    """H2: sample estimates against the true state-action divergence for every policy of a class.

    Returns:
        ``{"env", "samples", "repeats", "estimator", "mode", "seed", "results":
        [{"policy", "divergence", "true", "estimate_mean", "estimate_std",
        "true_normalised", "estimate_normalised"}], "preferred": {key: [policy]},
        "summary": {key: {...}}}``; normalised values are divided by the largest
        finite value over the policies.
    """
    from .estimation import _normalise, h2_experiment, h2_summary

    problem = make_env(env, **{k: v for k, v in env_settings.items() if v is not None})
    res = h2_experiment(problem, divergences=divergences, samples=samples, repeats=repeats, estimator=estimator,
                        seed=seed, mode=mode, max_policies=max_policies, percentile=percentile)
    results = []
    for key in res.divergences:
        mean, std = res.mean(key), res.std(key)
        tn, en = _normalise(res.true[key]), _normalise(mean)
        for i, name in enumerate(res.names):
            results.append({"policy": name, "divergence": key, "true": float(res.true[key][i]),
                            "estimate_mean": float(mean[i]), "estimate_std": float(std[i]),
                            "true_normalised": float(tn[i]), "estimate_normalised": float(en[i])})
    return {"env": problem.settings["env"], "samples": res.samples, "repeats": res.repeats,
            "estimator": res.estimator, "mode": res.mode, "seed": res.seed, "n_policies": len(res.names),
            "class_size": problem.policy_class.size, "results": results,
            "preferred": {k: [res.names[i] for i in v] for k, v in res.preferred.items()},
            "summary": h2_summary(res)}


def landscape_report(env: str, *, divergences: str | Sequence[str] | None = "rkl,js,kl", points: int = 721,
                     mapping: str = "abc", level: str = "state_action", **env_settings: Any) -> dict[str, Any]:
    """Exact landscape of each divergence along the policy angle, with classified local minima.

    Returns:
        ``{"env", "mapping", "level", "theta": [...], "values": {key: [...]},
        "local_minima": {key: [{"theta", "value", "kind", "mode", "share"}]},
        "reference": [...] or null}`` (gridworld: a slice along the start state's
        angle, the other angles pointing at the expert's actions).
    """
    from .learning import landscape

    problem = make_env(env, **{k: v for k, v in env_settings.items() if v is not None})
    res = landscape(problem, divergences=divergences, points=points, mapping=mapping, level=level)
    return {"env": problem.settings["env"], "mapping": mapping if problem.settings["env"] == "bandit" else None,
            "level": level, "theta": res.theta.tolist(), "values": {k: v.tolist() for k, v in res.values.items()},
            "local_minima": res.local_minima, "reference": None if res.reference is None else res.reference.tolist()}


def train_report(env: str, *, algo: str, iterations: int | None = None, samples: int | None = None,
                 seed: int = 0, init: float | None = None, exact: bool = False, mapping: str = "abc",
                 **env_settings: Any) -> dict[str, Any]:
    """One training run: exact divergences per iteration, the final policy, collapse.

    Returns:
        ``{"algo", "env", "seed", "iterations": [{"iteration", "divergences"}],
        "final_policy": [[...]], "collapsed", "mode", "share", "theta", "extras"}``.
    """
    from .learning import train

    problem = make_env(env, **{k: v for k, v in env_settings.items() if v is not None})
    kw: dict[str, Any] = {"seed": int(seed)}
    if iterations is not None:
        kw["iterations"] = int(iterations)
    if samples is not None:
        kw["samples"] = int(samples)
    if init is not None:
        kw["init"] = init
    if algo != "dre":
        kw["mapping"] = mapping
        if algo != "dagger":
            kw["exact"] = bool(exact)
    r = train(problem, algo, **kw)
    extras = {k: v for k, v in r.extras.items()}
    return {"algo": r.algo, "env": r.env, "seed": r.seed, "iterations": r.history,
            "final_policy": r.final_policy.tolist(), "collapsed": r.collapsed, "mode": r.mode, "share": r.share,
            "theta": None if r.theta is None else r.theta.tolist(), "extras": extras}


def h3_report(env: str, *, algos: str = "rkl-vim,js-vim,kl-vim", seeds: int = 20, iterations: int = 200,
              samples: int = 500, exact: bool = True, mapping: str = "abc", **env_settings: Any) -> dict[str, Any]:
    """H3: the share of runs (seeds, random initial angles) whose final policy collapses.

    Returns:
        ``{"env", "mapping", "exact", "seeds", "iterations", "results": {algo:
        {"collapsed", "modes", "runs", "final": [...]}}}``.
    """
    from .learning import ALGORITHMS, h3_experiment

    names = [a.strip().lower() for a in str(algos).split(",") if a.strip()]
    for a in names:
        if a not in ALGORITHMS:
            raise FdivError(f"algo: unknown algorithm {a!r} (known: {', '.join(ALGORITHMS)})")
    if int(seeds) < 1 or int(iterations) < 1:
        raise FdivError(f"seeds, iterations: must be >= 1, got {seeds!r}, {iterations!r}")
    problem = make_env(env, **{k: v for k, v in env_settings.items() if v is not None})
    res = h3_experiment(problem, algos=names, seeds=int(seeds), iterations=int(iterations), samples=int(samples),
                        exact=bool(exact), mapping=mapping)
    return {"env": problem.settings["env"], "mapping": mapping, "exact": bool(exact), "seeds": int(seeds),
            "iterations": int(iterations), "results": res}


#: Registry names, re-exported for the command line's help text.
DIVERGENCE_NAMES = NAMES
