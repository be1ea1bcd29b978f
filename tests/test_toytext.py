"""Gymnasium toy-text environments as problems: the MDP read from the model table, checked
against rollouts of the real environment; the optimal expert; the errors."""

import dataclasses
import math
import subprocess
import sys
from types import SimpleNamespace
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from tabular_fdiv import FdivError  # noqa: E402
from tabular_fdiv.occupancy import state_per_time  # noqa: E402
from tabular_fdiv.policy import get_noise  # noqa: E402
from tabular_fdiv.problems.record import Problem  # noqa: E402
from tabular_fdiv.resources import limited_memory  # noqa: E402
from tabular_fdiv.problems.toytext import GymSettings, optimal_q, parse_env_args, toytext_mdp  # noqa: E402

NOT_SLIPPERY = (("is_slippery", False),)
FROZEN_HOLES = {5, 7, 11, 12}
FROZEN_GOAL = 15


def _make(env_id, env_args=()):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return gym.make(env_id, **dict(env_args))


# ------------------------------------------------------------------ structure
@pytest.mark.parametrize("env_id, env_args, S, A, n_absorbing, n_copies", [
    ("FrozenLake-v1", (), 16, 4, 5, 0),
    ("FrozenLake-v1", NOT_SLIPPERY, 16, 4, 5, 0),
    ("FrozenLake8x8-v1", (), 64, 4, 11, 0),
    ("CliffWalking-v1", (), 48, 4, 1, 0),
    ("CliffWalkingSlippery-v1", (), 48, 4, 1, 0),
    ("Taxi-v4", (), 504, 6, 4, 4),
])
def test_structure(env_id, env_args, S, A, n_absorbing, n_copies):
    p = GymSettings(env_id, horizon=10, env_args=env_args).build()
    m = p.mdp
    assert isinstance(p, Problem) and p.kind == "gym" and m.name == env_id
    assert m.P.shape == (S, A, S) and m.rho0.shape == (S,) and m.horizon == 10
    assert np.allclose(m.P.sum(axis=2), 1.0, atol=1e-12) and m.rho0.sum() == pytest.approx(1.0)
    fixed = [s for s, o in enumerate(p.policy_class.options) if o.shape[0] == 1]
    assert len(fixed) == n_absorbing
    for s in fixed:  # absorbing: every action loops, the expert and the class are uniform there
        assert np.array_equal(m.P[s, :, s], np.ones(A))
        assert np.allclose(p.expert[s], 1.0 / A) and np.allclose(p.policy_class.options[s], 1.0 / A)
        assert m.rho0[s] == 0
    assert p.policy_class.size == A ** (S - n_absorbing)
    assert sum(lab.endswith("*") for lab in m.states) == n_copies
    assert p.class_spec.to_dict() == {"kind": "deterministic", "noise": "uniform", "eps": 0.1}
    assert p.modes is None and p.family_factory is None


def test_frozenlake_labels_layout_and_class_size():
    p = GymSettings("FrozenLake-v1", horizon=5).build()
    m = p.mdp
    assert m.actions == ("left", "down", "right", "up")
    assert m.states[:5] == ("0,0", "0,1", "0,2", "0,3", "1,0") and m.states[15] == "3,3"
    assert p.policy_class.size == 4 ** 11  # 16 cells less 4 holes and the goal
    fixed = {s for s, o in enumerate(p.policy_class.options) if o.shape[0] == 1}
    assert fixed == FROZEN_HOLES | {FROZEN_GOAL}
    lay = p.layout
    assert (lay.rows, lay.cols, lay.start) == (4, 4, 0)
    assert dict(lay.marks) == {**{h: "H" for h in FROZEN_HOLES}, FROZEN_GOAL: "G"}
    assert lay.to_dict()["marks"] == [[5, "H"], [7, "H"], [11, "H"], [12, "H"], [15, "G"]]
    assert p.describe()["settings"] == {"env": "FrozenLake-v1", "horizon": 5, "env_args": [], "noise": "uniform",
                                       "eps": 0.1, "expert": "optimal", "gamma": 0.99}


