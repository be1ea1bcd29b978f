"""Sparse transitions: storage, validation, every exact kernel against the dense engine and brute force, both
products of the cost model, the sparse JSON form, sparse factories, and the commands at scale."""

import json
import math

import numpy as np
import pytest
import scipy.sparse as sp
from typer.testing import CliRunner

from tabular_fdiv import FdivError, FiniteMDP, gridworld, make_problem, random_mdp, random_sparse_mdp
from tabular_fdiv.analysis.certify import occupancy_program, time_indexed_occupancy
from tabular_fdiv.divergences import DIVERGENCES
from tabular_fdiv.problems.files import load_mdp_json, mdp_to_json
from tabular_fdiv.occupancy import (PRODUCTS, choose_product, cost_to_go, count_trajectories,
                                    enumerate_trajectories, product_costs, state_action_distribution,
                                    state_distribution, state_per_time)
from tabular_fdiv.analysis.optimize import rkl_backward
from tabular_fdiv.problems.record import json_count
from tabular_fdiv.resources import limited_memory
from tabular_fdiv.trajectory import DP_DIVERGENCES, dp_divergence, ever_reachable, reachable, sample_trajectories
from tabular_fdiv_cli import app

runner = CliRunner()
TIGHT = dict(rtol=1e-12, atol=1e-13)


def _pair(seed: int, S: int = 5, A: int = 3, T: int = 4, sparsity: float = 0.5):
    rng = np.random.default_rng(seed)
    dense = random_mdp(rng, S, A, T, sparsity=sparsity)
    return dense, dense.to_sparse(), rng


def _policies(rng, n, S, A, zeros=True):
    pi = rng.dirichlet(np.ones(A), (n, S))
    if zeros:
        drop = rng.random(pi.shape) < 0.3
        drop[..., 0] = False
        pi = np.where(drop, 0.0, pi)
        pi /= pi.sum(axis=-1, keepdims=True)
    return pi


# ------------------------------------------------------------------ storage and validation
def test_sparse_storage_is_read_only_and_equal_to_dense():
    dense, sparse, _ = _pair(0)
    assert sparse.sparse and not dense.sparse
    assert sparse == dense and dense == sparse
    assert sparse.transitions.shape == (15, 5)
    np.testing.assert_array_equal(sparse.P, dense.P)
    for arr in (sparse.transitions.data, sparse.transitions.indices, sparse.transitions.indptr):
        assert not arr.flags.writeable
    assert not dense.transitions.flags.writeable and np.shares_memory(dense.transitions, dense.P)
    assert sparse.nnz == np.count_nonzero(dense.P) == dense.nnz
    assert sparse.to_dense() == dense and dense.to_sparse().sparse


def test_read_only_inputs_are_not_copied():
    P = np.random.default_rng(1).dirichlet(np.ones(4), (4, 2))
    P.setflags(write=False)
    m = FiniteMDP(P, np.full(4, 0.25), 3)
    assert np.shares_memory(m.P, P)
    csr = sp.csr_array(P.reshape(8, 4))
    for a in (csr.data, csr.indices, csr.indptr):
        a.setflags(write=False)
    ms = FiniteMDP(csr, np.full(4, 0.25), 3)
    assert np.shares_memory(ms.transitions.data, csr.data)
    writable = sp.csr_array(P.reshape(8, 4))
    mw = FiniteMDP(writable, np.full(4, 0.25), 3)
    assert not np.shares_memory(mw.transitions.data, writable.data)  # a writable input is copied


@pytest.mark.parametrize("edit, message", [
    (lambda M: M.__setitem__((0, 1), -0.5), "transitions[0, 0, 1]: must be non-negative"),
    (lambda M: M.__setitem__((3, 2), np.nan), "transitions[1, 1, 2]: must be finite"),
    (lambda M: M.__setitem__((5, 0), M[5, 0] + 0.25), "transitions[2, 1]: must sum to 1"),
])
def test_sparse_validation_names_the_entry(edit, message):
    M = np.random.default_rng(2).dirichlet(np.ones(3), 6)
    edit(M)
    with pytest.raises(FdivError, match=message.replace("[", r"\[").replace("]", r"\]")):
        FiniteMDP(sp.csr_array(M), np.full(3, 1 / 3), 2)


