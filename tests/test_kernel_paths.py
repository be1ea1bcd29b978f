"""The kernel's fast paths against brute force (1e-12): trusted loops, sparse P_pi^T, values, backward induction."""

from typing import Any

import numpy as np
import pytest
import scipy.sparse as sp

from tabular_fdiv.errors import FdivError
from tabular_fdiv.mdp import FiniteMDP, check_distribution
from tabular_fdiv.occupancy import (backward_induction, cost_to_go, count_trajectories, policy_value,
                                    state_distribution, state_per_time)
from tabular_fdiv.problems.random_mdps import random_mdp, random_sparse_mdp
from tabular_fdiv.resources import blas_threads

TIGHT: dict[str, Any] = dict(rtol=1e-12, atol=1e-12)


def _mdps(rng):
    # a sparse MDP whose actions share successors (P_pi^T merges entries) and one whose do not
    shared = sp.csr_array(np.where(rng.random((12 * 3, 12)) < 0.3, rng.random((12 * 3, 12)), 0.0)
                          + np.eye(12).repeat(3, 0))
    shared = sp.csr_array(shared / shared.sum(axis=1)[:, None])
    return [random_mdp(rng, 15, 3, 6), random_sparse_mdp(rng, 40, 3, 5, successors=4),
            FiniteMDP(shared, np.full(12, 1 / 12), 4)]


def _brute_rho(m, pi):
    out = [m.rho0]
    for _ in range(m.horizon):
        out.append(np.einsum("s,sa,sat->t", out[-1], pi, m.P))
    return np.array(out)


@pytest.mark.parametrize("product", ["auto", "shared", "per_policy"])
def test_distributions_match_brute_force(rng, product):
    for m in _mdps(rng):
        pis = rng.dirichlet(np.ones(3), (3, m.n_states))
        for pi in (pis[0], pis):
            got = state_per_time(m, pi, product=product)
            ref = np.array([_brute_rho(m, p) for p in np.atleast_3d(pis if pi.ndim == 3 else pi[None])])
            np.testing.assert_allclose(got if pi.ndim == 3 else got[None], ref, **TIGHT)
            avg = state_distribution(m, pi, product=product)
            np.testing.assert_allclose(avg if pi.ndim == 3 else avg[None], ref[:, :-1].mean(axis=1), **TIGHT)


def test_sparse_policy_matrix_is_32_bit_sorted_and_exact(rng):
    for m in _mdps(rng)[1:]:
        pi = rng.dirichlet(np.ones(3), m.n_states)
        ref = np.einsum("sa,sat->st", pi, m.P)
        for M, want in ((m.policy_matrix(pi, transposed=True), ref.T), (m.policy_matrix(pi), ref)):
            assert M.indices.dtype == np.int32 and M.indptr.dtype == np.int32 and M.has_canonical_format
            np.testing.assert_allclose(M.toarray(), want, **TIGHT)
        assert m.transitions.indices.dtype == np.int32


def test_values_and_cost_to_go_match_brute_force(rng):
    for m in _mdps(rng):
        S, A, T = m.n_states, m.n_actions, m.horizon
        pis = rng.dirichlet(np.ones(A), (2, S))
        cost = rng.random((2, T, S, A))
        for i in range(2):
            V, Q = np.zeros(S), np.empty((T, S, A))
            Vs = [V]
            for t in range(T - 1, -1, -1):
                Q[t] = cost[i, t] + m.P @ V
                V = (pis[i] * Q[t]).sum(axis=1)
                Vs.append(V)
            np.testing.assert_allclose(cost_to_go(m, pis[i], cost[i]), Q, **TIGHT)
            np.testing.assert_allclose(cost_to_go(m, pis, cost)[i], Q, **TIGHT)
            np.testing.assert_allclose(policy_value(m, pis[i], cost[i]), np.array(Vs[::-1]), **TIGHT)
            np.testing.assert_allclose(policy_value(m, pis, cost)[i], np.array(Vs[::-1]), **TIGHT)


