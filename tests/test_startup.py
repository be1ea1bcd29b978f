"""Start-up (issue 26): ``fdiv --help`` imports typer and the CLI's declarations, not the library's heavy parts.

Each check runs the command in a fresh interpreter (``python -c``) and reads its ``sys.modules`` afterwards;
nothing here is timed.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

#: What ``fdiv --help`` must not import (numpy included: the listing needs none of the library).
HEAVY = ("numpy", "scipy", "cvxpy", "matplotlib", "torch", "gymnasium", "pydantic")


def imported_after(*argv: str) -> tuple[list[str], str]:
    """(the top-level modules of :data:`HEAVY` imported by ``fdiv ARGV...``, its stdout), in a fresh process."""
    code = ("import json, sys\n"
            "from tabular_fdiv_cli.app import main\n"
            f"sys.argv = ['fdiv', *{list(argv)!r}]\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\n"
            f"print('MODULES=' + json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    head, _, tail = out.rpartition("MODULES=")
    return json.loads(tail), head


def test_fdiv_help_imports_none_of_the_heavy_modules() -> None:
    heavy, text = imported_after("--help")
    assert heavy == [], f"fdiv --help imported {heavy}"
    assert "enumerate" in text and "mujoco" in text  # the listing itself is still there


def test_import_tabular_fdiv_is_light() -> None:
    code = ("import sys, tabular_fdiv, tabular_fdiv_cli.app\n"
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_lazy_public_names_are_the_modules_own() -> None:
    import tabular_fdiv
    from tabular_fdiv.occupancy import state_action_distribution
    from tabular_fdiv.problems.gridworld import gridworld

    assert tabular_fdiv.gridworld is gridworld
    assert tabular_fdiv.state_action_distribution is state_action_distribution
    assert set(tabular_fdiv.__all__) <= set(dir(tabular_fdiv))
    for name in tabular_fdiv.__all__:
        assert getattr(tabular_fdiv, name) is not None, name
    with pytest.raises(AttributeError):
        tabular_fdiv.no_such_name  # noqa: B018


def test_a_command_line_builds_its_command_with_every_problem_option() -> None:
    """The problem commands are built when named: their own --help lists the factories' options."""
    _, text = imported_after("enumerate", "--help")
    for flag in ("--env", "--mdp", "--eps", "--obstacle", "--divergence", "--top"):
        assert flag in text, flag


def test_class_tops_are_the_full_sort_by_value_then_index() -> None:
    """The class loop's top-k selection (a partition, then a sort of the candidates) is the full lexsort's,
    ties broken by index: the bandit's three policies and the gridworld's 65,536 (many exact ties)."""
    import numpy as np

    from tabular_fdiv.analysis.evaluate import evaluate_class
    from tabular_fdiv.problems.bandit import bandit
    from tabular_fdiv.problems.gridworld import gridworld

    for problem, top in ((bandit(), 10), (gridworld(), 10), (gridworld(), 1)):
        r = evaluate_class(problem, top=top, threads=1)
        for key, v in r.values.items():
            order = np.lexsort((np.arange(v.size), v))[:top]
            assert np.array_equal(r.top[key][0], order), key
            assert np.array_equal(r.top[key][1], v[order]), key