def test_cliffwalking_and_taxi_labels():
    c = GymSettings("CliffWalking-v1", horizon=5).build()
    assert c.mdp.actions == ("up", "right", "down", "left") and c.mdp.states[36] == "3,0"
    assert (c.layout.rows, c.layout.cols, c.layout.start) == (4, 12, 36)
    assert dict(c.layout.marks) == {**{36 + k: "C" for k in range(1, 11)}, 47: "G"}
    assert c.mdp.P[47, 0, 47] == 1.0 and c.mdp.P[46, 1, 47] == 1.0  # the goal absorbs
    assert c.mdp.P[36, 1, 36] == 1.0  # stepping into the cliff: back to the start, not terminal
    t = GymSettings("Taxi-v4", horizon=5).build()
    assert t.mdp.actions == ("south", "north", "east", "west", "pickup", "dropoff") and t.layout is None
    env = _make("Taxi-v4")
    assert t.mdp.states[:500] == tuple(",".join(map(str, env.unwrapped.decode(s))) for s in range(500))
    copies = t.mdp.states[500:]
    assert copies == ("0,0,0,0*", "0,4,1,1*", "4,0,2,2*", "4,3,3,3*")
    # the delivered state keeps its own dynamics; the drop-off that delivers goes to the copy
    x = t.mdp.states.index("0,0,0,0")
    assert t.mdp.P[x, 5, x] == 1.0 and t.mdp.P[x, 1, x] == 1.0
    carrying = t.mdp.states.index("0,0,4,0")
    assert t.mdp.P[carrying, 5, 500] == 1.0


def test_terminal_rule_on_a_stand_in():
    """Made absorbing (3; 4 once 3 is), copied (0: initial; 1: also entered without terminating)."""
    T, F = True, False
    table = {
        0: {0: [(1.0, 1, 1.0, T)], 1: [(0.5, 2, 0.0, F), (0.5, 3, 0.0, T)]},
        1: {0: [(1.0, 0, 0.0, F)], 1: [(1.0, 0, 0.0, F)]},
        2: {0: [(1.0, 1, 0.0, F)], 1: [(0.5, 0, 2.0, T), (0.5, 4, 1.0, T)]},
        3: {0: [(1.0, 4, 5.0, F)], 1: [(1.0, 3, 5.0, T)]},
        4: {0: [(1.0, 2, 7.0, F)], 1: [(1.0, 2, 7.0, F)]},
    }
    env = SimpleNamespace(P=table, initial_state_distrib=np.array([1.0, 0, 0, 0, 0]))
    mdp, R, absorbing = toytext_mdp(env, 3)
    assert mdp.states == ("0", "1", "2", "3", "4", "0*", "1*")
    assert absorbing.tolist() == [F, F, F, T, T, T, T]
    P = np.zeros((7, 2, 7))
    P[0, 0, 6] = 1.0
    P[0, 1, 2] = P[0, 1, 3] = 0.5
    P[1, :, 0] = 1.0
    P[2, 0, 1] = 1.0
    P[2, 1, 5] = P[2, 1, 4] = 0.5
    for x in (3, 4, 5, 6):
        P[x, :, x] = 1.0
    assert np.array_equal(mdp.P, P)
    assert np.array_equal(mdp.rho0, [1, 0, 0, 0, 0, 0, 0])
    assert np.array_equal(R, [[1, 0], [0, 0], [0, 1.5], [0, 0], [0, 0], [0, 0], [0, 0]])
    Q = optimal_q(mdp.P, R, 0.5)
    assert np.all(Q[absorbing] == 0)