def test_sparse_validation_shape_and_missing_rows():
    with pytest.raises(FdivError, match=r"shape \(S\*A, S\)"):
        FiniteMDP(sp.csr_array(np.ones((5, 3)) / 3), np.full(3, 1 / 3), 2)
    M = sp.csr_array(np.vstack([np.eye(3)[[0, 1]], np.zeros((1, 3)), np.eye(3)[[2, 0, 1]]]))
    with pytest.raises(FdivError, match=r"transitions\[1, 0\]: must sum to 1 within 1e-09 \(got 0\.0\)"):
        FiniteMDP(M, np.full(3, 1 / 3), 2)
    with pytest.raises(FdivError, match=r"actions: must list 2 labels .* \(got 3 labels\)"):
        FiniteMDP(sp.csr_array(np.eye(3)[[0, 1, 2, 0, 1, 2]]), np.full(3, 1 / 3), 2, actions=("a", "b", "c"))


def test_dense_view_of_a_sparse_mdp_is_guarded():
    m = random_sparse_mdp(np.random.default_rng(3), 2000, 4, 5)
    with limited_memory(10 * 1024 * 1024):
        with pytest.raises(FdivError, match="transitions: a dense copy"):
            m.P  # noqa: B018


def test_duplicates_are_summed_and_zeros_dropped():
    rows, cols = [0, 0, 0, 1, 1, 2, 3], [1, 1, 0, 0, 1, 1, 0]
    vals = [0.25, 0.25, 0.5, 1.0, 0.0, 1.0, 1.0]  # a duplicate (0, 1) and an explicit zero (1, 1)
    M = sp.coo_array((vals, (rows, cols)), shape=(4, 2))
    m = FiniteMDP(M, np.array([1.0, 0.0]), 2)
    np.testing.assert_array_equal(m.P[0, 0], [0.5, 0.5])
    assert m.nnz == 5 and np.all(m.transitions.data > 0)


