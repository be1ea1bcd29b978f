"""The paper's environments, random MDPs, the JSON format and the gymnasium adapter."""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.special import rel_entr

from tabular_fdiv import FdivError, bandit, gridworld, load_mdp_json, make_problem
from tabular_fdiv.problems.files import mdp_to_json
from tabular_fdiv.analysis.evaluate import evaluate_class


def test_bandit_distributions_closed_form():
    eps = 0.28
    b = bandit(eps)
    e = np.array([(1 - eps) / 2 + eps / 3, (1 - eps) / 2 + eps / 3, eps / 3])
    A = np.array([1 - eps + eps / 3, eps / 3, eps / 3])
    M = np.array([eps, eps, 1 - 2 * eps])
    assert np.allclose(b.expert[0], e, atol=1e-15)
    assert np.allclose(b.policies.pi[:, 0], [A, A[[1, 0, 2]], M], atol=1e-15)
    r = evaluate_class(b, divergences="kl,rkl")
    assert r.values["kl"][0] == pytest.approx(rel_entr(e, A).sum(), rel=1e-12)
    assert r.values["rkl"][2] == pytest.approx(rel_entr(M, e).sum(), rel=1e-12)


def test_bandit_h1_at_the_papers_eps():
    """The paper's Table 1 (a): RKL picks A (tied with B), JS and KL pick M at eps0 = 0.28."""
    r = evaluate_class(bandit(0.28), divergences="rkl,js,kl")
    names = r.names
    assert names[r.optimal["rkl"]] == "A" and [names[i] for i in r.ties["rkl"]] == ["A", "B"]
    assert names[r.optimal["js"]] == "M"
    assert names[r.optimal["kl"]] == "M"


@pytest.mark.parametrize("eps", [-0.1, 0.51, math.nan, "x"])
def test_bandit_rejects_eps(eps):
    with pytest.raises(FdivError, match="eps: must"):
        bandit(eps)


def test_gridworld_structure():
    g = gridworld()
    mdp = g.mdp
    assert mdp.P.shape == (9, 4, 9) and mdp.horizon == 6
    assert len(g.policies) == 4 ** 8
    T, S = 1, 7  # (0, 1) and (2, 1)
    assert mdp.rho0[S] == 1.0
    assert np.all(mdp.P[T, :, T] == 1.0)
    # from the top-left corner, "up" hits the wall: stays unless the slip moves it
    eps2 = 0.15
    assert mdp.P[0, 0, 0] == pytest.approx(1 - eps2 + eps2 * 2 / 4)  # up/left slips also stay
    # expert: two modes at S, up along the sides, into T from the top corners
    e = g.expert
    assert e[S, 1] == pytest.approx(e[S, 3]) and e[S, 1] == pytest.approx(0.5 * 0.86 + 0.14 / 4)
    assert np.argmax(e[6]) == 0 and np.argmax(e[0]) == 1 and np.argmax(e[2]) == 3
    assert np.allclose(g.policies.pi.sum(axis=-1), 1.0)


def test_gridworld_mirror_symmetry():
    """Reflecting left and right maps the default gridworld onto itself: mirrored policies tie."""
    g = gridworld()
    r = evaluate_class(g, divergences="kl,rkl,js,tv")
    choices = g.policies.choices
    mirror_state = np.array([3 * row + (2 - col) for row in range(3) for col in range(3)])
    mirror_action = np.array([0, 3, 2, 1, -1])  # up, right<->left, down; -1 stays -1
    mirrored = mirror_action[choices[:, mirror_state]]
    # index of each mirrored policy in the lexicographic class
    free = [s for s in range(9) if s != 1]
    idx = np.ravel_multi_index(tuple(mirrored[:, free].T), (4,) * 8)
    for key, v in r.values.items():
        assert np.allclose(v, v[idx], rtol=1e-12, atol=1e-14), key


def test_gridworld_corner_layout_and_errors():
    g = gridworld(start=(2, 0), terminal=(0, 2))
    e = g.expert
    assert e[6, 0] == pytest.approx(e[6, 1])  # up or right first
    with pytest.raises(FdivError, match="start: cell"):
        gridworld(start=(3, 1))
    with pytest.raises(FdivError, match="transition_noise: unknown model 'x'"):
        gridworld(transition_noise="x")
    with pytest.raises(FdivError, match=r"eps2: must be a number in \[0, 1\] \(got "):
        gridworld(eps2=1.5)
    with pytest.raises(FdivError, match=r"horizon: must be an integer in \[1, 1000000\] \(got 0\)"):
        gridworld(horizon=0)