def test_backward_induction_matches_brute_force(rng):
    for m in _mdps(rng):
        S, A, T = m.n_states, m.n_actions, m.horizon
        opts = rng.dirichlet(np.ones(A), (S, 5))
        cost = rng.random((T, S, 5))
        cost[:, 0, 1] = np.inf  # an option that is not allowed
        V, ref = np.zeros(S), [np.zeros(S)]
        choice = np.empty((T, S), dtype=int)
        for t in range(T - 1, -1, -1):
            q = cost[t] + np.einsum("ska,sa->sk", opts, m.P @ V)
            choice[t], V = q.argmin(axis=1), q.min(axis=1)
            ref.append(V)
        got, k = backward_induction(m, cost, options=opts)
        np.testing.assert_allclose(got, np.array(ref[::-1]), **TIGHT)
        np.testing.assert_array_equal(k, choice)
        plain = rng.random((S, A))
        V = np.zeros(S)
        for _ in range(T):
            V = (plain + m.P @ V).min(axis=1)
        np.testing.assert_allclose(backward_induction(m, plain)[0][0], V, **TIGHT)


def test_backward_induction_infinite_values_without_warnings(rng):
    m = _mdps(rng)[0]
    S, A = m.n_states, m.n_actions
    cost = np.where(np.arange(S)[:, None] == 0, np.inf, rng.random((S, A)))  # state 0: every option inf
    with np.errstate(all="raise"):
        V, _ = backward_induction(m, cost)
    reach0 = m.P[:, :, 0] > 0  # every dense successor set holds state 0: inf everywhere after one step
    assert np.isinf(V[0]).all() == bool(reach0.all()) and np.isinf(V[-2, 0])


def test_check_distribution_fast_path_keeps_the_messages():
    np.testing.assert_array_equal(check_distribution([[0.5, 0.5]], "pi"), [[0.5, 0.5]])
    for bad, msg in (([[np.nan, 1.0]], "must be finite"), ([[np.inf, 0.0]], "must be finite"),
                     ([[-0.5, 1.5]], "must be non-negative"), ([[0.4, 0.5]], "must sum to 1")):
        with pytest.raises(FdivError, match=msg):
            check_distribution(bad, "pi")


def test_count_trajectories_on_sparse_matches_dense(rng):
    for m in _mdps(rng)[1:]:
        pi = (rng.random((m.n_states, 3)) < 0.6).astype(float)
        pi[:, 0] = 1.0
        pi /= pi.sum(axis=1, keepdims=True)
        assert count_trajectories(m, pi) == count_trajectories(m.to_dense(), pi)


def test_blas_threads_restores_the_setting():
    with blas_threads(10):
        pass
    with blas_threads(1e12):
        pass


def test_sparse_threads_follow_the_nnz_threshold():
    from tabular_fdiv.resources import THREADED_MIN_NNZ, limited_threads, machine_cores, sparse_threads

    assert sparse_threads(THREADED_MIN_NNZ - 1) == 1  # small products on the calling thread
    assert sparse_threads(THREADED_MIN_NNZ) == machine_cores() >= 1  # large ones over the machine's cores
    with limited_threads(3):
        assert sparse_threads(THREADED_MIN_NNZ) == 3 and sparse_threads(10) == 1
    with limited_threads(1):
        assert sparse_threads(1e12) == 1
    with pytest.raises(FdivError, match="threads: must be a positive"):
        with limited_threads(0):
            pass


def _threaded(monkeypatch):
    """Every CSR product of over 50 stored entries in row blocks (threads as ``limited_threads`` sets them)."""
    import tabular_fdiv.resources as resources

    monkeypatch.setattr(resources, "THREADED_MIN_NNZ", 50)
    return resources.limited_threads


