"""tabular-fdiv: exact analysis of imitation learning as f-divergence minimisation.

The core depends on numpy and scipy only; torch, gymnasium and MuJoCo stay out
of this import path.
"""

from .divergences import (
    DIVERGENCES,
    NAMES,
    Divergence,
    divergence,
    get_divergence,
    parse_divergences,
)
from .errors import FdivError
from .mdp import FiniteMDP
from .occupancy import (
    average_state,
    cost_to_go,
    enumerate_trajectories,
    state_action_distribution,
    state_distribution,
    state_per_time,
)
from .policy import PolicySet
from .problems.bandit import bandit
from .problems.files import load_mdp_json, load_problem, problem_to_json
from .problems.gridworld import gridworld
from .problems.random_mdps import random_mdp, random_policies, random_sparse_mdp
from .problems.record import Problem
from .problems.registry import make_problem

__all__ = [
    "DIVERGENCES", "NAMES", "Divergence", "divergence", "get_divergence", "parse_divergences",
    "Problem", "bandit", "gridworld", "load_mdp_json", "load_problem", "make_problem", "problem_to_json", "random_mdp",
    "random_policies", "random_sparse_mdp", "FdivError", "FiniteMDP", "average_state", "cost_to_go", "enumerate_trajectories",
    "state_action_distribution", "state_distribution", "state_per_time", "PolicySet",
]
from ._version import __version__ as __version__  # the one version source (re-exported)