# ------------------------------------------------------------------ kernels: dense == sparse == brute force
@pytest.mark.parametrize("seed", range(12))
def test_every_kernel_agrees_dense_and_sparse(seed):
    dense, sparse, rng = _pair(seed, S=int(2 + seed % 5), A=int(1 + seed % 3), T=int(1 + seed % 4))
    S, A = dense.n_states, dense.n_actions
    pi = _policies(rng, 4, S, A)
    expert = _policies(rng, 1, S, A)[0]
    for product in PRODUCTS:
        np.testing.assert_allclose(state_per_time(sparse, pi, product=product), state_per_time(dense, pi), **TIGHT)
        np.testing.assert_allclose(state_distribution(sparse, pi, product=product), state_distribution(dense, pi),
                                   **TIGHT)
        np.testing.assert_allclose(state_action_distribution(dense, pi, product=product),
                                   state_action_distribution(sparse, pi), **TIGHT)
    cost = rng.normal(size=(4, dense.horizon, S, A))
    np.testing.assert_allclose(cost_to_go(sparse, pi, cost), cost_to_go(dense, pi, cost), **TIGHT)
    np.testing.assert_array_equal(reachable(sparse, pi), reachable(dense, pi))
    np.testing.assert_array_equal(ever_reachable(sparse, pi), reachable(dense, pi).any(axis=1))
    assert count_trajectories(sparse, pi) == count_trajectories(dense, pi)
    ts, td = enumerate_trajectories(sparse, pi), enumerate_trajectories(dense, pi)
    np.testing.assert_array_equal(ts.states, td.states)
    np.testing.assert_allclose(ts.prob, td.prob, **TIGHT)
    for key in DP_DIVERGENCES[:-1] + ("alpha",):
        a, b = dp_divergence(sparse, expert, pi, key), dp_divergence(dense, expert, pi, key)
        np.testing.assert_array_equal(np.isinf(a), np.isinf(b))
        np.testing.assert_allclose(np.where(np.isinf(a), 0, a), np.where(np.isinf(b), 0, b), rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_sparse_kernels_equal_brute_force_enumeration(seed):
    _, sparse, rng = _pair(100 + seed, S=4, A=2, T=3)
    pi = _policies(rng, 1, 4, 2)[0]
    expert = _policies(rng, 1, 4, 2)[0]
    t = enumerate_trajectories(sparse, np.stack([expert, pi]))
    # per-time state distributions by summing trajectory probabilities
    rho_t = np.zeros((4, 4))
    for k in range(4):
        np.add.at(rho_t[k], t.states[:, k], t.prob[1])
    np.testing.assert_allclose(state_per_time(sparse, pi), rho_t, rtol=1e-12, atol=1e-14)
    for key in ("kl", "rkl", "hellinger", "pearson", "neyman"):
        d = DIVERGENCES[key]
        brute = float(d(t.prob[0], t.prob[1]))
        exact = dp_divergence(sparse, expert, pi, key)
        if math.isinf(brute):
            assert math.isinf(exact)
        else:
            assert exact == pytest.approx(brute, rel=1e-10, abs=1e-12)


def test_both_products_identical_on_a_sparse_grid_and_a_dense_one():
    g = gridworld(rows=16, cols=17, horizon=12)
    assert g.mdp.sparse
    pi = np.random.default_rng(5).dirichlet(np.ones(4), (3, g.mdp.n_states))
    for m in (g.mdp, g.mdp.to_dense()):
        a = state_per_time(m, pi, product="shared")
        b = state_per_time(m, pi, product="per_policy")
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(a.sum(axis=-1), 1.0, atol=1e-12)


def test_cost_model_picks_the_cheaper_product():
    dense1000 = random_mdp(np.random.default_rng(0), 300, 4, 3)
    assert choose_product(dense1000, 1, 100) == "per_policy"  # one policy: form P_pi once
    sparse = random_sparse_mdp(np.random.default_rng(0), 1000, 4, 10)
    assert choose_product(sparse, 1000, 2) == "shared"  # few steps: building 1,000 P_pi^T does not pay
    costs = product_costs(sparse, 1, 100)
    assert set(costs) == {"shared", "per_policy"} and all(v > 0 for v in costs.values())
    with limited_memory(1024):
        assert product_costs(dense1000, 10, 100)["per_policy"] == math.inf  # its matrices would not fit
        assert choose_product(dense1000, 10, 100) == "shared"
    with pytest.raises(FdivError, match="product: unknown product 'fast'"):
        choose_product(sparse, 1, 1, "fast")


def test_backward_induction_and_convex_program_on_sparse():
    g = gridworld(rows=4, cols=5, horizon=5)
    sg = type(g)(**{**g.__dict__, "mdp": g.mdp.to_sparse()})
    a, b = rkl_backward(g), rkl_backward(sg)
    assert a[0] == pytest.approx(b[0], rel=1e-12)
    np.testing.assert_array_equal(a[2], b[2])
    pi = a[1]
    np.testing.assert_allclose(time_indexed_occupancy(sg, pi), time_indexed_occupancy(g, pi), **TIGHT)
    small = gridworld(horizon=3)
    ssmall = type(small)(**{**small.__dict__, "mdp": small.mdp.to_sparse()})
    r1, r2 = occupancy_program(small, "js"), occupancy_program(ssmall, "js")
    assert r1.exact_value == pytest.approx(r2.exact_value, rel=1e-7, abs=1e-9)


def test_sampling_from_sparse_rows_matches_the_probabilities():
    m = random_sparse_mdp(np.random.default_rng(7), 50, 3, 4, successors=4)
    rng = np.random.default_rng(8)
    s = np.full(200_000, 7)
    a = np.full(200_000, 2)
    nxt = m.sample_next(rng, s, a)
    p = m.P[7, 2]
    freq = np.bincount(nxt, minlength=50) / nxt.size
    se = np.sqrt(p * (1 - p) / nxt.size)
    assert np.all(np.abs(freq - p) <= 5 * se + 1e-12)
    assert np.all(freq[p == 0] == 0)
    states, actions = sample_trajectories(m, np.full((50, 3), 1 / 3), 1000, rng)
    assert states.shape == (1000, 5) and actions.shape == (1000, 4)
    ok = m.P[states[:, :-1], actions, states[:, 1:]] > 0
    assert ok.all()  # every sampled step is a positive transition


# ------------------------------------------------------------------ factories
def _reference_grid(rows, cols, blocked, terminal, eps2):
    """The gridworld kernel by an explicit loop over cells (random slips), dense."""
    moves = [(-1, 0), (0, 1), (1, 0), (0, -1)]
    S = rows * cols
    D = np.zeros((S, 4, S))
    for r in range(rows):
        for c in range(cols):
            for m, (dr, dc) in enumerate(moves):
                nr, nc = r + dr, c + dc
                if not (0 <= nr < rows and 0 <= nc < cols) or (nr, nc) in blocked:
                    nr, nc = r, c
                D[r * cols + c, m, nr * cols + nc] = 1.0
    P = (1 - eps2) * D + eps2 * D.mean(axis=1, keepdims=True)
    P[terminal] = 0.0
    P[terminal, :, terminal] = 1.0
    return P


def test_large_gridworld_is_sparse_and_exact():
    g = gridworld(rows=16, cols=17, eps2=0.2, obstacles=[(5, 5), (8, 2)])
    assert g.mdp.sparse
    ref = _reference_grid(16, 17, {(5, 5), (8, 2)}, 8, 0.2)
    np.testing.assert_allclose(g.mdp.P, ref, rtol=0, atol=1e-15)
    assert not gridworld().mdp.sparse  # small grids stay dense


def test_taxi_builds_sparse_and_agrees_with_its_dense_copy():
    pytest.importorskip("gymnasium")
    p = make_problem("Taxi-v4", horizon=6)
    assert p.mdp.sparse
    d = p.mdp.to_dense()
    np.testing.assert_allclose(state_per_time(p.mdp, p.expert), state_per_time(d, p.expert), **TIGHT)
    assert dp_divergence(p.mdp, p.expert, np.full_like(p.expert, 1 / 6), "rkl") == pytest.approx(
        dp_divergence(d, p.expert, np.full_like(p.expert, 1 / 6), "rkl"), rel=1e-12)


# ------------------------------------------------------------------ the sparse JSON form
def _sparse_doc(S=3, A=2):
    P = np.random.default_rng(9).dirichlet(np.ones(S), (S, A))
    entries = [[s, a, t, float(P[s, a, t])] for s in range(S) for a in range(A) for t in range(S)]
    return {"horizon": 3, "initial": [1.0] + [0.0] * (S - 1), "transitions": {"shape": [S, A, S], "entries": entries},
            "policies": {"expert": (np.ones((S, A)) / A).tolist()}}, P


def test_sparse_json_reads_as_the_dense_form():
    doc, P = _sparse_doc()
    m, _ = load_mdp_json(doc)
    assert m.sparse
    np.testing.assert_allclose(m.P, P, rtol=0, atol=1e-15)
    dense_doc = doc | {"transitions": P.tolist()}
    assert load_mdp_json(dense_doc)[0] == m
    # duplicates are summed
    e = doc["transitions"]["entries"]
    half = [[s, a, t, p / 2] for s, a, t, p in e]
    m2, _ = load_mdp_json(doc | {"transitions": {"shape": [3, 2, 3], "entries": half + half}})
    np.testing.assert_allclose(m2.P, P, rtol=0, atol=1e-15)


def test_sparse_json_round_trips_through_export():
    m = random_sparse_mdp(np.random.default_rng(10), 30, 3, 4, successors=3)
    doc = json.loads(json.dumps(mdp_to_json(m, {"expert": np.full((30, 3), 1 / 3)})))
    assert set(doc["transitions"]) == {"shape", "entries"}
    back, _ = load_mdp_json(doc)
    assert back.sparse and back.transitions.shape == m.transitions.shape
    assert (back.transitions != m.transitions).nnz == 0


@pytest.mark.parametrize("transitions, message", [
    ({"shape": [3, 2, 3]}, "transitions: a sparse form has exactly the keys"),
    ({"shape": [3, 2], "entries": [[0, 0, 0, 1.0]]}, "transitions.shape: must be"),
    ({"shape": [3, 2, 4], "entries": [[0, 0, 0, 1.0]]}, "transitions.shape: the next-state size"),
    ({"shape": [3, 2, 3], "entries": []}, "transitions.entries: must be a non-empty list"),
    ({"shape": [3, 2, 3], "entries": [[0, 0, 0]]}, r"transitions.entries\[0\]: must be \[s, a, s_next, p\]"),
    ({"shape": [3, 2, 3], "entries": [[0, 2, 0, 1.0]]}, r"transitions.entries\[0\]: a must be an integer in \[0, 1\]"),
    ({"shape": [3, 2, 3], "entries": [[0, 0, True, 1.0]]}, r"transitions.entries\[0\]: s_next must be an integer"),
    ({"shape": [3, 2, 3], "entries": [[0, 0, 0, "1"]]},
     r"transitions.entries\[0\].p: must be a number >= 0 \(got \"1\"\)"),
    ({"shape": [3, 2, 3], "entries": [[0, 0, 0, -1.0]]},
     r"transitions.entries\[0\].p: must be a number >= 0 \(got -1.0\)"),
    ({"shape": [3, 2, 3], "entries": [[s, a, s, 1.0] for s in range(3) for a in range(2) if (s, a) != (2, 1)]},
     r"transitions\[2, 1\]: must sum to 1"),
])
def test_sparse_json_errors_are_one_line_with_exit_2(tmp_path, transitions, message):
    doc, _ = _sparse_doc()
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc | {"transitions": transitions}))
    with pytest.raises(FdivError, match=message):
        load_mdp_json(path)
    r = runner.invoke(app, ["occupancy", "--mdp", str(path)])
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert len([ln for ln in r.output.splitlines() if ln.strip()]) == 1


