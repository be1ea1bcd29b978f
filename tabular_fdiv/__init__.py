"""tabular-fdiv: exact analysis of imitation learning as f-divergence minimisation.

The core depends on numpy and scipy only; torch, gymnasium and MuJoCo stay out
of this import path.  ``import tabular_fdiv`` itself imports nothing heavy: each
public name below is loaded from its module on first use (PEP 562), so a
program that needs one of them pays only for that one.
"""

from __future__ import annotations

import importlib
from typing import Any

from ._version import __version__ as __version__  # the one version source (re-exported)

#: Public name -> the module (relative to this package) that defines it.
_EXPORTS: dict[str, str] = {
    **dict.fromkeys(("DIVERGENCES", "NAMES", "Divergence", "divergence", "get_divergence", "parse_divergences"),
                    ".divergences"),
    "FdivError": ".errors",
    "FiniteMDP": ".mdp",
    **dict.fromkeys(("average_state", "cost_to_go", "enumerate_trajectories", "state_action_distribution",
                     "state_distribution", "state_per_time"), ".occupancy"),
    "PolicySet": ".policy",
    "bandit": ".problems.bandit",
    **dict.fromkeys(("load_mdp_json", "load_problem", "problem_to_json"), ".problems.files"),
    "gridworld": ".problems.gridworld",
    **dict.fromkeys(("random_mdp", "random_policies", "random_sparse_mdp"), ".problems.random_mdps"),
    "Problem": ".problems.record",
    "make_problem": ".problems.registry",
}

__all__ = [
    "DIVERGENCES", "NAMES", "Divergence", "divergence", "get_divergence", "parse_divergences",
    "Problem", "bandit", "gridworld", "load_mdp_json", "load_problem", "make_problem", "problem_to_json", "random_mdp",
    "random_policies", "random_sparse_mdp", "FdivError", "FiniteMDP", "average_state", "cost_to_go",
    "enumerate_trajectories", "state_action_distribution", "state_distribution", "state_per_time", "PolicySet",
]


def __getattr__(name: str) -> Any:
    """A public name, imported from its module now (then cached in this module's namespace)."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