def test_make_env_errors():
    pytest.importorskip("gymnasium")
    with pytest.raises(FdivError, match="env: unknown environment 'maze'"):
        make_problem("maze")
    with pytest.raises(FdivError, match="eps2: does not apply to bandit problems"):
        make_problem("bandit", eps2=0.1)
    assert make_problem("gridworld", eps=0.2).settings.eps == 0.2


def _doc():
    return {"horizon": 2, "initial": [1.0, 0.0], "transitions": [[[0.5, 0.5], [0.0, 1.0]], [[1.0, 0.0], [0.0, 1.0]]],
            "policies": {"e": [[0.5, 0.5], [1.0, 0.0]]}}


def test_json_round_trip(tmp_path):
    path = tmp_path / "m.json"
    path.write_text(json.dumps(_doc()))
    mdp, pols = load_mdp_json(path)
    assert mdp.horizon == 2 and set(pols) == {"e"}
    again, pols2 = load_mdp_json(mdp_to_json(mdp, pols))
    assert again == mdp and np.array_equal(pols2["e"], pols["e"])


@pytest.mark.parametrize("edit, match", [
    (lambda d: d.pop("horizon"), "missing key 'horizon'"),
    (lambda d: d.update(horizn=2), "unknown key 'horizn'"),
    (lambda d: d.update(horizon=True), r"horizon: must be an integer >= 1 \(got true\)"),
    (lambda d: d.update(horizon=0), r"horizon: must be an integer in \[1, 1000000\] \(got 0\)"),
    (lambda d: d.update(initial=[0.5, 0.4]), r"initial: must sum to 1 within 1e-09 \(got 0\.9"),
    (lambda d: d.update(initial=[1.0, -0.0, 0.0]), r"initial: must have shape \(2,\) \(got shape \(3,\)\)"),
    (lambda d: d["transitions"][0].__setitem__(1, [1.0]), "transitions: must be a .*array"),
    (lambda d: d["transitions"][1][1].__setitem__(0, -1.0), r"transitions\[1, 1, 0\]: must be non-negative"),
    (lambda d: d["policies"].update(x=[[1.0, 0.0]]), r"policies.x: must have shape \(2, 2\) \(got shape \(1, 2\)\)"),
    (lambda d: d["policies"].update(x=[[1.0, 0.0], [0.3, 0.3]]), r"policies.x\[1\]: must sum to 1"),
    (lambda d: d.update(policies={}), "policies: must be a non-empty object"),
    (lambda d: d.update(policies=[1]), "policies: must be a non-empty object"),
])
def test_json_errors_name_the_field(edit, match):
    doc = _doc()
    edit(doc)
    with pytest.raises(FdivError, match=match):
        load_mdp_json(doc)


def test_json_file_errors(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"horizon": 1,')
    with pytest.raises(FdivError, match="malformed JSON in .*bad.json at line 1"):
        load_mdp_json(bad)
    with pytest.raises(FdivError, match="mdp: no such file"):
        load_mdp_json(tmp_path / "missing.json")
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(FdivError, match="top level .* must be an object"):
        load_mdp_json(tmp_path / "list.json")
    (tmp_path / "nan.json").write_text(json.dumps(_doc()).replace('"initial": [1.0, 0.0]', '"initial": [NaN, 1.0]'))
    with pytest.raises(FdivError, match=r"initial\[0\]: must be finite \(got NaN\)"):
        load_mdp_json(tmp_path / "nan.json")


def test_from_gymnasium_model_table():
    """A stand-in with gymnasium's toy-text model table (FrozenLake-like, 3 states)."""
    table = {
        0: {0: [(0.8, 1, 0.0, False), (0.2, 0, 0.0, False)], 1: [(1.0, 2, 1.0, True)]},
        1: {0: [(1.0, 0, 0.0, False)], 1: [(0.5, 1, 0.0, False), (0.5, 2, 1.0, True)]},
        2: {0: [(1.0, 2, 0.0, True)], 1: [(1.0, 2, 0.0, True)]},
    }
    env = SimpleNamespace(unwrapped=SimpleNamespace(P=table, initial_state_distrib=np.array([1.0, 0, 0])),
                          spec=SimpleNamespace(id="Toy-v0"))
    from tabular_fdiv.problems.toytext import toytext_mdp

    mdp, _, _ = toytext_mdp(env, horizon=4)
    assert mdp.name == "Toy-v0"
    assert mdp.P[0, 0].tolist() == [0.2, 0.8, 0.0]
    assert mdp.P[2, :, 2].tolist() == [1.0, 1.0]
    with pytest.raises(FdivError, match="model table"):
        toytext_mdp(SimpleNamespace(), horizon=2)