# ------------------------------------------------------------------ commands
def test_occupancy_omits_large_arrays_and_writes_npz(tmp_path, monkeypatch):
    from tabular_fdiv_cli import reports

    monkeypatch.setattr(reports, "REPORT_ENTRIES", 200)  # per-time 21 x 42 omitted; 42 and 168 printed
    out = tmp_path / "occ.npz"
    r = runner.invoke(app, ["occupancy", "--env", "gridworld", "--rows", "6", "--cols", "7", "--horizon", "20",
                            "--json", "--npz", str(out)])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.output)
    assert rep["state_per_time"] is None and "state_per_time" in rep["omitted"]
    assert rep["state"] is not None  # 42 entries
    with np.load(out) as z:
        g = gridworld(rows=6, cols=7, horizon=20)
        np.testing.assert_allclose(z["state_per_time"], state_per_time(g.mdp, g.expert), **TIGHT)
        np.testing.assert_allclose(z["state"], rep["state"], rtol=0, atol=0)
        np.testing.assert_allclose(z["state_action"], np.array(rep["state_action"]), rtol=0, atol=0)
    r2 = runner.invoke(app, ["occupancy", "--env", "gridworld", "--rows", "6", "--cols", "7", "--horizon", "20",
                             "--json", "--per-time"])
    assert json.loads(r2.output)["state_per_time"] is not None
    bad = runner.invoke(app, ["occupancy", "--env", "bandit", "--npz", str(tmp_path / "nodir" / "x.npz")])
    assert bad.exit_code == 2 and "npz: the folder" in bad.output and "does not exist" in bad.output
    assert not list(tmp_path.glob(".fdiv-*"))


