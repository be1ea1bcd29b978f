"""The core MDP, the estimators and the claim checks refuse bad input in the one form,
``FIELD: what is wrong (got VALUE)``, through :mod:`tabular_fdiv.inputs` (issue 23: their hand-written checks
said ``..., got X``, ``expected shape (2,), got (3,)`` or nothing of the value)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
import scipy.sparse as sp

from tabular_fdiv.analysis import check, check_cases, estimation
from tabular_fdiv.errors import FdivError
from tabular_fdiv.mdp import FiniteMDP, check_distribution

ROOT = Path(__file__).resolve().parents[1]
FORM = re.compile(r"^[A-Za-z_][\w.\-]*(\[[\d, ]+\])?: \S.* \(got .+\)$")
P = np.full((2, 2, 2), 0.5)
R = np.array([1.0, 0.0])
p3 = np.array([0.5, 0.25, 0.25])

CASES: list[tuple[str, Callable[[], Any]]] = [
    ("transitions", lambda: FiniteMDP(np.full((2, 2), 0.5), R, 1)),
    ("transitions", lambda: FiniteMDP([[[1.0], [1.0, 0.0]]], R, 1)),
    ("transitions[0, 0]", lambda: FiniteMDP(np.full((2, 2, 2), 0.4), R, 1)),
    ("transitions[0, 0, 0]", lambda: FiniteMDP(sp.csr_array(np.array([[np.nan, 1.0]] * 4)), R, 1)),
    ("transitions", lambda: FiniteMDP(sp.csr_array(np.ones((5, 3)) / 3), np.full(3, 1 / 3), 2)),
    ("actions", lambda: FiniteMDP(sp.csr_array(np.full((4, 2), 0.5)), R, 1, actions=("a", "b", "c"))),
    ("initial", lambda: FiniteMDP(P, [1.0], 1)),
    ("initial[0]", lambda: FiniteMDP(P, [np.nan, 1.0], 1)),
    ("initial[1]", lambda: FiniteMDP(P, [1.5, -0.5], 1)),
    ("initial", lambda: FiniteMDP(P, [0.5, 0.4], 1)),
    ("horizon", lambda: FiniteMDP(P, R, 0)),
    ("horizon", lambda: FiniteMDP(P, R, 2.5)),  # type: ignore[arg-type]
    ("horizon", lambda: FiniteMDP(P, R, True)),
    ("states", lambda: FiniteMDP(P, R, 1, states=("a", "b", "c"))),
    ("states", lambda: FiniteMDP(P, R, 1, states="ab")),
    ("actions", lambda: FiniteMDP(P, R, 1, actions=("a", "a"))),
    ("states[1]", lambda: FiniteMDP(P, R, 1, states=("a", ""))),
    ("x", lambda: check_distribution([], "x")),
    ("mode", lambda: estimation.sample_counts(FiniteMDP(P, R, 2), np.full((2, 2), 0.5), 5, 1,
                                               np.random.default_rng(0), mode="nope")),
    ("p_counts", lambda: estimation.tabular_estimate("kl", np.array([[1, 2, 0], [0, 0, 0]]), np.ones((2, 3)))),
    ("q_counts[1]", lambda: estimation.tabular_estimate("kl", np.array([1, 2, 0]), np.array([1, -1, 1]))),
    ("bound", lambda: estimation.box_interval("kl", -1.0)),
    ("bound", lambda: estimation.box_interval("kl", float("nan"))),
    ("box", lambda: estimation.box_interval("kl", 1.0, box="psi")),
    ("ridge", lambda: estimation.lsq_ratio_tabular(p3, p3, ridge=-1.0)),
    ("sigma", lambda: estimation.lsq_ratio_kernel(np.eye(2), np.eye(2), np.eye(2), sigma=0.0)),
    ("c", lambda: estimation.lsq_ratio_cvx(p3, p3, c=2.0)),
    ("states", lambda: estimation.conditional_ratio(np.array([0, 1]), np.array([0]), np.array([0, 1]), 2, 2)),
    ("method", lambda: estimation.conditional_ratio(np.zeros(1), np.zeros(1), np.zeros(1), 2, 2, method="nope")),
    ("claim", lambda: check.run_checks(["nope"], cases=1)),
    ("claim", lambda: check.run_checks(["log-sum", "log-sum"], cases=1)),
    ("claim", lambda: check.evaluate_file("nope", "kl", ROOT / "examples" / "two_paths.json")),
    ("policies", lambda: check.evaluate_file("log-sum", "kl", ROOT / "examples" / "two_paths.json")),
    ("cases", lambda: check_cases.random_cases(-1)),
]


@pytest.mark.parametrize("field, call", CASES, ids=[f"{i}-{f}" for i, (f, _) in enumerate(CASES)])
def test_refusals_name_the_field_and_quote_the_value(field: str, call: Callable[[], Any]) -> None:
    with pytest.raises(FdivError) as e:
        call()
    message = str(e.value)
    assert FORM.match(message), f"not FIELD: what (got VALUE): {message!r}"
    assert message.startswith(f"{field}: "), message


@pytest.mark.parametrize("module", ["tabular_fdiv/mdp.py", "tabular_fdiv/analysis/estimation.py",
                                    "tabular_fdiv/analysis/check.py", "tabular_fdiv/analysis/check_cases.py"])
def test_no_hand_written_refusal_is_left(module: str) -> None:
    """Every refusal of these modules goes through :mod:`tabular_fdiv.inputs` (its parsers or ``inputs.fail``)."""
    text = (ROOT / module).read_text()
    left = [line.strip() for line in text.splitlines() if "raise FdivError(" in line]
    assert not left, left


def test_a_one_state_one_action_mdp_is_still_valid() -> None:
    m = FiniteMDP(np.ones((1, 1, 1)), [1.0], 3, states=("s",), actions=("a",))
    assert (m.n_states, m.n_actions, m.horizon, m.states, m.actions) == (1, 1, 3, ("s",), ("a",))
    assert FiniteMDP(np.ones((1, 1, 1)), [1.0], 3.0).horizon == 3  # type: ignore[arg-type]  # 3.0 is 3
