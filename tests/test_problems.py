"""Any finite MDP into every command: the typed problem, JSON files, export round trips, module boundaries."""

import ast
import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tabular_fdiv import DIVERGENCES, FdivError, gridworld, load_problem, problem_to_json
from tabular_fdiv.analysis.evaluate import evaluate_class
from tabular_fdiv.occupancy import state_action_distribution, state_per_time
from tabular_fdiv_cli import app

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "two_paths.json"
runner = CliRunner()


def run_json(*args):
    res = runner.invoke(app, [*map(str, args), "--json"])
    assert res.exit_code == 0, res.stderr
    return json.loads(res.stdout)


def fails(*args):
    res = runner.invoke(app, list(map(str, args)))
    lines = res.stderr.strip().splitlines()
    return res.exit_code, lines


# ------------------------------------------------------------------ files
def _doc(**extra):
    doc = json.loads(EXAMPLE.read_text())
    doc.update(extra)
    return doc


def test_file_problem_deterministic_class_is_every_action_per_state_under_noise():
    p = load_problem(_doc(**{"class": {"kind": "deterministic", "noise": "uniform", "eps": 0.2}}))
    assert p.kind == "file"
    assert p.policy_class.size == 2 ** 3 and p.class_spec.eps == 0.2
    pis = p.policies.pi
    for k, choice in enumerate(itertools.product(range(2), repeat=3)):  # state 0 slowest
        want = np.full((3, 2), 0.1)
        want[np.arange(3), choice] += 0.8
        assert np.array_equal(pis[k], want)
    assert np.array_equal(p.expert, np.array(_doc()["policies"]["expert"]))


def test_file_class_brute_force_enumeration():
    """Every policy of a file's class evaluated against a brute-force loop over state-action pairs."""
    p = load_problem(_doc(**{"class": {"kind": "deterministic", "eps": 0.1}}))
    res = evaluate_class(p, divergences=None)
    rho_e = state_action_distribution(p.mdp, p.expert)
    for i, pi in enumerate(p.policies.pi):
        rho = np.zeros((3, 2))
        per_time = np.zeros(3)
        per_time[0] = 1.0
        for _ in range(p.mdp.horizon):  # brute force: the recursion written out state by state
            rho += per_time[:, None] * pi / p.mdp.horizon
            nxt = np.zeros(3)
            for s in range(3):
                for a in range(2):
                    nxt += per_time[s] * pi[s, a] * p.mdp.P[s, a]
            per_time = nxt
        assert np.allclose(rho, state_action_distribution(p.mdp, pi), atol=1e-15)
        for key, d in DIVERGENCES.items():
            assert res.values[key][i] == pytest.approx(float(d(rho_e, rho, axis=None)), rel=1e-10, abs=1e-12)


def test_file_listed_class_expert_key_and_modes():
    doc = _doc(expert="mixed", **{"class": {"kind": "listed"}},
               modes={"go_left": [[0, 0], [1, 0]], "go_right": [["start", "go_right"]]})
    p = load_problem(doc)
    assert p.policies.names == ("expert", "left")
    assert np.array_equal(p.expert, np.array(doc["policies"]["mixed"]))
    c, mode, share = p.classify(np.array(doc["policies"]["left"]))
    sa = state_action_distribution(p.mdp, np.array(doc["policies"]["left"]))
    assert mode == "go_left" and share == pytest.approx((sa[0, 0] + sa[1, 0]) / sa[:2].sum(), rel=1e-14)