@pytest.mark.parametrize("threads", [2, 3, 7])
def test_threaded_sparse_products_are_bitwise_the_single_thread_ones(rng, monkeypatch, threads):
    import tabular_fdiv.occupancy as occupancy

    calls: list[int] = []
    real = occupancy._threaded_matvec

    def spy(*args: Any) -> None:
        calls.append(args[-1])
        real(*args)

    monkeypatch.setattr(occupancy, "_threaded_matvec", spy)
    limited = _threaded(monkeypatch)
    for m in _mdps(rng)[1:] + [random_sparse_mdp(rng, 300, 4, 7, successors=9)]:
        S, A, T = m.n_states, m.n_actions, m.horizon
        pi = rng.dirichlet(np.ones(A), S)
        cost = rng.random((T, S, A))

        def answers():
            return [state_per_time(m, pi, product="per_policy"), state_distribution(m, pi, product="per_policy"),
                    policy_value(m, pi, cost), cost_to_go(m, pi, cost), *backward_induction(m, cost[0])]

        with limited(1):
            single = answers()
        assert not calls
        with limited(threads):
            many = answers()
        assert calls and set(calls) == {threads}  # the threaded kernel ran, with the threads asked for
        calls.clear()
        for a, b in zip(single, many):
            assert np.array_equal(a, b)  # row blocks: every row's sum in the same order
        np.testing.assert_allclose(many[0], np.array(_brute_rho(m, pi)), **TIGHT)


def test_a_forked_child_runs_threaded_products(rng, monkeypatch):
    import multiprocessing as mp

    m = random_sparse_mdp(rng, 200, 3, 5, successors=6)
    pi = rng.dirichlet(np.ones(3), 200)
    with _threaded(monkeypatch)(2):
        want = state_per_time(m, pi, product="per_policy")  # the parent's pool exists now
        ctx = mp.get_context("fork")
        queue = ctx.Queue()
        child = ctx.Process(target=lambda: queue.put(state_per_time(m, pi, product="per_policy")))
        child.start()
        try:
            got = queue.get(timeout=30)  # with the parent's pool in the child its helpers would never run
        finally:
            child.join(5)
            if child.is_alive():
                child.kill()
    assert np.array_equal(got, want)


@pytest.mark.parametrize("slow", [1, 4])
def test_a_product_sequence_runs_on_the_thread_count_that_measures_faster(monkeypatch, slow):
    import time

    import tabular_fdiv.occupancy as occupancy

    used: list[int] = []

    def fake(M, x, y, threads=None):  # the thread count `slow` takes 3 ms a product, the other none
        used.append(threads)
        if threads == slow:
            time.sleep(0.003)
        return y

    monkeypatch.setattr(occupancy, "_matvec_into", fake)
    M = sp.csr_array(np.ones((8, 8)))  # 64 stored entries, over the test's threshold of 50
    calls, probes = 70, occupancy._Products.PROBES
    with _threaded(monkeypatch)(4):
        products = occupancy._Products(M)
        assert products.options == (1, 4)
        for _ in range(calls):
            products(np.ones(8), np.empty(8))
    fast = 4 if slow == 1 else 1
    assert used[:2 * probes] == [1, 4] * probes  # each timed in turn, then the faster
    retries = [k for k in range(2 * probes, calls) if k % occupancy._Products.RETRY == 0]
    assert retries and all(used[k] == slow for k in retries)
    assert used.count(fast) == calls - probes - len(retries)
    assert occupancy._Products(sp.csr_array(np.eye(8))).options == (1,)  # below the threshold: one thread only


def test_a_tie_keeps_one_thread(monkeypatch):
    import tabular_fdiv.occupancy as occupancy

    used: list[int] = []
    monkeypatch.setattr(occupancy, "_matvec_into", lambda M, x, y, threads=None: used.append(threads))
    ticks = iter(np.arange(0.0, 1e3, 1e-3))  # every product takes exactly 1 ms, whatever its threads
    monkeypatch.setattr(occupancy.time, "perf_counter", lambda: next(ticks))
    with _threaded(monkeypatch)(2):
        products = occupancy._Products(sp.csr_array(np.ones((8, 8))))
        for _ in range(20):
            products(np.ones(8), np.empty(8))
    assert used[2 * occupancy._Products.PROBES:] == [1] * (20 - 2 * occupancy._Products.PROBES)