# ------------------------------------------------------------------ against the real environment
def _rollouts(mdp, env_id, env_args, pi, n, seed):
    """Counts ``[t, s]`` of n rollouts of the real env under pi; after termination, the absorbing state."""
    S, A, T = mdp.n_states, mdp.n_actions, mdp.horizon
    index = {lab: i for i, lab in enumerate(mdp.states)}
    rng = np.random.default_rng(seed)
    acts = np.empty((n, T, S), dtype=np.int8)  # the action each episode would take at (t, s)
    for s in range(S):
        acts[:, :, s] = rng.choice(A, size=(n, T), p=pi[s])
    visits = np.empty((n, T + 1), dtype=np.int64)
    env = _make(env_id, env_args)
    obs, _ = env.reset(seed=seed)
    for i in range(n):
        if i:
            obs, _ = env.reset()
        s = visits[i, 0] = int(obs)
        for t in range(T):
            obs, _, terminated, truncated, _ = env.step(int(acts[i, t, s]))
            assert not truncated
            s = int(obs)
            if terminated:
                s = index.get(mdp.states[s] + "*", s)
                visits[i, t + 1:] = s
                break
            visits[i, t + 1] = s
    env.close()
    return np.stack([np.bincount(visits[:, t], minlength=S) for t in range(T + 1)])


def _agree(exact, counts, n):
    freq = counts / n
    se = np.maximum(np.sqrt(exact * (1 - exact) / n), 1.0 / n)
    assert np.all(counts[exact == 0] == 0)
    z = np.abs(freq - exact) / se
    assert z.max() <= 5, f"max z = {z.max():.2f} at (t, s) = {np.unravel_index(np.argmax(z), z.shape)}"


@pytest.mark.parametrize("env_id, env_args, T, n, reach", [
    ("FrozenLake-v1", (), 8, 20_000, 0.05),
    ("FrozenLake-v1", NOT_SLIPPERY, 8, 3_000, 0.3),
    ("CliffWalking-v1", (), 14, 3_000, 0.05),
    ("CliffWalkingSlippery-v1", (), 14, 3_000, 0.0),
    ("Taxi-v4", (), 12, 3_000, 0.05),
])
def test_state_per_time_matches_the_real_environment(env_id, env_args, T, n, reach):
    p = GymSettings(env_id, horizon=T, env_args=env_args).build()
    S, A = p.mdp.n_states, p.mdp.n_actions
    rng = np.random.default_rng(7)
    random_pi = rng.dirichlet(np.ones(A), size=S)
    for k, pi in enumerate((p.expert, random_pi)):
        exact = state_per_time(p.mdp, pi)
        _agree(exact, _rollouts(p.mdp, env_id, env_args, pi, n, seed=100 + k), n)
    # the expert reaches the absorbing states within T, so the terminal mapping is exercised
    absorbing = [s for s, o in enumerate(p.policy_class.options) if o.shape[0] == 1]
    assert state_per_time(p.mdp, p.expert)[-1, absorbing].sum() >= reach


# ------------------------------------------------------------------ the expert
def test_optimal_expert_on_deterministic_frozenlake():
    eps, gamma = 0.2, 0.9
    p = GymSettings("FrozenLake-v1", horizon=6, env_args=NOT_SLIPPERY, eps=eps, gamma=gamma).build()
    mdp, R, absorbing = toytext_mdp(_make("FrozenLake-v1", NOT_SLIPPERY), 6)
    Q = optimal_q(mdp.P, R, gamma)
    best = Q.max(axis=1)
    assert np.max(np.abs(Q - (R + gamma * mdp.P @ best))) < 1e-10  # Bellman optimality
    # from the start: down and right both reach the goal in six moves; left and up waste one
    assert Q[0] == pytest.approx([gamma ** 6, gamma ** 5, gamma ** 5, gamma ** 6], abs=1e-12)
    ties = Q >= best[:, None] - 1e-9
    assert ties[0].tolist() == [False, True, True, False]
    chosen = ties / ties.sum(axis=1, keepdims=True)
    want = get_noise("uniform")(chosen, eps)
    want[absorbing] = 0.25
    assert np.allclose(p.expert, want, atol=1e-15)
    assert np.allclose(p.expert[0], [eps / 4, (1 - eps) / 2 + eps / 4, (1 - eps) / 2 + eps / 4, eps / 4])
    uniform = GymSettings("FrozenLake-v1", horizon=6, expert="uniform").build()
    assert np.all(uniform.expert == 0.25)
    other = dataclasses.replace(p.settings, noise="uniform_other").build()
    assert np.allclose(other.expert[1], get_noise("uniform_other")(chosen[1], eps))


