"""The cases ``fdiv check`` evaluates its claims on: random MDPs, the paper's environments, algorithm runs.

A :class:`Case` is one MDP with an expert and a learner (and, for claims about
an algorithm's run, the whole problem and the run's settings); the generators
below make the lists :func:`~tabular_fdiv.analysis.check.run_checks` draws
from.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import inputs
from ..mdp import FiniteMDP
from ..occupancy import Trajectories, enumerate_trajectories, state_action_distribution
from ..policy import ProductClass
from ..problems.bandit import bandit
from ..problems.gridworld import gridworld
from ..problems.random_mdps import random_mdp, random_policies
from ..problems.record import Problem
from .learning import TrainResult, train

__all__ = ["Case", "learner_index", "random_case", "random_cases", "paper_cases", "mismatch_cases", "problem_cases",
           "RUN_ITERATIONS", "RUN_SAMPLES"]


@dataclass
class Case:
    """One test instance: an MDP, an expert and a learner, plus per-case random inputs.

    Attributes:
        mdp: the MDP.
        expert, learner: policies ``pi[s, a]``.
        rng: a generator for the claim's own random inputs (features, estimators).
        label: where it came from (``random 17``, ``bandit expert vs M``, ...).
        problem: the whole problem (policy class included) for claims about an algorithm's run
            (``cases_from="problem"``); the learner is then the run's initial policy ``pi_0``.
        run: the run's settings ``{"iterations", "samples"}`` (the seed is ``rng_seed``).
    """

    mdp: FiniteMDP
    expert: np.ndarray
    learner: np.ndarray
    rng_seed: int
    label: str
    repeats: int = 200
    problem: Problem | None = None
    run: Mapping[str, int] | None = None
    _traj: Trajectories | None = field(default=None, repr=False)
    _runs: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def traj(self) -> Trajectories:
        """Trajectories over the union of the two supports (cached); row 0 expert, row 1 learner."""
        if self._traj is None:
            self._traj = enumerate_trajectories(self.mdp, np.stack([self.expert, self.learner]))
        return self._traj

    def rng(self, salt: int) -> np.random.Generator:
        """A generator for one claim's random inputs: the same for the same case and claim."""
        return np.random.default_rng([self.rng_seed, salt])

    def trained(self, algo: str) -> TrainResult:
        """The algorithm's run on :attr:`problem` from the learner (cached per algorithm)."""
        if self.problem is None or self.run is None:
            raise inputs.fail("case", f"has no problem to train {algo!r} on", self.label)
        if algo not in self._runs:  # DRE starts from the learner; DAgger's start is an angle drawn from the seed
            self._runs[algo] = train(self.problem, algo, seed=self.rng_seed,
                                     init=learner_index(self) if algo == "dre" else None,
                                     iterations=int(self.run["iterations"]), samples=int(self.run["samples"]))
        return self._runs[algo]

    def sa(self) -> tuple[np.ndarray, np.ndarray]:
        """Flattened state-action distributions (expert, learner)."""
        both = state_action_distribution(self.mdp, np.stack([self.expert, self.learner]))
        return both[0].ravel(), both[1].ravel()


def learner_index(case: Case) -> int:
    """The index in the problem's per-state class of the case's learner (the run's ``pi_0``)."""
    pc = case.problem.policy_class if case.problem is not None else None
    if not isinstance(pc, ProductClass):
        raise inputs.fail("class", "the run needs a per-state class",
                          got="no class" if pc is None else f"a {type(pc).__name__}")
    choice = []
    for s, opts in enumerate(pc.options):
        hit = np.flatnonzero(np.all(np.abs(opts - case.learner[s]) <= 1e-12, axis=1))
        if hit.size == 0:
            raise inputs.fail(f"learner[{s}]", "must be one of the class's options at this state",
                              [float(x) for x in case.learner[s]])
        choice.append(int(hit[0]))
    return int(pc.index(np.array(choice))[0])


