"""JSON-ready reports behind the ``fdiv`` commands: one function per command.

Each function builds the problem (:func:`~tabular_fdiv.problems.registry.make_problem`:
``env`` a name or gymnasium id, or ``mdp`` a JSON file, with the factory's
options), runs the computation and returns plain Python data (dicts, lists,
floats, strings) in the shape the command prints with ``--json``; floats stay
floats here (``inf`` included) and :func:`jsonable` turns infinities into the
strings ``"inf"`` / ``"-inf"``.  Every report carries ``"problem"``
(:meth:`~tabular_fdiv.problems.record.Problem.describe`) and ``"env"`` (its kind).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, cast

import numpy as np

from tabular_fdiv.analysis.evaluate import (
    LEVELS,
    divergence_table,
    evaluate_class,
    level_distributions,
    sweep_eps,
    trajectory_table,
)
from tabular_fdiv.divergences import NAMES, get_divergence, parse_divergences
from tabular_fdiv import inputs, outputs
from tabular_fdiv.errors import FdivError
from tabular_fdiv.occupancy import (
    DEFAULT_TRAJECTORY_LIMIT,
    average_state,
    state_per_time,
)
from tabular_fdiv.policy import ProductClass
from tabular_fdiv.problems.files import problem_to_json
from tabular_fdiv.problems.record import Problem, check_int, json_count
from tabular_fdiv.problems.registry import make_problem
from tabular_fdiv.resources import PY_FLOAT, require
from tabular_fdiv.trajectory import monte_carlo_divergence, supports_dp

__all__ = [
    "jsonable",
    "problem_report",
    "divergence_names",
    "enumerate_report",
    "sweep_report",
    "occupancy_report",
    "divergence_report",
    "optimize_report",
    "estimate_report",
    "landscape_report",
    "train_report",
    "h3_report",
    "export_report",
    "MAX_ENUMERATE_CLASS",
]

#: Largest class ``fdiv enumerate`` evaluates (beyond it: ``fdiv optimize``).
MAX_ENUMERATE_CLASS = 1 << 24
#: Largest array a report prints as nested lists; beyond it the field is ``null``, ``omitted`` says why, and
#: ``--npz FILE`` (``npz=``) writes every array exactly in binary.
REPORT_ENTRIES = 1_000_000


class Arrays:
    """The arrays of one report: printed where small, all of them written to an ``.npz`` file if asked.

    ``put(out, key, arr)`` sets ``out[key]`` to ``arr.tolist()`` when ``arr`` has at
    most :data:`REPORT_ENTRIES` entries (or ``full``), else to ``None`` with a line
    in ``out["omitted"]``; :meth:`write` then saves every array under its
    ``name`` (atomically: a temporary file renamed into place).
    """

    def __init__(self, npz: str | Path | None, *, full: bool = False, force: bool = False) -> None:
        self.dest = None if npz is None else outputs.output_file(npz, "npz", force=force, suffix=".npz")
        self.path = None if self.dest is None else self.dest.path
        self.full = bool(full)
        self.arrays: dict[str, np.ndarray] = {}

    def put(self, out: dict[str, Any], key: str, arr: np.ndarray, name: str | None = None) -> None:
        arr = np.asarray(arr)
        if self.path is not None:
            self.arrays[name or key] = arr
        if self.full or arr.size <= REPORT_ENTRIES:
            require("per-time" if self.full else key, float(arr.size) * PY_FLOAT,
                    f"printing {arr.size} entries of {key}")
            out[key] = arr.tolist()
        else:
            out[key] = None
            out.setdefault("omitted", {})[key] = (f"{' x '.join(map(str, arr.shape))} = {arr.size} entries, over "
                                                  f"{REPORT_ENTRIES}; --npz FILE writes every array")

    def write(self, out: dict[str, Any]) -> None:
        if self.dest is None:
            return
        savez: Any = np.savez  # numpy's stub reads the arrays' keywords as its own allow_pickle
        with self.dest.open("wb") as f:
            savez(f, **self.arrays)
        out["npz"] = {"path": str(self.path), "arrays": sorted(self.arrays)}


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


def problem_report(env: str | None = None, mdp: str | Path | None = None,
                   env_options: Mapping[str, Any] | None = None) -> Problem:
    """The problem a command runs on: ``env`` (name or gymnasium id) or ``mdp`` (a JSON file), with options.

    A repeatable option (``--obstacle``, ``--env-arg``) that lists one value twice is refused.
    """
    options = dict(env_options or {})
    for k, v in options.items():
        if isinstance(v, (list, tuple)) and all(isinstance(x, str) for x in v):
            inputs.distinct(k, [x.strip() for x in v], got=list(v))
    return make_problem(env, mdp=mdp, **options)


def divergence_names(divergences: str | Sequence[Any] | None) -> str | list[Any] | None:
    """The ``--divergence`` names as a list (``None`` and ``"all"`` as they are: every row, or the command's
    default), refusing an empty item and a divergence named twice (``kl,kl``, ``kl,KL``, ``alpha=2,alpha=2.0``):
    the names are looked up (an unknown one refused) and compared by their registry key."""
    if divergences is None or (isinstance(divergences, str) and divergences.strip().lower() == "all"):
        return divergences
    if not isinstance(divergences, str) and not all(isinstance(d, str) for d in divergences):
        return inputs.distinct("divergence", list(divergences), key=lambda d: get_divergence(d).key)
    names = inputs.items("divergence", divergences)
    return inputs.distinct("divergence", names, key=lambda n: get_divergence(n).key, got=divergences)


def _head(problem: Problem) -> dict[str, Any]:
    out: dict[str, Any] = {"env": problem.kind, "problem": problem.describe()}
    if problem.layout is not None:
        out["layout"] = problem.layout.to_dict() | {"states": list(problem.mdp.states)}
    return out


def _check_level(level: str) -> str:
    if level not in LEVELS:
        raise FdivError(f"level: unknown level {level!r} (known: {', '.join(LEVELS)})")
    return level


def _positive(name: str, value: Any) -> int:
    return check_int(name, value, 1)


def choice_actions(problem: Problem, choice: np.ndarray) -> dict[str, Any]:
    """For a deterministic-class policy on a grid: ``start_action`` and ``{state label: action}`` per free state."""
    pc = problem.policy_class
    if problem.layout is None or not isinstance(pc, ProductClass):
        return {}
    actions = {problem.mdp.states[s]: pc.labels[s][int(k)] for s, k in enumerate(choice) if pc.sizes[s] > 1}
    out: dict[str, Any] = {"actions": actions}
    start = problem.layout.start
    if start is not None and pc.sizes[start] > 1:
        out["start_action"] = pc.labels[start][int(choice[start])]
    return out


def enumerate_report(env: str | None = None, mdp: str | Path | None = None,
                     env_options: Mapping[str, Any] | None = None, *, level: str = "state_action",
                     divergences: str | Sequence[str] | None = None, top: int = 10,
                     trajectory_limit: int = DEFAULT_TRAJECTORY_LIMIT,
                     progress: Any = None) -> dict[str, Any]:
    """H1: evaluate a whole policy class exactly; each divergence's optimum.

    Args:
        env, mdp, env_options: the problem (see :func:`problem_report`).
        level: one of :data:`~tabular_fdiv.analysis.evaluate.LEVELS`.
        divergences: names; ``None`` for every registry row.
        top: for classes larger than ``top``, ``policies`` lists the union of
            each divergence's ``top`` best policies (ordered by the first
            divergence); smaller classes are listed whole, in class order.
        trajectory_limit: cap for ``level="trajectory"``.
        progress: ``progress(done, total)`` after each batch of policies.

    Returns:
        ``{"env", "problem", "level", "eps", "noise", "n_policies", "policies":
        [{"name", "divergences"}], "optimal": {key: {"policy", "value",
        "ties", "n_ties", ...}}}``; grid optima carry ``start_action`` and
        ``actions``.

    Raises:
        FdivError: classes beyond :data:`MAX_ENUMERATE_CLASS` policies (the
            message names the size and points to ``fdiv optimize``).
    """
    level = _check_level(level)
    top = _positive("top", top)
    trajectory_limit = _positive("trajectory_limit", trajectory_limit)
    divs = parse_divergences(divergence_names(divergences))
    problem = problem_report(env, mdp, env_options)
    n = problem.policy_class.size
    if n > MAX_ENUMERATE_CLASS:
        raise FdivError(f"policy class: {json_count(n)} policies exceed the enumeration limit {MAX_ENUMERATE_CLASS:,}; "
                        "fdiv optimize finds optima without enumerating the class")
    top = min(top, n)  # beyond the class size, the class size
    result = evaluate_class(problem, level=level, divergences=divs, trajectory_limit=trajectory_limit, top=top,
                            progress=progress)
    keys = list(result.optimal)
    if n <= top:
        listed = list(range(n))
    else:
        chosen: set[int] = set()
        for k in keys:
            chosen.update(result.top[k][0].tolist())
        first = dict(zip(*(a.tolist() for a in result.top[keys[0]])))
        listed = sorted(chosen, key=lambda i: (first.get(i, math.inf), i))

    def value(k: str, i: int) -> float | None:
        if result.values is not None:
            return float(result.values[k][i])
        idx, vals = result.top[k]
        hit = np.flatnonzero(idx == i)
        return float(vals[hit[0]]) if hit.size else None

    policies = [{"name": result.name(i), "divergences": {k: v for k in keys if (v := value(k, i)) is not None}}
                for i in listed]
    optimal = {}
    pc = problem.policy_class
    for k in keys:
        i = result.optimal[k]
        entry: dict[str, Any] = {"policy": result.name(i), "value": value(k, i),
                                 "ties": [result.name(j) for j in result.ties[k][:100]],
                                 "n_ties": int(result.ties[k].size)}
        if isinstance(pc, ProductClass):
            entry.update(choice_actions(problem, pc.choices(i)))
        optimal[k] = entry
    spec = problem.class_spec
    return _head(problem) | {"level": level, "eps": None if spec is None else spec.eps,
                             "noise": None if spec is None else spec.noise, "n_policies": n,
                             "policies": policies, "optimal": optimal}


def sweep_report(env: str | None = None, mdp: str | Path | None = None,
                 env_options: Mapping[str, Any] | None = None, *, eps_from: float | None = None,
                 eps_to: float | None = None, steps: int | None = None,
                 divergences: str | Sequence[str] | None = None,
                 level: str = "state_action", exact: bool = False, progress: Any = None) -> dict[str, Any]:
    """A problem's divergences and optimum as a function of its control noise (the control-noise figure).

    The grid is ``linspace(eps_from, eps_to, steps)`` (defaults 0.01, 0.49, 49) rounded to 12 decimals
    (no float noise such as 0.060000000000000005).

    ``exact=True`` (the bandit only): instead of a grid, the exact switch points of the optimum over
    eps0 in [0, 0.5] by root finding (:func:`~tabular_fdiv.paper.h1.bandit_switch_points`), under the
    noise model given (``env_options["noise"]``) or every model; the grid options are refused.

    Returns:
        ``{"env", "problem", "eps": [...], "optimal": {key: [policy per eps]},
        "optimal_values": {key: [...]}, "values": {key: {policy: [...]}}}``
        (``values`` for classes up to :data:`~tabular_fdiv.analysis.evaluate.SWEEP_LIST` policies); with
        ``exact``: ``{"env", "problem", "exact": true, "level", "domain", "policies", "step",
        "noise": {model: {key: {"switch_points": [{"eps", "from", "to"}], "intervals": [{"lo", "hi",
        "optimum", "tied"}], "ends": [...]}}}}``.
    """
    divergences = divergence_names(divergences)
    if exact:
        given = [f"--{n.replace('_', '-')}" for n, v in (("eps_from", eps_from), ("eps_to", eps_to), ("steps", steps))
                 if v is not None]
        if given:
            raise FdivError(f"exact: {', '.join(given)} {'does' if len(given) == 1 else 'do'} not apply with "
                            "--exact (it finds the switch points over all of [0, 0.5] by root finding)")
        problem = problem_report(env, mdp, env_options)
        if problem.kind != "bandit":
            raise FdivError(f"exact: --exact computes switch points for the bandit only (got {problem.kind})")
        from tabular_fdiv.paper.h1 import bandit_switch_points

        noise = (env_options or {}).get("noise")
        sp = bandit_switch_points(divergences, noises=None if noise is None else [noise], level=_check_level(level))
        return _head(problem) | {"exact": True} | sp.to_dict()
    eps_from = 0.01 if eps_from is None else eps_from
    eps_to = 0.49 if eps_to is None else eps_to
    steps = _positive("steps", 49 if steps is None else steps)
    if steps > 10_000:
        raise FdivError(f"steps: at most 10000 values (got {steps})")
    eps_from, eps_to = inputs.probability("eps_from", eps_from), inputs.probability("eps_to", eps_to)
    if float(eps_from) > float(eps_to):
        raise FdivError(f"eps_from: must not exceed eps_to (got {eps_from!r} > {eps_to!r})")
    problem = problem_report(env, mdp, env_options)
    if "eps" not in problem.settings.option_names():
        raise FdivError(f"eps: {problem.kind} problems have no control noise to sweep")
    for name, v in (("eps_from", eps_from), ("eps_to", eps_to)):  # the factory's own range, before any work
        try:
            replace(cast(Any, problem.settings), eps=float(v))
        except FdivError as e:
            raise FdivError(f"{name}: {str(e).split(': ', 1)[1]}") from None
    eps = np.round(np.linspace(float(eps_from), float(eps_to), steps), 12)
    return _head(problem) | sweep_eps(problem, eps.tolist(), divergences=divergences, level=_check_level(level),
                                      progress=progress).to_dict()


def named_policy(problem: Problem, name: str, field_name: str = "policy") -> np.ndarray:
    """A policy of a problem by name: a named policy (``expert``, ``uniform``, a file's) or one of its class."""
    if name in problem.named_policies:
        return problem.named_policies[name]
    pc = problem.policy_class
    if isinstance(pc, ProductClass) and pc.size > (1 << 20):
        raise FdivError(f"{field_name}: unknown policy {name!r} (named: {', '.join(problem.named_policies)}; "
                        f"the class's {json_count(pc.size)} policies are too many to search by name)")
    policies = problem.policies
    if name in policies.names:
        return policies.pi[policies.names.index(name)]
    known = list(problem.named_policies) + list(policies.names[:10])
    raise FdivError(f"{field_name}: unknown policy {name!r} (known: {', '.join(known)}"
                    f"{', ...' if len(policies.names) > 10 else ''})")


def occupancy_report(env: str | None = None, mdp: str | Path | None = None,
                     env_options: Mapping[str, Any] | None = None, *, policy: str = "expert",
                     per_time: bool = False, npz: str | Path | None = None, force: bool = False) -> dict[str, Any]:
    """Exact distributions of one policy of a problem (see :func:`named_policy`).

    Arrays over :data:`REPORT_ENTRIES` entries are not printed (``null``, with the
    reason under ``omitted``) unless ``per_time``; ``npz`` writes all three to an
    ``.npz`` file (``state_per_time[t, s]``, ``state[s]``, ``state_action[s, a]``).

    Returns:
        ``{"env", "problem", "policy", "state_per_time": [[...]] (T + 1 rows),
        "state": [...], "state_action": [[...]], "states", "actions"}`` (and
        ``omitted``, ``npz`` where they apply).
    """
    arrays = Arrays(npz, full=per_time, force=force)
    problem = problem_report(env, mdp, env_options)
    pi = named_policy(problem, policy)
    m = problem.mdp
    rho_t = state_per_time(m, pi)
    out = _head(problem) | {"policy": policy}
    arrays.put(out, "state_per_time", rho_t)
    rho = average_state(rho_t)
    arrays.put(out, "state", rho)
    arrays.put(out, "state_action", rho[:, None] * pi)
    arrays.write(out)
    return out | {"states": list(m.states), "actions": list(m.actions)}


def divergence_report(env: str | None = None, mdp: str | Path | None = None,
                      env_options: Mapping[str, Any] | None = None, *, expert: str = "expert", learner: str,
                      divergences: str | Sequence[str] | None = None,
                      trajectory_limit: int = DEFAULT_TRAJECTORY_LIMIT,
                      mc_samples: int = 20_000, seed: int = 0) -> dict[str, Any]:
    """Every divergence between two policies of a problem, at three levels.

    At the trajectory level, kl, rkl, jeffreys, hellinger, pearson, neyman and
    alpha are exact at any horizon (recursions in :mod:`tabular_fdiv.trajectory`);
    the others are exact by enumeration up to ``trajectory_limit`` trajectories
    and beyond it Monte Carlo estimates (``mc_samples`` trajectories, ``seed``),
    listed under ``trajectory_estimates`` with ``"exact": false`` and ``ci95``.

    Returns:
        ``{"env", "problem", "trajectory": {key: value}, "trajectory_estimates":
        {key: {"exact", "ci95", "mc_samples"}}, "state_action": {...}, "state": {...}}``.
    """
    trajectory_limit = _positive("trajectory_limit", trajectory_limit)
    mc_samples = _positive("mc_samples", mc_samples)
    seed = inputs.integer("seed", seed, 0)
    divs = parse_divergences(divergence_names(divergences))
    problem = problem_report(env, mdp, env_options)
    pe, pl = named_policy(problem, expert, "expert-policy"), named_policy(problem, learner, "learner")
    m = problem.mdp
    out: dict[str, Any] = _head(problem) | {"expert_policy": expert, "learner_policy": learner,
                                            "trajectory": {}, "trajectory_estimates": {}}
    exact = [d for d in divs if supports_dp(d)]
    rest = [d for d in divs if not supports_dp(d)]
    values = trajectory_table(m, pe, pl, exact) if exact else {}
    if rest:
        try:
            values.update(trajectory_table(m, pe, pl, rest, trajectory_limit=trajectory_limit))
        except FdivError:
            rng = np.random.default_rng(int(seed))
            for d in rest:
                est = monte_carlo_divergence(m, pe, pl, d, samples=mc_samples, rng=rng)
                values[d.key] = np.array([est.value])
                out["trajectory_estimates"][d.key] = {"exact": False, "ci95": list(est.ci95),
                                                      "mc_samples": est.samples}
    out["trajectory"] = {d.key: float(np.asarray(values[d.key]).ravel()[0]) for d in divs}
    for lv in ("state_action", "state"):
        p, q = level_distributions(m, pe, pl, lv)
        out[lv] = {k: float(v[0]) for k, v in divergence_table(p, q, divs).items()}
    return out


#: What one coefficient of the occupancy program's flow map costs: the map ``x_t(s, a) -> n_{t+1}(s')`` has
#: ``T x (S * A) x S`` coefficients as cvxpy canonicalises it (the parameterised occupancy X = FREE V + PIN n
#: times P, dense in ``s'`` whether the MDP is stored dense or sparse), and they dominate the program's memory.
#: Peak traced memory of ``fdiv optimize --class stochastic --time-indexed`` (kl, js, tv, rkl alike) on
#: gridworlds: 3x3 T = 10, 20, 40: 2.31, 3.64, 6.40 MB (421 B a coefficient over the base); 5x5 T = 10, 20:
#: 11.6, 23.2 MB (465 B); 10x10 T = 5 (dense P): 79.0 MB (395 B); 20x20 T = 5 (sparse P, 6,372 non-zeros):
#: 1,248 MB (390 B).  The previous model, 32 KiB an occupancy entry, was 2.8-7.3x these peaks on small
#: grids and 0.21x on the 20x20 one (it grows with S^2 A T, not S A T).
CVX_BYTES_PER_FLOW_COEFFICIENT = 400
#: The program's memory at any size (cvxpy's structures; the 3x3 grid's intercept: 0.95 MB).
CVX_BASE_BYTES = 1 << 20


def cvx_program_bytes(horizon: int, n_states: int, n_actions: int) -> float:
    """The estimated peak memory of one occupancy program (:data:`CVX_BYTES_PER_FLOW_COEFFICIENT`)."""
    return CVX_BASE_BYTES + float(horizon) * n_states * n_actions * n_states * CVX_BYTES_PER_FLOW_COEFFICIENT

#: The levels ``fdiv optimize`` answers at: the paper's objective (state-action, by convex programs) and the
#: trajectory (kl and rkl, by exact recursions).
OPTIMIZE_LEVELS = ("state_action", "trajectory")


def optimize_report(env: str | None = None, mdp: str | Path | None = None,
                    env_options: Mapping[str, Any] | None = None, *, divergences: str | Sequence[str],
                    level: str = "state_action", klass: str = "deterministic", time_indexed: bool = False,
                    max_nodes: int | None = None, time_limit: float | None = None,
                    progress: Any = None, npz: str | Path | None = None, force: bool = False) -> dict[str, Any]:
    """Global optima over the class without enumerating it, certified, for each divergence.

    * ``level="state_action"`` (the paper's objective, the default):
      ``--class deterministic`` (stationary, one option per state) is a
      best-first branch and bound with the convex program over occupancy
      measures as its bound (:func:`~tabular_fdiv.analysis.certify.certified_optimum`,
      every registry divergence); ``--class stochastic --time-indexed`` is the
      convex program itself, exact (:func:`~tabular_fdiv.analysis.certify.occupancy_program`).
      Stationary stochastic policies are not a convex program at this level,
      and time-indexed deterministic ones are not searched: both are refused.
    * ``level="trajectory"``: kl and rkl by exact recursions
      (:func:`~tabular_fdiv.analysis.optimize.optimize`), any class and time indexing.

    Returns:
        ``{"env", "problem", "level", "class", "time_indexed", "optima": {key:
        {"divergence", "level", "class", "time_indexed", "value", "lower_bound",
        "certified", "policy" ([S][A], or [T][S][A] when time-indexed; executed,
        noise included), "policy_name", "ties", "nodes", "seconds", "solver", ...}}}``;
        deterministic optima on a grid carry ``actions`` (and ``start_action``), or
        ``per_time`` actions when time-indexed.  Arrays over :data:`REPORT_ENTRIES`
        entries are ``null`` (``omitted`` says why); ``npz`` writes every optimum's
        ``<key>.policy`` (and ``<key>.choices[t, s]``) to an ``.npz`` file.
    """
    from tabular_fdiv.analysis.optimize import CLASSES, optimizable

    if level not in OPTIMIZE_LEVELS:
        raise FdivError(f"level: unknown level {level!r} (known: {', '.join(OPTIMIZE_LEVELS)})")
    if klass not in CLASSES:
        raise FdivError(f"class: unknown class {klass!r} (known: {', '.join(CLASSES)})")
    divs = parse_divergences(divergence_names(divergences))
    if level == "trajectory":
        bad = [d.key for d in divs if optimizable(d) is None]
        if bad:
            raise FdivError(f"divergence: the trajectory level has exact optima for kl and rkl, got {', '.join(bad)} "
                            "(every divergence: --level state_action)")
        if time_limit is not None:
            raise FdivError("time-limit: applies to --level state_action only")
    elif klass == "stochastic" and not time_indexed:
        raise FdivError("class: stationary stochastic policies do not form a convex program at the state-action "
                        "level (stationarity couples the times bilinearly); use --time-indexed (exact) or "
                        "--class deterministic (certified)")
    elif klass == "deterministic" and time_indexed:
        raise FdivError("time-indexed: the state-action search covers stationary deterministic policies; "
                        "time-indexed ones: --class stochastic --time-indexed (their convex optimum)")
    max_nodes = None if max_nodes is None else _positive("max_nodes", max_nodes)
    deadline = None
    if time_limit is not None:  # one budget for the whole command: building the problem and every divergence
        time_limit = inputs.number("time_limit", time_limit, lo=0.0, hi=86_400.0, lo_open=True)
        deadline = time.perf_counter() + time_limit
    arrays = Arrays(npz, force=force)
    problem = problem_report(env, mdp, env_options)
    optima = {}
    for d in divs:
        if level == "trajectory":
            entry = _trajectory_optimum(problem, d.key, klass, bool(time_indexed), max_nodes, progress, arrays)
        else:
            left = None if deadline is None else max(deadline - time.perf_counter(), 1e-3)
            entry = _state_action_optimum(problem, d, klass, max_nodes, left, arrays)
        optima[d.key] = {"divergence": d.key, "level": level, "class": klass,
                         "time_indexed": bool(time_indexed)} | entry
    out = _head(problem) | {"level": level, "class": klass, "time_indexed": bool(time_indexed), "optima": optima}
    arrays.write(out)
    return out


def _trajectory_optimum(problem: Problem, key: str, klass: str, time_indexed: bool, max_nodes: int | None,
                        progress: Any, arrays: Arrays) -> dict[str, Any]:
    from tabular_fdiv.analysis.optimize import optimize

    t0 = time.perf_counter()
    opt = optimize(problem, key, klass=klass, time_indexed=time_indexed,
                   **({} if max_nodes is None else {"max_nodes": max_nodes}), progress=progress)
    out: dict[str, Any] = {"value": opt.value, "lower_bound": opt.lower_bound, "certified": opt.certified}
    arrays.put(out, "policy", opt.policy, f"{key}.policy")
    out |= {"nodes": opt.nodes, "seconds": time.perf_counter() - t0,
            "solver": "backward induction" + (" and branch and bound" if opt.nodes else ""),
            "ties": [], "time_indexed_value": opt.time_indexed_value}
    pc = problem.policy_class
    if opt.choices is not None and opt.time_indexed:
        if arrays.path is not None:
            arrays.arrays[f"{key}.choices"] = np.asarray(opt.choices)
        if problem.layout is not None and np.size(opt.choices) <= REPORT_ENTRIES:
            out["per_time"] = [choice_actions(problem, c)["actions"] for c in opt.choices]
        elif problem.layout is not None:
            out.setdefault("omitted", {})["per_time"] = (f"{np.size(opt.choices)} actions, over {REPORT_ENTRIES}; "
                                                         "--npz FILE writes the choices")
    elif opt.choices is not None and isinstance(pc, ProductClass):
        out["policy_name"] = pc.name(opt.choices)
        out |= choice_actions(problem, opt.choices)
    return out


def _state_action_optimum(problem: Problem, d: Any, klass: str, max_nodes: int | None,
                          time_limit: float | None, arrays: Arrays) -> dict[str, Any]:
    from tabular_fdiv.analysis import certify

    m = problem.mdp
    require("horizon", cvx_program_bytes(m.horizon, m.n_states, m.n_actions),
            f"a convex program over {m.horizon} x {m.n_states} x {m.n_actions} occupancy entries "
            f"({m.horizon} x {m.n_states * m.n_actions} x {m.n_states} flow coefficients)")
    if klass == "stochastic":
        r = certify.occupancy_program(problem, d, time_limit=time_limit)
        out: dict[str, Any] = {"value": r.exact_value, "lower_bound": r.lower_bound, "certified": bool(
            abs(r.exact_value - r.lower_bound) <= 1e-7 * max(1.0, abs(r.exact_value)))}
        arrays.put(out, "policy", r.policy, f"{d.key}.policy")
        return out | {"nodes": 1, "seconds": r.seconds, "solver": r.solver, "status": r.status,
                      "duality_gap": r.duality_gap, "ties": []}
    kw: dict[str, Any] = {}
    if max_nodes is not None:
        kw["max_nodes"] = max_nodes
    if time_limit is not None:
        kw["time_limit"] = float(time_limit)
    c = certify.certified_optimum(problem, d, **kw)
    pc = problem.policy_class
    if not isinstance(pc, ProductClass):  # certified_optimum searches per-state classes only
        raise inputs.fail("class", "the state-action search needs a per-state class", got=type(pc).__name__)
    choice = np.asarray(c.choices)
    out = {"value": c.value, "lower_bound": c.lower_bound, "certified": c.certified}
    arrays.put(out, "policy", c.policy, f"{d.key}.policy")
    return out | {"policy_name": c.name, "ties": [pc.name(np.asarray(t)) for t in c.ties[:100]],
                  "nodes": c.nodes, "evaluations": c.evaluations, "seconds": c.seconds,
                  "solver": "convex programs (cvxpy) in branch and bound", "stopped": c.stopped
                  } | choice_actions(problem, choice)


def estimate_report(env: str | None = None, mdp: str | Path | None = None,
                    env_options: Mapping[str, Any] | None = None, *,
                    divergences: str | Sequence[str] | None = "kl,rkl,js", samples: int = 1000,
                    repeats: int = 20, estimator: str = "tabular", seed: int = 0, mode: str = "rollouts",
                    max_policies: int = 200, percentile: float = 1.0, progress: Any = None) -> dict[str, Any]:
    """H2: sample estimates against the true state-action divergence for every policy of a class.

    Returns:
        ``{"env", "problem", "samples", "repeats", "estimator", "mode", "seed",
        "n_policies", "class_size", "results": [{"policy", "divergence", "true",
        "estimate_mean", "estimate_std", "true_normalised", "estimate_normalised"}],
        "preferred": {key: [policy]}, "summary": {key: {...}}}``; normalised
        values are ``(x - f(1))`` divided by its largest finite value over the policies.
    """
    from tabular_fdiv.analysis.estimation import SAMPLING_MODES, get_estimator

    seed = inputs.integer("seed", seed, 0)  # every option parsed before the experiment's modules load
    samples, repeats = inputs.integer("samples", samples, 1), inputs.integer("repeats", repeats, 1)
    max_policies = inputs.integer("max_policies", max_policies, 1)
    mode = inputs.choice("mode", mode, SAMPLING_MODES)
    estimator = get_estimator(estimator).name
    divergences = divergence_names(divergences)
    problem = problem_report(env, mdp, env_options)
    from tabular_fdiv.paper.h2 import h2_experiment

    res = h2_experiment(problem, divergences=divergences, samples=samples, repeats=repeats, estimator=estimator,
                        seed=seed, mode=mode, max_policies=max_policies, percentile=percentile, progress=progress)
    return _head(problem) | res.to_dict() | {"class_size": problem.policy_class.size}


def landscape_report(env: str | None = None, mdp: str | Path | None = None,
                     env_options: Mapping[str, Any] | None = None, *,
                     divergences: str | Sequence[str] | None = "rkl,js,kl", points: int = 721,
                     mapping: str | None = None, level: str = "state_action") -> dict[str, Any]:
    """Exact landscape of each divergence along the policy angle, with classified local minima.

    Returns:
        ``{"env", "problem", "mapping", "level", "dim", "theta": [...], "values":
        {key: [...]}, "local_minima": {key: [{"theta", "value", "kind", "mode",
        "share"}]}, "reference": [...] or null}`` (families with more than one
        parameter: a slice through the start state, the others at the reference).
    """
    from tabular_fdiv.analysis.learning import landscape

    points = inputs.integer("points", points, None, 1_000_000)
    divergences = divergence_names(divergences)
    problem = problem_report(env, mdp, env_options)
    res = landscape(problem, divergences=divergences, points=points, mapping=mapping, level=level)
    return _head(problem) | {"mapping": mapping if "mapping" in problem.family_options else None,
                             "level": level} | res.to_dict()


def train_report(env: str | None = None, mdp: str | Path | None = None,
                 env_options: Mapping[str, Any] | None = None, *, algo: str, progress: Any = None,
                 **options: Any) -> dict[str, Any]:
    """One training run: exact divergences per iteration, the final policy, collapse.

    ``options`` are the algorithm's (``iterations``, ``samples``, ``seed``,
    ``init``, ``exact``, ``mapping``, ...); one it does not accept is refused.

    Returns:
        ``{"algo", "env", "problem", "seed", "iterations": [{"iteration",
        "divergences"}], "final_policy": [[...]], "collapsed", "mode", "share",
        "theta", "extras"}``.
    """
    from tabular_fdiv.analysis.learning import train

    problem = problem_report(env, mdp, env_options)
    r = train(problem, algo, progress=progress, **options)
    return _head(problem) | r.to_dict()


def h3_report(env: str | None = None, mdp: str | Path | None = None,
              env_options: Mapping[str, Any] | None = None, *, algos: str = "rkl-vim,js-vim,kl-vim",
              seeds: int = 20, iterations: int = 200, samples: int = 500, exact: bool = True,
              mapping: str | None = None, progress: Any = None) -> dict[str, Any]:
    """H3: the share of runs (seeds, random initial angles) whose final policy collapses.

    Returns:
        ``{"env", "problem", "mapping", "exact", "seeds", "iterations", "results":
        {algo: {"collapsed", "modes", "runs", "final": [...]}}}`` (``collapsed``
        is ``None`` for problems without a mode classifier).
    """
    from tabular_fdiv.analysis.learning import get_algorithm
    from tabular_fdiv.paper.h3 import h3_experiment

    def name_of(a: str) -> str:
        try:
            return get_algorithm(a).name
        except FdivError as e:  # the lookup's field is the library's (algo): name the option typed
            raise inputs.refield("algos", e) from None

    names = [name_of(a) for a in inputs.items("algos", algos)]
    inputs.distinct("algos", names, got=algos)
    seeds, iterations = _positive("seeds", seeds), _positive("iterations", iterations)
    problem = problem_report(env, mdp, env_options)
    if mapping is not None:
        problem.family(mapping=mapping)  # refuses a mapping that does not apply
    res = h3_experiment(problem, algos=names, seeds=seeds, iterations=iterations, samples=int(samples),
                        exact=bool(exact), mapping=mapping, progress=progress)
    return _head(problem) | {"mapping": mapping, "exact": bool(exact), "seeds": seeds, "iterations": iterations,
                             "results": res}


def export_report(env: str | None = None, mdp: str | Path | None = None,
                  env_options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The problem as a JSON MDP document (:func:`~tabular_fdiv.problems.files.problem_to_json`)."""
    return problem_to_json(problem_report(env, mdp, env_options))


#: Registry names, re-exported for the command line's help text.
DIVERGENCE_NAMES = NAMES
