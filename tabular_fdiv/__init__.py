"""tabular-fdiv: exact analysis of imitation learning as f-divergence minimisation.

The core depends on numpy and scipy only; torch, gymnasium and MuJoCo stay out
of this import path.
"""

from .divergences import DIVERGENCES, NAMES, Divergence, divergence, get_divergence, parse_divergences
from .envs import ImitationProblem, bandit, gridworld, load_mdp_json, make_env, random_mdp, random_policies
from .errors import FdivError
from .mdp import FiniteMDP
from .occupancy import (
    enumerate_trajectories,
    state_action_distribution,
    state_distribution,
    state_per_time,
)
from .policy import PolicySet

__all__ = [
    "DIVERGENCES", "NAMES", "Divergence", "divergence", "get_divergence", "parse_divergences",
    "ImitationProblem", "bandit", "gridworld", "load_mdp_json", "make_env", "random_mdp",
    "random_policies", "FdivError", "FiniteMDP", "enumerate_trajectories",
    "state_action_distribution", "state_distribution", "state_per_time", "PolicySet",
]
__version__ = "0.1.0"