def random_case(rng: np.random.Generator, S: int, A: int, T: int, sparsity: float, seed: int, label: str) -> Case:
    """A random ``S x A`` MDP of horizon ``T`` with a random expert and learner (``sparsity``: share of exact zeros)."""
    mdp = random_mdp(rng, S, A, T, sparsity=sparsity)
    expert, learner = random_policies(rng, mdp, 2, sparsity=sparsity)
    return Case(mdp, expert, learner, seed, label)


def random_cases(n: int, seed: int = 0, *, max_states: int = 3, max_actions: int = 3,
                 max_horizon: int = 3) -> list[Case]:
    """``n`` random small MDPs with an expert and a learner; every second one has exact zeros."""
    n = inputs.integer("cases", n, 0)
    rng = np.random.default_rng(seed)
    cases = []
    for i in range(n):
        S, A, T = (int(rng.integers(1, m + 1)) for m in (max_states, max_actions, max_horizon))
        A = max(A, 2) if S == 1 else A
        cases.append(random_case(rng, S, A, T, 0.35 if i % 2 else 0.0, seed * 1_000_003 + i, f"random {i}"))
    return cases


def paper_cases(seed: int = 0) -> list[Case]:
    """The paper's environments: bandit expert vs A and vs M; gridworld (T = 4) expert vs two class members."""
    return _environment_cases(bandit(), gridworld(horizon=4), seed, "")


def mismatch_cases(seed: int = 0) -> list[Case]:
    """The paper's environments without control noise (``noise="none"``): deterministic expert
    and learners, so the expert has mass where the learner has none."""
    return _environment_cases(bandit(noise="none"), gridworld(horizon=4, noise="none"), seed, ", noise none")


def _environment_cases(b: Problem, g: Problem, seed: int, note: str) -> list[Case]:
    """Bandit ``b``'s expert vs A and vs M, gridworld ``g``'s (T = 4) expert vs two class members; ``note``
    follows the environment's name in each label."""
    out = [Case(b.mdp, b.expert, b.policies.pi[0], seed, f"bandit{note}: expert vs A"),
           Case(b.mdp, b.expert, b.policies.pi[2], seed, f"bandit{note}: expert vs M")]
    for name in ("RTL/UUU/URU", "UTU/UUU/UUU"):
        out.append(Case(g.mdp, g.expert, g.policies.pi[g.policies.index(name)], seed,
                        f"gridworld T=4{note}: expert vs {name}"))
    return out


#: The runs behind ``cases_from="problem"``: iterations, and the sample sizes per iteration.
RUN_ITERATIONS = 20
RUN_SAMPLES = (1_000, 100_000)


def _problem_case(problem: Problem, name: str, seed: int, samples: int, iterations: int = RUN_ITERATIONS) -> Case:
    pc = problem.policy_class
    if not isinstance(pc, ProductClass):
        raise inputs.fail("class", "the run needs a per-state class", got=f"a {type(pc).__name__}")
    init = int(np.random.default_rng(seed).integers(pc.size))  # what `fdiv train --algo dre --seed` starts from
    learner = pc.policies(pc.choices(init))[0]
    return Case(problem.mdp, problem.expert, learner, seed,
                f"{name}: algorithm run (iterations {iterations}, samples {samples}, seed {seed})",
                problem=problem, run={"iterations": iterations, "samples": samples})


def problem_cases(seed: int = 0) -> list[Case]:
    """Runs on the paper's bandit and gridworld (T = 4): seeds ``seed`` and ``seed + 1``, each sample size of
    :data:`RUN_SAMPLES`, :data:`RUN_ITERATIONS` iterations; the learner is DRE's initial policy."""
    problems = [(bandit(), "bandit"), (gridworld(horizon=4), "gridworld T=4")]
    return [_problem_case(p, name, s, n) for p, name in problems for s in (seed, seed + 1) for n in RUN_SAMPLES]
