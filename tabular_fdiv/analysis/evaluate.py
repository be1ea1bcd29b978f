"""Exact divergences of a policy class at the trajectory, state-action and state level.

This is the engine of the paper's H1 experiment ("policy enumeration"): every
policy of a class is evaluated exactly, as one batched array computation, and
the minimiser of each divergence is the globally optimal policy of the class.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..divergences import DIVERGENCES, Divergence, Ratio, parse_divergences
from ..errors import FdivError
from ..mdp import FiniteMDP
from ..occupancy import DEFAULT_TRAJECTORY_LIMIT, enumerate_trajectories, trusted_state_distribution
from ..policy import PolicySet, ProductClass, as_policy_batch
from ..problems.record import Problem, json_count
from ..resources import FLOAT, require
from ..trajectory import dp_divergence, supports_dp

__all__ = [
    "LEVELS",
    "level_distributions",
    "divergence_table",
    "trajectory_table",
    "ClassResult",
    "evaluate_class",
    "sweep_eps",
    "SweepResult",
    "SWEEP_LIST",
    "TIE_RTOL",
]

#: The levels at which a divergence between policies is measured.
LEVELS = ("state_action", "state", "trajectory")

#: Policies whose value is within this relative distance of the minimum are tied optima.
TIE_RTOL = 1e-12


def level_distributions(mdp: FiniteMDP, expert: np.ndarray, learners: np.ndarray, level: str, *,
                        trajectory_limit: int = DEFAULT_TRAJECTORY_LIMIT) -> tuple[np.ndarray, np.ndarray]:
    """The expert's and the learners' distributions at ``level``, flattened.

    Args:
        mdp: the MDP.
        expert: ``pi*[s, a]``.
        learners: ``pi[n, s, a]``.
        level: one of :data:`LEVELS`.
        trajectory_limit: cap for the trajectory enumeration.

    Returns:
        ``(p[x], q[n, x])``: the expert's distribution and the learners', over
        the same outcomes x (state-action pairs, states or trajectories).
    """
    expert = as_policy_batch(expert, mdp.n_states, mdp.n_actions, "expert")
    learners = as_policy_batch(learners, mdp.n_states, mdp.n_actions, "learner")
    if level in ("state_action", "state"):
        n, S = learners.shape[0], mdp.n_states
        require("policies", float(n) * 4 * S * FLOAT, f"the state distributions of {n} policies over {S} states")
        return _trusted_distributions(mdp, expert, level)[0], _trusted_distributions(mdp, learners, level)
    if level == "trajectory":
        traj = enumerate_trajectories(mdp, np.concatenate([expert, learners]), limit=trajectory_limit)
        return traj.prob[0], traj.prob[1:]
    raise FdivError(f"level: unknown level {level!r} (known: {', '.join(LEVELS)})")


def _trusted_distributions(mdp: FiniteMDP, pib: np.ndarray, level: str) -> np.ndarray:
    """``q[n, x]`` at the state-action or state level for validated policies ``pib[n, s, a]`` (no checks)."""
    rho = trusted_state_distribution(mdp, pib)
    if level == "state":
        return rho
    return (rho[:, :, None] * pib).reshape(pib.shape[0], -1)


def divergence_table(p: np.ndarray, q: np.ndarray, divergences: Sequence[Divergence]) -> dict[str, np.ndarray]:
    """``{key: D(p, q[n])}`` for each divergence; ``p[x]`` expert, ``q[n, x]`` learners."""
    r = Ratio.of(p, q)  # shared by every divergence
    return {d.key: d.of_ratio(r, axis=-1) for d in divergences}


def trajectory_table(mdp: FiniteMDP, expert: np.ndarray, learners: np.ndarray, divergences: Sequence[Divergence], *,
                     trajectory_limit: int = DEFAULT_TRAJECTORY_LIMIT) -> dict[str, np.ndarray]:
    """Exact trajectory-level divergences of a batch: by recursion where one exists, else by enumeration.

    Raises:
        FdivError: when a divergence without a recursion needs more trajectories
            than ``trajectory_limit``; the message names the count and the exact rows.
    """
    learners = as_policy_batch(learners, mdp.n_states, mdp.n_actions, "learner")
    out: dict[str, np.ndarray] = {d.key: dp_divergence(mdp, expert, learners, d) for d in divergences
                                  if supports_dp(d)}
    rest = [d for d in divergences if not supports_dp(d)]
    if rest:
        try:
            p, q = level_distributions(mdp, expert, learners, "trajectory", trajectory_limit=trajectory_limit)
        except FdivError as e:
            raise FdivError(f"{e}; {', '.join(d.key for d in rest)} need enumeration at the trajectory level "
                            f"(exact at any horizon: {', '.join(k for k in DIVERGENCES if supports_dp(k))})") from None
        out.update(divergence_table(p, q, rest))
    return {d.key: out[d.key] for d in divergences}


@dataclass(frozen=True)
class ClassResult:
    """Exact divergences of every policy of a class.

    Attributes:
        level: the level measured.
        size: the number of policies n.
        values: ``{divergence key: values[n]}``, or ``None`` when the class was
            too large to keep every value (then only ``top`` is kept).
        optimal: ``{divergence key: index of the first minimiser}``.
        ties: ``{divergence key: indices of every minimiser}`` (within
            :data:`TIE_RTOL`; among the ``top`` kept when ``values`` is None).
        top: ``{divergence key: (indices, values)}``, the best policies in order.
        policy_class: the class, for names (:meth:`name`).
    """

    level: str
    size: int
    values: dict[str, np.ndarray] | None
    optimal: dict[str, int]
    ties: dict[str, np.ndarray]
    top: dict[str, tuple[np.ndarray, np.ndarray]]
    policy_class: ProductClass | PolicySet

    def name(self, i: int) -> str:
        """The name of policy ``i``."""
        return self.policy_class.name_of(int(i))

    @property
    def names(self) -> tuple[str, ...]:
        """Every policy's name (classes up to 2**20 policies)."""
        pc = self.policy_class
        return (pc.materialise() if isinstance(pc, ProductClass) else pc).names