@pytest.mark.parametrize("edit, match", [
    (dict(expert="nobody"), "expert: unknown policy 'nobody'"),
    (dict(expert=3), "expert: must name a policy"),
    ({"class": {"kind": "random"}}, "class.kind: unknown kind 'random'"),
    ({"class": {"kind": "deterministic", "eps": "0.1"}}, "class.eps: must be a number"),
    ({"class": {"kind": "deterministic", "eps": True}}, "class.eps: must be a number"),
    ({"class": {"kind": "deterministic", "size": 3}}, "class: unknown key 'size'"),
    ({"class": {"kind": "deterministic", "noise": "loud"}}, "noise: unknown model 'loud'"),
    (dict(modes={"m": [[5, 0]]}), "modes.m: must be a state index in"),
    (dict(modes={"m": [[0, 7]]}), "modes.m: action 7 lies outside"),
    (dict(modes={"m": []}), "modes.m: must be a non-empty list"),
    (dict(mode_scope=[[0, 0]]), "mode_scope: needs modes"),
    (dict(initial=["1", 0, 0]), r'initial: must be a number \(got "1"\)'),
    (dict(initial=[True, 0, 0]), r"initial: must be a number \(got true\)"),
    (dict(states=[1, 2, 3]), "states: must be a list of strings"),
    (dict(horizon=10 ** 30), r"horizon: must be an integer in \[1, 1000000\] \(got 1000000000000000000000000000000\)"),
    (dict(horizon=1e30), "horizon: must be an integer >= 1"),
    (dict(family={"kind": "neural"}), r'family.kind: must be one of softmax, cosine_softmax \(got "neural"\)'),
])
def test_file_problem_errors_name_the_field(edit, match):
    with pytest.raises(FdivError, match=match):
        load_problem(_doc(**edit))


def test_unreadable_files_are_one_line_errors(tmp_path):
    (tmp_path / "bin.json").write_bytes(b"\xff\xfe\x00{")
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    for name, match in (("bin.json", "not UTF-8"), ("deep.json", "nests deeper")):
        code, lines = fails("occupancy", "--mdp", tmp_path / name)
        assert code == 2 and len(lines) == 1 and match in lines[0]


# ----------------------------------------------------------- new CLI paths
@pytest.mark.parametrize("args, match", [
    (("enumerate", "--env", "bandit", "--eps2", "0.1"), "error: eps2: does not apply to bandit problems"),
    (("enumerate", "--env", "bandit", "--horizon", "3"), "error: horizon: does not apply to bandit problems"),
    (("landscape", "--env", "gridworld", "--mapping", "acb", "--points", "16"), "error: mapping: does not apply"),
    (("train", "--env", "bandit", "--algo", "dre", "--exact"), "error: exact: does not apply to dre"),
    (("enumerate", "--mdp", EXAMPLE, "--env", "bandit"), "error: env: give exactly one of"),
    (("enumerate",), "error: env: give exactly one of"),
    (("h3", "--env", "bandit", "--algos", ""), "error: algos: must be a comma-separated list"),
    (("h3", "--env", "bandit", "--algos", "rkl-vim,,kl-vim"), "error: algos: must be a comma-separated list"),
])
def test_new_paths_refuse_in_one_line(args, match):
    code, lines = fails(*args)
    assert code == 2 and len(lines) == 1 and lines[0].startswith(match), lines


def test_every_main_command_runs_on_a_json_file(tmp_path):
    doc = _doc(**{"class": {"kind": "deterministic", "eps": 0.1}}, modes={"left": [[1, 0], [1, 1]],
                                                                          "right": [[2, 0], [2, 1]]})
    doc["policies"]["expert"] = [[0.5, 0.5], [0.8, 0.2], [0.5, 0.5]]
    f = tmp_path / "m.json"
    f.write_text(json.dumps(doc))
    e = run_json("enumerate", "--mdp", f)
    assert e["n_policies"] == 8 and e["env"] == "file"
    assert run_json("sweep", "--mdp", f, "--steps", "3")["optimal"]["kl"]
    assert run_json("optimize", "--mdp", f, "--divergence", "rkl")["optima"]["rkl"]["certified"]
    est = run_json("estimate", "--mdp", f, "--samples", "60", "--repeats", "2")
    assert est["n_policies"] == 8
    land = run_json("landscape", "--mdp", f, "--points", "16", "--divergence", "kl")
    assert land["dim"] == 6 and all(m["kind"] in ("collapsed", "covering") for m in land["local_minima"]["kl"])
    t = run_json("train", "--mdp", f, "--algo", "rkl-vim", "--iterations", "3", "--exact")
    assert isinstance(t["collapsed"], bool)
    h = run_json("h3", "--mdp", f, "--seeds", "2", "--iterations", "3")
    assert h["results"]["rkl-vim"]["runs"] == 2
    occ = run_json("occupancy", "--mdp", f, "--policy", "go_left.go_right.go_left")
    p = load_problem(f)
    pi = p.policies.pi[p.policies.names.index("go_left.go_right.go_left")]
    assert np.allclose(occ["state_per_time"], state_per_time(p.mdp, pi), atol=1e-15)