@pytest.mark.parametrize("env_id", ["FrozenLake-v1", "CliffWalkingSlippery-v1", "Taxi-v4"])
def test_optimal_q_solves_the_bellman_equation(env_id):
    mdp, R, absorbing = toytext_mdp(_make(env_id), 3)
    Q = optimal_q(mdp.P, R, 0.99)
    assert np.max(np.abs(Q - (R + 0.99 * mdp.P @ Q.max(axis=1)))) < 1e-10
    assert np.all(Q[absorbing] == 0)


# ------------------------------------------------------------------ errors
def _error(match, fn, *args, **kwargs):
    with pytest.raises(FdivError) as info:
        fn(*args, **kwargs)
    msg = str(info.value)
    assert msg.startswith(match) and "\n" not in msg, msg
    return msg


def test_errors_when_making():
    msg = _error("env: unknown environment 'Nope-v0'", lambda: GymSettings("Nope-v0", horizon=3).build())
    assert "FrozenLake-v1" in msg and "bandit" in msg
    _error("env: unknown environment 'Taxi-v3'", lambda: GymSettings("Taxi-v3", horizon=3).build())
    _error("env: unknown environment", lambda: GymSettings("not an id!", horizon=3).build())
    _error("env: CartPole-v1 is not a tabular toy-text environment",
           lambda: GymSettings("CartPole-v1", horizon=3).build())
    msg = _error("env-arg: map_name=9x9 not accepted by FrozenLake-v1",
                 lambda: GymSettings("FrozenLake-v1", horizon=3, env_args=parse_env_args(["map_name=9x9"])).build())
    msg = _error("env-arg: nonsense=1 not accepted by FrozenLake-v1",
                 lambda: GymSettings("FrozenLake-v1", horizon=3, env_args=parse_env_args(["nonsense=1"])).build())
    assert "nonsense" in msg and "raised from" not in msg
    _error("env-arg: success_rate=2.0 not accepted by FrozenLake-v1",
           GymSettings("FrozenLake-v1", horizon=3, env_args=(("success_rate", 2.0),)).build)
    _error("env-arg: fickle_passenger=True not accepted by Taxi-v4",
           GymSettings("Taxi-v4", horizon=3, env_args=(("fickle_passenger", True),)).build)
    _error("env-arg: render_mode", GymSettings, "FrozenLake-v1", horizon=3, env_args=(("render_mode", "human"),))


@pytest.mark.parametrize("kwargs, field", [
    ({}, "horizon: required"),
    ({"horizon": 0}, "horizon:"),
    ({"horizon": True}, "horizon:"),
    ({"horizon": 1.5}, "horizon:"),
    ({"horizon": 3.0}, "horizon:"),
    ({"horizon": 10 ** 6 + 1}, "horizon:"),
    ({"horizon": 3, "eps": 2}, "eps:"),
    ({"horizon": 3, "eps": "x"}, "eps:"),
    ({"horizon": 3, "gamma": 1}, "gamma:"),
    ({"horizon": 3, "gamma": 0.0}, "gamma:"),
    ({"horizon": 3, "gamma": True}, "gamma:"),
    ({"horizon": 3, "expert": "best"}, "expert:"),
    ({"horizon": 3, "noise": "loud"}, "noise:"),
    ({"horizon": 3, "env_args": (("a", 1), ("a", 2))}, "env-arg:"),
    ({"horizon": 3, "env_args": ("a",)}, "env-arg:"),
])
def test_settings_validation(kwargs, field):
    _error(field, GymSettings, "FrozenLake-v1", **kwargs)