def _minimisers(v: np.ndarray, idx: np.ndarray | None = None) -> tuple[int, np.ndarray]:
    idx = np.arange(v.size) if idx is None else idx
    best = float(np.min(v))
    if np.isinf(best):
        return int(idx.min()), np.sort(idx)
    tol = TIE_RTOL * max(abs(best), 1.0)
    ties = idx[np.flatnonzero(v <= best + tol)]
    return int(ties.min()), np.sort(ties)


def _smallest(v: np.ndarray, k: int) -> np.ndarray:
    """The indices of the ``k`` smallest values, by value then index: ``np.lexsort((np.arange(n), v))[:k]``
    without sorting all ``n`` (a partition finds the k-th value; only the values up to it are sorted)."""
    if k >= v.size:
        return np.lexsort((np.arange(v.size), v))[:k]
    kth = np.partition(v, k - 1)[k - 1]
    candidates = np.flatnonzero(v <= kth)
    return candidates[np.lexsort((candidates, v[candidates]))][:k]


def _merge_top(old: tuple[np.ndarray, np.ndarray] | None, idx: np.ndarray, vals: np.ndarray,
               k: int) -> tuple[np.ndarray, np.ndarray]:
    if old is not None:
        idx, vals = np.concatenate([old[0], idx]), np.concatenate([old[1], vals])
    order = np.lexsort((idx, vals))[:k]  # by value, then index
    return idx[order], vals[order]


#: Policies per chunk in :func:`evaluate_class`: small enough that a chunk's
#: arrays stay in cache, large enough to amortise numpy's per-call overhead.
DEFAULT_CHUNK = 1024
#: Classes up to this size keep every value; larger ones keep the ``top`` best.
MAX_KEEP = 1 << 22
#: Largest class :func:`evaluate_class` enumerates.
MAX_ENUMERATE = 1 << 34