# ------------------------------------------------------------- round trip
def _strip(doc):
    """A report without its problem descriptors and its wall-clock times."""
    if isinstance(doc, dict):
        return {k: _strip(v) for k, v in doc.items() if k not in ("env", "problem", "seconds")}
    return doc


ROUND_TRIPS = [
    (("--env", "bandit", "--eps", "0.2"),
     [("enumerate",), ("landscape", "--points", "24"),
      ("train", "--algo", "js-vim", "--iterations", "4", "--exact"), ("h3", "--seeds", "2", "--iterations", "4"),
      ("estimate", "--samples", "50", "--repeats", "2"), ("occupancy", "--policy", "M"),
      ("divergence", "--learner", "A"), ("optimize", "--divergence", "rkl")]),
    (("--env", "gridworld", "--horizon", "4"),
     [("enumerate", "--divergence", "rkl,kl,js"), ("optimize", "--divergence", "rkl"),
      ("optimize", "--divergence", "kl", "--class", "stochastic", "--level", "trajectory"),
      ("optimize", "--divergence", "rkl", "--level", "trajectory"), ("landscape", "--points", "16"),
      ("train", "--algo", "dagger", "--iterations", "2", "--samples", "40"),
      ("estimate", "--samples", "40", "--repeats", "2", "--max-policies", "5"),
      ("divergence", "--learner", "uniform"), ("occupancy",)]),
]


@pytest.mark.parametrize("source, commands", ROUND_TRIPS)
def test_export_round_trips_every_command(tmp_path, source, commands):
    """Every command on the exported file prints what it prints on the original (descriptors aside).

    ``sweep`` is the exception by design: it rebuilds the problem at each eps, and a
    file's expert is an executed distribution, frozen at the exported eps."""
    out = tmp_path / "problem.json"
    res = runner.invoke(app, ["export", *source, "--out", str(out)])
    assert res.exit_code == 0, res.stderr
    again = tmp_path / "again.json"
    assert runner.invoke(app, ["export", "--mdp", str(out), "--out", str(again)]).exit_code == 0
    assert json.loads(out.read_text()) == json.loads(again.read_text())
    for cmd in commands:
        a = run_json(*cmd, *source)
        b = run_json(*cmd, "--mdp", out)
        assert _strip(a) == _strip(b), cmd


def test_export_refuses_an_existing_file(tmp_path):
    out = tmp_path / "x.json"
    out.write_text("keep")
    code, lines = fails("export", "--env", "bandit", "--out", out)
    assert code == 2 and len(lines) == 1 and "exists" in lines[0] and out.read_text() == "keep"


def test_problem_to_json_reads_back_to_the_same_problem():
    g = gridworld(horizon=3, obstacles=[(1, 0)])
    p = load_problem(problem_to_json(g))
    assert p.mdp == g.mdp and np.array_equal(p.expert, g.expert)
    assert p.policy_class.size == g.policy_class.size and p.policies.names == g.policies.names
    assert np.array_equal(p.policies.pi, g.policies.pi)
    assert p.modes.names == g.modes.names and np.array_equal(p.modes.scope, g.modes.scope)
    f, h = p.family(), g.family()
    th = np.linspace(-2, 2, f.dim)
    assert np.array_equal(f.policy(th), h.policy(th))