def test_optimize_time_indexed_npz_matches_the_library(tmp_path, monkeypatch):
    from tabular_fdiv_cli import reports

    monkeypatch.setattr(reports, "REPORT_ENTRIES", 50)
    out = tmp_path / "opt.npz"
    r = runner.invoke(app, ["optimize", "--env", "gridworld", "--rows", "5", "--cols", "5", "--horizon", "8",
                            "--divergence", "rkl", "--level", "trajectory", "--time-indexed", "--json",
                            "--npz", str(out)])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.output)
    o = rep["optima"]["rkl"]
    assert o["policy"] is None and {"policy", "per_time"} <= set(o["omitted"])
    value, policy, choices, _ = rkl_backward(gridworld(rows=5, cols=5, horizon=8))
    with np.load(out) as z:
        np.testing.assert_array_equal(z["rkl.policy"], policy)
        np.testing.assert_array_equal(z["rkl.choices"], choices)
    assert o["value"] == pytest.approx(value, rel=1e-12)


def test_divergence_with_uniform_learner_on_any_deterministic_class(tmp_path):
    m = random_sparse_mdp(np.random.default_rng(11), 200, 4, 6, successors=5)
    doc = mdp_to_json(m, {"expert": np.random.default_rng(12).dirichlet(np.ones(4), 200)})
    doc |= {"expert": "expert", "class": {"kind": "deterministic", "noise": "uniform", "eps": 0.1}}
    path = tmp_path / "sparse.json"
    path.write_text(json.dumps(doc))
    r = runner.invoke(app, ["divergence", "--mdp", str(path), "--learner", "uniform",
                            "--divergence", "kl,rkl,hellinger", "--json"])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.output)
    pe = np.array(doc["policies"]["expert"])
    for key in ("kl", "rkl", "hellinger"):
        assert rep["trajectory"][key] == pytest.approx(dp_divergence(m.to_dense(), pe, np.full((200, 4), 0.25), key),
                                                       rel=1e-12)
    assert rep["problem"]["class_size"] == "2.58e+120"  # 4^200, too long to print as an integer


def test_json_count():
    assert json_count(12) == 12 and json_count(10**18 - 1) == 10**18 - 1
    assert json_count(4**64) == "3.40e+38"
    assert json_count(4**90000).endswith("e+54185")


def test_enumerate_refuses_a_class_too_large_to_print():
    r = runner.invoke(app, ["enumerate", "--env", "gridworld", "--rows", "300", "--cols", "300"])
    assert r.exit_code == 2
    assert r.stderr.strip() == ("error: policy class: 6.27e+54184 policies exceed the enumeration limit 16,777,216; "
                                "fdiv optimize finds optima without enumerating the class")