def evaluate_class(problem: Problem, *, level: str = "state_action",
                   divergences: str | Sequence[str | Divergence] | None = None,
                   trajectory_limit: int = DEFAULT_TRAJECTORY_LIMIT,
                   chunk: int = DEFAULT_CHUNK, threads: int = 2, top: int = 10,
                   keep_values: bool | None = None,
                   progress: Callable[[int, int], None] | None = None) -> ClassResult:
    """Evaluate every policy of ``problem.policy_class`` exactly against the expert.

    The class is generated and evaluated in chunks of ``chunk`` policies on
    ``threads`` threads (numpy releases the GIL inside its kernels), so peak
    memory grows with the chunk, not the class.  Classes larger than
    :data:`MAX_KEEP` keep only each divergence's ``top`` best policies.
    Results depend on ``chunk`` only through the rounding of the matrix
    products (about 1e-15 relative).

    Args:
        problem: MDP, expert and class.
        level: one of :data:`LEVELS`.
        divergences: names (comma-separated string or list); ``None``: all.
        trajectory_limit: cap for trajectory enumeration (divergences without
            a recursion only).
        chunk: policies per chunk.
        threads: worker threads, >= 1.
        top: how many best policies to keep per divergence.
        keep_values: keep every value (default: when the class has at most
            :data:`MAX_KEEP` policies).
        progress: called as ``progress(policies done, class size)`` after each batch of chunks.
    """
    divs = parse_divergences(divergences)
    if level not in LEVELS:
        raise FdivError(f"level: unknown level {level!r} (known: {', '.join(LEVELS)})")
    if int(chunk) < 1 or int(threads) < 1 or int(top) < 1:
        raise FdivError(f"chunk, threads, top: must be >= 1, got {chunk!r}, {threads!r}, {top!r}")
    pc = problem.policy_class
    n = pc.size
    if n > MAX_ENUMERATE:
        raise FdivError(f"policy class: {json_count(n)} policies are too many to enumerate "
                        f"(limit {MAX_ENUMERATE:.3g}); fdiv optimize finds kl and rkl optima without enumeration")
    keep = n <= MAX_KEEP if keep_values is None else bool(keep_values)
    # divergences without a recursion enumerate trajectories once for the whole class
    chunk = n if level == "trajectory" and any(not supports_dp(d) for d in divs) else int(chunk)
    S, A = problem.mdp.n_states, problem.mdp.n_actions
    require("policy class", float(min(chunk, n)) * threads * (4 * S * A + (problem.mdp.horizon + 1) * S) * FLOAT
            + (2.0 * n * len(divs) * FLOAT if keep else 0.0), f"evaluating {n} policies in chunks of {min(chunk, n)}")
    threads = int(threads)

    mdp = problem.mdp
    # validated once, here: the expert (a Problem's), its distribution (the same for every chunk), the class
    # (a product class checked its options; a policy set is checked chunk by chunk)
    p = None if level == "trajectory" else _trusted_distributions(mdp, as_policy_batch(problem.expert, S, A, "expert"),
                                                                  level)[0]
    trusted = isinstance(pc, ProductClass)

    def work(lo: int) -> dict[str, np.ndarray]:
        pi, _ = pc.chunk(lo, min(lo + chunk, n))
        if p is None:
            return trajectory_table(mdp, problem.expert, pi, divs, trajectory_limit=trajectory_limit)
        pib = pi if trusted else as_policy_batch(pi, S, A, "learner")
        return divergence_table(p, _trusted_distributions(mdp, pib, level), divs)

    parts, best = _run_chunks(work, n, chunk, threads, progress, keep, max(int(top), 64))
    values, optimal, ties, tops = _summarise(divs, n, int(top), parts if keep else None, best)
    return ClassResult(level, n, values, optimal, ties, tops, pc)


def _run_chunks(work: Callable[[int], dict[str, np.ndarray]], n: int, chunk: int, threads: int,
                progress: Callable[[int, int], None] | None, keep: bool,
                top: int) -> tuple[list[dict[str, np.ndarray]], dict[str, tuple[np.ndarray, np.ndarray]]]:
    """``work(lo)`` on every chunk start, ``threads`` at a time: every chunk's values (``keep``) or each key's
    ``top`` best."""
    starts = list(range(0, n, chunk))
    parts: list[dict[str, np.ndarray]] = []
    best: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    pool = ThreadPoolExecutor(max_workers=threads) if threads > 1 and len(starts) > 1 else None
    try:
        for b in range(0, len(starts), threads):
            batch = starts[b:b + threads]
            results = list(pool.map(work, batch)) if pool else [work(lo) for lo in batch]
            if progress is not None:
                progress(min(batch[-1] + chunk, n), n)
            for lo, res in zip(batch, results):
                if keep:
                    parts.append(res)
                    continue
                idx = np.arange(lo, lo + next(iter(res.values())).size)
                for key, v in res.items():
                    best[key] = _merge_top(best.get(key), idx, v, top)
    finally:
        if pool:
            pool.shutdown()
    return parts, best