# ---------------------------------------------------------------- structure
# (the layering rules for every module live in tests/test_layers.py)
def _imports(path):
    """Every import in a file, function-level ones too: (module, level, names)."""
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            yield node.module or "", node.level, [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, 0, []


def test_no_module_imports_a_private_name_of_another():
    for path in (ROOT / "tabular_fdiv").rglob("*.py"):
        for module, level, names in _imports(path):
            if level or module.startswith("tabular_fdiv"):
                private = [n for n in names if n.startswith("_") and not (n.startswith("__") and n.endswith("__"))]
                assert not private, (path.name, module, private)


def test_no_module_re_derives_the_average_state_distribution():
    for path in (ROOT / "tabular_fdiv").rglob("*.py"):
        if path.name == "occupancy.py":
            continue
        text = path.read_text()
        assert "[:, :-1].mean(axis=1)" not in text and "[0, :-1].mean(axis=0)" not in text, path.name


def test_start_up_imports_only_what_the_command_uses():
    import subprocess
    import sys

    code = ("import sys; from tabular_fdiv_cli.app import app; "
            "print(sorted(m for m in ('cvxpy', 'matplotlib', 'gymnasium', 'torch') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# ---------------------------------------------------------------- gymnasium
def test_gymnasium_problems_through_the_command_line(tmp_path):
    pytest.importorskip("gymnasium")
    fl = ("--env", "FrozenLake-v1", "--horizon", "6", "--env-arg", "is_slippery=false")
    opt = run_json("optimize", *fl, "--divergence", "rkl", "--level", "trajectory")
    assert opt["optima"]["rkl"]["certified"] and opt["optima"]["rkl"]["actions"]["0,0"] in ("down", "right")
    d = run_json("divergence", *fl, "--learner", "uniform")
    assert d["trajectory"]["rkl"] > 0 and d["state_action"]["kl"] > 0
    t = run_json("train", *fl, "--algo", "rkl-vim", "--iterations", "3", "--exact")
    assert t["collapsed"] is None and len(t["iterations"]) == 4
    est = run_json("estimate", *fl, "--samples", "60", "--repeats", "2", "--max-policies", "4")
    assert est["n_policies"] == 4
    out = tmp_path / "fl.json"
    assert runner.invoke(app, ["export", *fl, "--out", str(out)]).exit_code == 0
    assert _strip(run_json("optimize", "--mdp", out, "--divergence", "rkl", "--level", "trajectory")) == _strip(opt)
    assert _strip(run_json("divergence", "--mdp", out, "--learner", "uniform")) == _strip(d)


@pytest.mark.parametrize("source", [
    ("--env", "FrozenLake-v1", "--horizon", "5"),
    ("--env", "FrozenLake8x8-v1", "--horizon", "5"),
    ("--env", "CliffWalking-v1", "--horizon", "5"),
    ("--env", "Taxi-v4", "--horizon", "4"),
])
def test_every_toytext_id_exports_and_runs_the_exact_commands(tmp_path, source):
    """export, occupancy, divergence and optimize on each id, and the same answers from the exported file."""
    pytest.importorskip("gymnasium")
    out = tmp_path / "p.json"
    assert runner.invoke(app, ["export", *source, "--out", str(out)]).exit_code == 0
    for cmd in (("occupancy",), ("divergence", "--learner", "uniform", "--divergence", "kl,rkl,hellinger,tv"),
                ("optimize", "--divergence", "rkl", "--level", "trajectory"),
                ("optimize", "--divergence", "kl", "--level", "trajectory")):
        a = run_json(*cmd, *source)
        assert _strip(a) == _strip(run_json(*cmd, "--mdp", out)), cmd
        if cmd[0] == "optimize":
            assert all(o["certified"] for o in a["optima"].values())
        if cmd[0] == "occupancy":
            assert np.allclose(np.sum(a["state_per_time"], axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("args, match", [
    (("occupancy", "--env", "Nope-v0", "--horizon", "3"), "error: env: unknown environment 'Nope-v0'"),
    (("occupancy", "--env", "CartPole-v1", "--horizon", "3"), "error: env: CartPole-v1 is not a tabular"),
    (("occupancy", "--env", "FrozenLake-v1", "--horizon", "3", "--env-arg", "map_name=9x9"), "error: env-arg:"),
    (("occupancy", "--env", "FrozenLake-v1", "--horizon", "3", "--env-arg", "oops"), "error: env-arg:"),
    (("occupancy", "--env", "FrozenLake-v1"), "error: horizon: required for gymnasium"),
    (("enumerate", "--env", "FrozenLake8x8-v1", "--horizon", "3"), "error: policy class:"),
])
def test_gymnasium_errors_in_one_line(args, match):
    pytest.importorskip("gymnasium")
    code, lines = fails(*args)
    assert code == 2 and len(lines) == 1 and lines[0].startswith(match), lines


def test_every_subpackage_is_installed():
    """pyproject's package list names every package under tabular_fdiv/ (a missing one installs silently broken)."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "tabular_fdiv").rglob("__init__.py")}
    assert found <= listed, found - listed