def test_settings_normalise():
    s = GymSettings(" FrozenLake-v1 ", horizon=np.int64(4), env_args={"is_slippery": False}, noise="UNIFORM",
                    expert="Optimal", gamma=0.5)
    assert (s.env, s.horizon, s.env_args, s.noise, s.expert) == ("FrozenLake-v1", 4, NOT_SLIPPERY, "uniform",
                                                                 "optimal")
    assert type(s.horizon) is int and GymSettings.kind == "gym"
    assert "env_args" in GymSettings.option_names()


def test_parse_env_args():
    # booleans are spelt true / false only (issue 23): TRUE stays text, refused where the keyword is a boolean
    assert parse_env_args(["is_slippery=false", "a=TRUE", "b=true", "n=3", "x=-1.5e2", "map_name=8x8", "s=nan",
                           "e="]) == (
        ("is_slippery", False), ("a", "TRUE"), ("b", True), ("n", 3), ("x", -150.0), ("map_name", "8x8"),
        ("s", "nan"), ("e", ""))
    assert parse_env_args([]) == ()
    _error("env-arg: expected key=value (got 'x')", parse_env_args, ["x"])
    _error("env-arg: empty key", parse_env_args, ["=1"])
    _error("env-arg: duplicate key 'a' in 'a=2'", parse_env_args, ["a=1", "a=2"])
    _error("env-arg:", parse_env_args, ["a-b=1"])


def test_size_guard_and_bad_tables():
    big = {s: {a: [(1.0, (s + a) % 9000, 0.0, False)] for a in range(4)} for s in range(9000)}
    table = SimpleNamespace(P=big, initial_state_distrib=np.full(9000, 1 / 9000))
    mdp, _, _ = toytext_mdp(table, 2)  # 9,000 states: sparse (a dense P would take 2.4 GiB)
    assert mdp.sparse and mdp.nnz == 36_000
    assert mdp.transitions[4 * 8999 + 3, 2] == 1.0  # (s + a) mod S
    with limited_memory(1 << 20):
        msg = _error("env: ", toytext_mdp, table, 2)
    assert "SimpleNamespace" in msg and "memory limit" in msg
    _error("env: SimpleNamespace is not a tabular", toytext_mdp, SimpleNamespace(), 2)
    bad = {0: {0: [(0.5, 0, 0.0, False)]}}
    _error("env: SimpleNamespace has a malformed model table at P[0][0]", toytext_mdp,
           SimpleNamespace(P=bad, initial_state_distrib=np.ones(1)), 2)
    ok = {0: {0: [(1.0, 0, 0.0, False)]}}
    _error("env: SimpleNamespace has no valid initial", toytext_mdp, SimpleNamespace(P=ok), 2)
    _error("horizon:", toytext_mdp, SimpleNamespace(P=ok, initial_state_distrib=np.ones(1)), 0)
    _error("gamma:", optimal_q, np.ones((1, 1, 1)), np.zeros((1, 1)), 1.0)


def test_no_warning_escapes():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = GymSettings("FrozenLake", horizon=3).build()  # gymnasium warns: unversioned id
    assert p.mdp.name == "FrozenLake-v1"


def test_missing_gymnasium(monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium", None)
    msg = _error("env: gymnasium is not installed", lambda: GymSettings("FrozenLake-v1", horizon=3).build())
    assert "tabular-fdiv[gym]" in msg


def test_import_does_not_import_gymnasium():
    code = "import sys, tabular_fdiv.problems.toytext; print('gymnasium' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_replace_rebuilds_another_reading():
    p = GymSettings("FrozenLake-v1", horizon=4, env_args=NOT_SLIPPERY, eps=0.0).build()
    q = dataclasses.replace(p.settings, eps=0.3).build()
    assert q.class_spec.eps == 0.3 and np.array_equal(p.mdp.P, q.mdp.P)
    assert math.isclose(q.policy_class.options[0][1, 1], 0.7 + 0.3 / 4)