def _summarise(divs: Sequence[Divergence], n: int, top: int, parts: list[dict[str, np.ndarray]] | None,
               best: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[Any, dict, dict, dict]:
    """``(values or None, optimal, ties, tops)`` from the kept chunks (``parts``) or the merged bests."""
    optimal, ties, tops = {}, {}, {}
    values = None
    if parts is not None:
        values = {d.key: np.concatenate([part[d.key] for part in parts]) for d in divs}
        for key, v in values.items():
            optimal[key], ties[key] = _minimisers(v)
            order = _smallest(v, top)
            tops[key] = (order, v[order])
    else:
        for key, (idx, v) in best.items():
            optimal[key], ties[key] = _minimisers(v, idx)
            tops[key] = (idx[:top], v[:top])
    return values, optimal, ties, tops


@dataclass(frozen=True)
class SweepResult:
    """A problem's divergences as a function of its control noise ``eps`` (the control-noise figure's data).

    Attributes:
        eps: the grid of eps values, shape (K,).
        names: policy names (classes up to :data:`SWEEP_LIST` policies; else empty).
        values: ``{divergence key: values[K, n]}`` for those classes, else ``{}``.
        optimal: ``{divergence key: tuple of K optimal policy names}`` (first minimiser).
        optimal_values: ``{divergence key: values[K]}``, the optimum's value.
    """

    eps: np.ndarray
    names: tuple[str, ...]
    values: dict[str, np.ndarray]
    optimal: dict[str, tuple[str, ...]]
    optimal_values: dict[str, np.ndarray]

    def to_dict(self) -> dict[str, Any]:
        """``{"eps", "optimal", "optimal_values", "values": {key: {policy: [...]}}}`` as plain data."""
        return {"eps": self.eps.tolist(), "optimal": {k: list(v) for k, v in self.optimal.items()},
                "optimal_values": {k: v.tolist() for k, v in self.optimal_values.items()},
                "values": {k: {n: v[:, j].tolist() for j, n in enumerate(self.names)} for k, v in self.values.items()}}


#: Classes up to this size list every policy's value in a sweep.
SWEEP_LIST = 64


def sweep_eps(problem: Problem, eps: Sequence[float], *,
              divergences: str | Sequence[str | Divergence] | None = None, level: str = "state_action",
              trajectory_limit: int = DEFAULT_TRAJECTORY_LIMIT,
              progress: Callable[[int, int, str | None], None] | None = None) -> SweepResult:
    """Each divergence of every policy of the class, and the optimum, for every control noise in ``eps``.

    The problem is rebuilt at each ``eps`` from its settings
    (``dataclasses.replace(problem.settings, eps=e).build()``), so every
    factory whose settings have an ``eps`` can be swept.
    """
    grid = np.asarray(eps, dtype=float)
    if grid.ndim != 1 or grid.size == 0:
        raise FdivError(f"eps: expected a non-empty list of values, got shape {grid.shape}")
    if "eps" not in problem.settings.option_names():
        raise FdivError(f"eps: {problem.kind} problems have no control noise to sweep")
    divs = parse_divergences(divergences)
    n = problem.policy_class.size
    if n <= MAX_KEEP:  # every step's values are kept (as evaluate_class keeps them: chunks and their concatenation)
        require("steps", 2.0 * grid.size * n * len(divs) * FLOAT, f"the values of {n} policies at {grid.size} noises")
    results = []
    for e in grid:
        settings = replace(problem.settings, eps=float(e))  # type: ignore[call-arg]  # checked: an eps field
        results.append(evaluate_class(settings.build(), level=level, divergences=divs,
                                      trajectory_limit=trajectory_limit))
        if progress is not None:
            progress(len(results), grid.size, f"eps {e:g}")
    listed = results[0].size <= SWEEP_LIST
    names = results[0].names if listed else ()
    values: dict[str, np.ndarray] = {}
    for d in divs if listed else ():
        rows = []
        for r in results:
            assert r.values is not None  # a listed class is small: evaluate_class kept every value
            rows.append(r.values[d.key])
        values[d.key] = np.stack(rows)
    optimal = {d.key: tuple(r.name(r.optimal[d.key]) for r in results) for d in divs}
    best = {d.key: np.array([r.top[d.key][1][0] for r in results]) for d in divs}
    return SweepResult(grid, names, values, optimal, best)
