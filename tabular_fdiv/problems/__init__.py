"""Problems: the problem record, its registry, and one factory per kind.

:mod:`.record` holds :class:`Problem` and the typed settings every factory
extends; :mod:`.bandit`, :mod:`.gridworld`, :mod:`.random_mdps`, :mod:`.files`
(JSON) and :mod:`.toytext` (gymnasium) build problems; :mod:`.registry` finds a
factory by name.
"""

from .bandit import BanditSettings, bandit
from .files import (
    FileSettings,
    load_mdp_json,
    load_problem,
    mdp_to_json,
    problem_to_json,
)
from .gridworld import GRID_ACTIONS, TRANSITION_NOISE, GridworldSettings, gridworld
from .random_mdps import random_mdp, random_policies, random_sparse_mdp
from .record import MAX_HORIZON, Problem, Settings
from .registry import ENVIRONMENTS, Factory, make_problem

__all__ = [
    "Problem", "Settings", "BanditSettings", "GridworldSettings", "FileSettings", "ENVIRONMENTS", "Factory",
    "make_problem",
    "bandit", "gridworld", "GRID_ACTIONS", "TRANSITION_NOISE", "random_mdp", "random_sparse_mdp", "random_policies",
    "load_mdp_json", "load_problem", "mdp_to_json", "problem_to_json", "MAX_HORIZON",
]
