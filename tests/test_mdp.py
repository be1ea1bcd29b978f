"""FiniteMDP validation: every bad field is named in one FdivError."""

import math

import numpy as np
import pytest

from tabular_fdiv import FdivError, FiniteMDP
from tabular_fdiv.policy import as_policy_batch

P_OK = np.full((2, 2, 2), 0.5)
R_OK = np.array([1.0, 0.0])


def test_valid_mdp_is_frozen_and_read_only():
    mdp = FiniteMDP(P_OK, R_OK, 3, states=("x", "y"), actions=("l", "r"))
    assert mdp.n_states == 2 and mdp.n_actions == 2 and mdp.horizon == 3
    with pytest.raises(ValueError):
        mdp.P[0, 0, 0] = 1.0
    with pytest.raises(AttributeError):
        mdp.horizon = 4  # type: ignore[misc]


@pytest.mark.parametrize("P, rho0, T, match", [
    (np.full((2, 2), 0.5), R_OK, 1, r"transitions: must have shape \(S, A, S\) with S, A >= 1 \(got shape \(2, 2\)\)"),
    (np.full((2, 2, 3), 1 / 3), R_OK, 1, r"transitions: must have shape \(S, A, S\)"),
    ([[[0.5, 0.5], [1.0]], [[0.5, 0.5], [0.5, 0.5]]], R_OK, 1, "transitions: must be a .*array"),
    (np.where(np.arange(8).reshape(2, 2, 2) == 0, math.nan, 0.5), R_OK, 1, r"transitions\[0, 0, 0\]: must be finite"),
    (np.array([[[1.5, -0.5], [0.5, 0.5]], [[0.5, 0.5], [0.5, 0.5]]]), R_OK, 1,
     r"transitions\[0, 0, 1\]: must be non-negative"),
    (np.full((2, 2, 2), 0.4), R_OK, 1, r"transitions\[0, 0\]: must sum to 1 within 1e-09 \(got 0\.8"),
    (P_OK, np.array([0.5, 0.6]), 1, r"initial: must sum to 1"),
    (P_OK, np.array([1.0]), 1, r"initial: must have shape \(2,\) \(got shape \(1,\)\)"),
    (P_OK, np.array([math.inf, 0.0]), 1, r"initial\[0\]: must be finite"),
    (P_OK, R_OK, 0, r"horizon: must be an integer >= 1 \(got 0\)"),
    (P_OK, R_OK, 2.5, r"horizon: must be an integer >= 1 \(got 2\.5\)"),
    (P_OK, R_OK, "3", "horizon: must be an integer"),
])
def test_bad_fields_are_named(P, rho0, T, match):
    with pytest.raises(FdivError, match=match):
        FiniteMDP(P, rho0, T)


def test_bad_labels():
    with pytest.raises(FdivError, match=r"states: must list 2 labels, one for each \(got \["):
        FiniteMDP(P_OK, R_OK, 1, states=("a", "b", "c"))
    with pytest.raises(FdivError, match=r"actions: lists \"\w+\" more than once; give each once \(got \["):
        FiniteMDP(P_OK, R_OK, 1, actions=("a", "a"))


def test_policy_validation():
    assert as_policy_batch(np.full((2, 2), 0.5), 2, 2).shape == (1, 2, 2)
    with pytest.raises(FdivError, match=r"policy: expected shape \(2, 2\) or \(n, 2, 2\)"):
        as_policy_batch(np.full((3, 2), 0.5), 2, 2)
    with pytest.raises(FdivError, match=r"policy\[0, 1\]: must sum to 1"):
        as_policy_batch([[[0.5, 0.5], [0.5, 0.6]]], 2, 2)


def test_a_read_only_transition_array_is_kept_without_a_copy():
    P = np.full((2, 1, 2), 0.5)
    mine = FiniteMDP(P, [1.0, 0.0], 1)
    P[0, 0, 0] = 0.9  # the caller's array changes; the validated MDP does not
    assert mine.P[0, 0, 0] == 0.5 and not mine.P.flags.writeable
    Q = np.full((2, 1, 2), 0.5)
    Q.setflags(write=False)
    assert np.shares_memory(FiniteMDP(Q, [1.0, 0.0], 1).P, Q)  # nothing can change it: no second copy
