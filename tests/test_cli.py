"""The fdiv command line: output shapes, JSON, and one-line errors with exit status 2."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tabular_fdiv_cli import app

EXAMPLE = str(Path(__file__).resolve().parents[1] / "examples" / "two_paths.json")
runner = CliRunner()


def run(*args):
    return runner.invoke(app, list(args))


def run_json(*args):
    res = run(*args, "--json")
    assert res.exit_code == 0, res.stderr
    return json.loads(res.stdout)


def test_enumerate_bandit_table_and_json():
    res = run("enumerate", "--env", "bandit", "--eps", "0.28")
    assert res.exit_code == 0
    assert "rkl" in res.stdout and "M" in res.stdout
    doc = run_json("enumerate", "--env", "bandit", "--eps", "0.28")
    assert doc["env"] == "bandit" and doc["eps"] == 0.28 and doc["noise"] == "uniform"
    assert doc["n_policies"] == 3 and [p["name"] for p in doc["policies"]] == ["A", "B", "M"]
    assert doc["optimal"]["rkl"]["policy"] == "A" and doc["optimal"]["kl"]["policy"] == "M"
    assert doc["optimal"]["js"]["policy"] == "M"
    assert set(doc["policies"][0]["divergences"]) == {"kl", "rkl", "js", "tv", "hellinger", "pearson",
                                                     "neyman", "jeffreys", "gan", "js_weighted", "alpha"}


def test_infinite_values_are_the_string_inf():
    doc = run_json("enumerate", "--env", "bandit", "--eps", "0", "--divergence", "kl,rkl")
    assert doc["policies"][0]["divergences"]["kl"] == "inf"


def test_enumerate_gridworld_json():
    doc = run_json("enumerate", "--env", "gridworld", "--divergence", "rkl,kl", "--top", "2")
    assert doc["n_policies"] == 65536 and doc["level"] == "state_action"
    opt = doc["optimal"]["rkl"]
    assert opt["start_action"] in ("left", "right")
    assert len(opt["actions"]) == 8 and opt["actions"]["2,1"] == opt["start_action"]
    assert 2 <= len(doc["policies"]) <= 4


def test_enumerate_trajectory_level():
    doc = run_json("enumerate", "--env", "bandit", "--level", "trajectory")
    sa = run_json("enumerate", "--env", "bandit")
    assert doc["optimal"]["kl"]["value"] == pytest.approx(sa["optimal"]["kl"]["value"], rel=1e-12)


def test_sweep_json():
    doc = run_json("sweep", "--env", "bandit", "--eps-from", "0.01", "--eps-to", "0.49", "--steps", "49")
    assert len(doc["eps"]) == 49 and doc["eps"][0] == 0.01 and doc["eps"][-1] == 0.49
    assert len(doc["optimal"]["rkl"]) == 49
    assert set(doc["values"]["kl"]) == {"A", "B", "M"} and len(doc["values"]["kl"]["M"]) == 49
    res = run("sweep", "--env", "bandit", "--steps", "3")
    assert res.exit_code == 0 and "eps0" in res.stdout


def test_occupancy_and_divergence_on_a_file():
    doc = run_json("occupancy", "--mdp", EXAMPLE, "--policy", "mixed")
    assert len(doc["state_per_time"]) == 4 and len(doc["state"]) == 3
    assert sum(map(sum, doc["state_action"])) == pytest.approx(1.0, abs=1e-12)
    div = run_json("divergence", "--mdp", EXAMPLE, "--expert-policy", "expert", "--learner", "left")
    assert set(div) >= {"trajectory", "state_action", "state"}
    assert div["trajectory"]["kl"] == "inf"
    assert div["trajectory"]["tv"] >= div["state_action"]["tv"] - 1e-12  # Theorem 1
    capped = run_json("divergence", "--mdp", EXAMPLE, "--expert-policy", "expert", "--learner", "mixed",
                      "--trajectory-limit", "2", "--mc-samples", "40000", "--seed", "3")
    full = run_json("divergence", "--mdp", EXAMPLE, "--expert-policy", "expert", "--learner", "mixed")
    assert full["trajectory_estimates"] == {}
    for k in ("kl", "hellinger", "pearson", "alpha"):  # exact recursions, whatever the limit
        assert capped["trajectory"][k] == pytest.approx(full["trajectory"][k], rel=1e-12)
    est = capped["trajectory_estimates"]
    assert set(est) == {"js", "tv", "gan", "js_weighted"}
    for k, e in est.items():
        assert e["exact"] is False and e["mc_samples"] == 40000
        lo, hi = e["ci95"]
        assert lo <= capped["trajectory"][k] <= hi
        assert lo - 3 * (hi - lo) <= full["trajectory"][k] <= hi + 3 * (hi - lo)
    for cmd in (("occupancy", "--mdp", EXAMPLE, "--policy", "left"),
                ("divergence", "--mdp", EXAMPLE, "--expert-policy", "expert", "--learner", "mixed")):
        assert run(*cmd).exit_code == 0


BAD = [
    (("enumerate", "--env", "maze"), "env: unknown environment 'maze'"),
    (("enumerate", "--env", "bandit", "--eps", "0.7"), "eps: must be a number in [0, 0.5] (got 0.7)"),
    (("enumerate", "--env", "bandit", "--eps", "nan"), "eps: must be a number in [0, 0.5], not nan (got NaN)"),
    (("enumerate", "--env", "gridworld", "--eps", "-0.1"), "eps: must be a number in [0, 1] (got -0.1)"),
    (("enumerate", "--env", "gridworld", "--eps2", "2"), "eps2: must be a number in [0, 1] (got 2.0)"),
    (("enumerate", "--env", "gridworld", "--horizon", "0"), "horizon: must be an integer in [1, 1000000] (got 0)"),
    (("enumerate", "--env", "bandit", "--eps", "abc"),
     "--eps: Input should be a valid number, unable to parse string as a number (got 'abc')"),
    (("enumerate", "--env", "bandit", "--divergence", "kl,foo"), "divergence: unknown name 'foo'"),
    (("enumerate", "--env", "bandit", "--level", "path"), "level: unknown level 'path'"),
    (("enumerate", "--env", "bandit", "--top", "0"), "top: must be an integer >= 1"),
    (("enumerate", "--env", "bandit", "--eps", "0.1", "--eps", "0.2"), "--eps: given more than once"),
    (("--max-memory", "1GiB", "estimate", "--env", "bandit", "--seed=1", "--seed", "2"),
     "--seed: given more than once"),
    (("train", "--env", "bandit", "--algo", "bc", "--exact", "--exact"), "--exact: given more than once"),
    (("enumerate", "--env", "bandit", "--noise", "gauss"),
     "--noise: 'gauss' is not one of 'uniform', 'uniform_other', 'none'"),
    (("enumerate", "--env", "gridworld", "--level", "trajectory"), "trajectory limit:"),
    (("enumerate",), "env: give exactly one of --env NAME and --mdp FILE"),
    (("enumerate", "--env", "gridworld", "--start", "2"), "start: must be a (row, col) pair (got '2')"),
    (("enumerate", "--env", "gridworld", "--terminal", "5,1"), "terminal: cell '5,1' lies outside"),
    (("enumerate", "--env", "bandit", "--start", "2,1"), "start: does not apply to bandit problems"),
    (("sweep", "--env", "gridworld", "--steps", "0"), "steps: must be an integer >= 1"),
    (("sweep", "--env", "bandit", "--eps-to", "0.6"), "eps_to: must be a number in [0, 0.5] (got 0.6)"),
    (("sweep", "--env", "bandit", "--steps", "0"), "steps: must be an integer >= 1"),
    (("occupancy", "--mdp", EXAMPLE, "--policy", "nobody"), "policy: unknown policy 'nobody'"),
    (("divergence", "--mdp", EXAMPLE, "--expert-policy", "expert", "--learner", "x"), "learner: unknown policy 'x'"),
    (("occupancy", "--mdp", "/nonexistent/m.json", "--policy", "a"), 'mdp: no such file (got "/nonexistent/m.json")'),
]


@pytest.mark.parametrize("args, message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_is_one_line_exit_2(args, message):
    res = run(*args)
    assert res.exit_code == 2
    assert res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert message in lines[0]


def _write(tmp_path, doc):
    path = tmp_path / "m.json"
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return str(path)


GOOD = {"horizon": 1, "initial": [1.0], "transitions": [[[1.0], [1.0]]], "policies": {"a": [[0.5, 0.5]]}}
BAD_FILES = [
    ('{"horizon": 1', "malformed JSON"),
    ({**GOOD, "horizon": -1}, "horizon: must be an integer in [1, 1000000] (got -1)"),
    ({k: v for k, v in GOOD.items() if k != "initial"}, "missing key 'initial'"),
    ({**GOOD, "transitions": [[[1.0], [0.5]]]}, "transitions[0, 1]: must sum to 1"),
    ({**GOOD, "transitions": [[[1.0], [1.0, 0.0]]]}, "transitions: must be a (non-ragged) array"),
    ({**GOOD, "initial": [-1.0]}, "initial[0]: must be non-negative"),
    ({**GOOD, "policies": {"a": [[0.5, 0.6]]}}, "policies.a[0]: must sum to 1"),
    ({**GOOD, "policies": {"a": [[1.0]]}}, "policies.a: must have shape (1, 2) (got shape (1, 1))"),
]


@pytest.mark.parametrize("doc, message", BAD_FILES, ids=[m for _, m in BAD_FILES])
def test_bad_files_are_one_line_exit_2(tmp_path, doc, message):
    res = run("occupancy", "--mdp", _write(tmp_path, doc), "--policy", "a")
    assert res.exit_code == 2 and res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], res.stderr


def test_help_and_no_arguments():
    assert run("--help").exit_code == 0
    res = run()
    assert res.exit_code == 0 and "enumerate" in res.stdout


def test_check_json_and_files(tmp_path):
    out = tmp_path / "cex"
    doc = run_json("check", "--claim", "triangle-upper-bound", "--claim", "log-sum", "--cases", "8",
                   "--seed", "2", "--out", str(out))
    ids = {c["id"] for c in doc["claims"]}
    assert ids == {"triangle-upper-bound", "log-sum"}
    hell = next(c for c in doc["claims"] if c["id"] == "triangle-upper-bound" and c["divergence"] == "hellinger")
    if not hell["holds"]:
        assert Path(hell["counterexample"]).exists()
        assert run("divergence", "--mdp", hell["counterexample"], "--expert-policy", "expert",
                   "--learner", "learner").exit_code == 0
    res = run("check", "--claim", "state-tally", "--cases", "3", "--out", str(out))
    assert res.exit_code == 0 and "state-tally" in res.stdout
    md = run("check", "--claim", "state-tally", "--cases", "3", "--markdown", "--out", str(out))
    assert md.stdout.startswith("| claim |")


@pytest.mark.parametrize("args, message", [
    (("check", "--claim", "nope"), "claim: must be one of log-sum, "),
    (("check", "--cases", "0"), "cases: must be an integer in [1, 100000] (got 0)"),
])
def test_check_bad_input(tmp_path, args, message):
    res = run(*args, "--out", str(tmp_path / "never"))
    assert res.exit_code == 2 and message in res.stderr.strip().splitlines()[-1]
    assert not (tmp_path / "never").exists()  # nothing half-written


def test_optimize_json():
    doc = run_json("optimize", "--env", "gridworld", "--divergence", "rkl", "--level", "trajectory")
    o = doc["optima"]["rkl"]
    assert o["certified"] and o["class"] == "deterministic" and o["time_indexed"] is False
    assert o["policy_name"] == "RTL/UUU/URU" and o["actions"]["2,1"] == "right" and o["start_action"] == "right"
    enum = run_json("enumerate", "--env", "gridworld", "--level", "trajectory", "--divergence", "rkl", "--top", "1")
    assert o["value"] == pytest.approx(enum["optimal"]["rkl"]["value"], rel=1e-12)
    ti = run_json("optimize", "--env", "gridworld", "--divergence", "rkl", "--time-indexed", "--rows", "4",
                  "--cols", "5", "--horizon", "12", "--obstacle", "1,2", "--level", "trajectory")
    assert len(ti["optima"]["rkl"]["per_time"]) == 12 and ti["problem"]["settings"]["obstacles"] == [[1, 2]]
    assert np.shape(ti["optima"]["rkl"]["policy"]) == (12, 20, 4)
    st = run_json("optimize", "--env", "gridworld", "--divergence", "kl", "--class", "stochastic", "--level",
                  "trajectory")
    assert len(st["optima"]["kl"]["policy"]) == 9 and st["optima"]["kl"]["value"] == pytest.approx(0.0, abs=1e-12)
    assert run("optimize", "--env", "bandit", "--divergence", "rkl").exit_code == 0


def test_optimize_state_action_every_divergence_agrees_with_enumeration():
    """The default level: the certified state-action optimum is enumeration's, for every registry row."""
    doc = run_json("optimize", "--env", "gridworld", "--horizon", "3", "--divergence", ",".join(DIVS))
    enum = run_json("enumerate", "--env", "gridworld", "--horizon", "3", "--top", "1")
    for k in DIVS:
        o, e = doc["optima"][k], enum["optimal"][k]
        assert o["certified"] and o["level"] == "state_action"
        assert o["value"] == pytest.approx(e["value"], rel=1e-9, abs=1e-12)
        assert o["policy_name"] == e["policy"] or o["policy_name"] in e["ties"]
    ti = run_json("optimize", "--env", "bandit", "--divergence", "rkl,kl", "--class", "stochastic", "--time-indexed")
    det = run_json("enumerate", "--env", "bandit", "--divergence", "rkl,kl")
    for k in ("rkl", "kl"):  # mixtures of A, B and M do at least as well as the best of them
        assert ti["optima"][k]["value"] <= det["optimal"][k]["value"] + 1e-9
        assert abs(ti["optima"][k]["duality_gap"]) < 1e-7


@pytest.mark.parametrize("args, message", [
    (("optimize", "--env", "gridworld", "--divergence", "tv", "--level", "trajectory"),
     "the trajectory level has exact optima for kl and rkl"),
    (("optimize", "--env", "gridworld", "--divergence", "tv", "--class", "stochastic"), "class: stationary stochastic"),
    (("optimize", "--env", "gridworld", "--divergence", "tv", "--time-indexed"), "time-indexed: the state-action"),
    (("optimize", "--env", "gridworld", "--divergence", "tv", "--time-limit", "0"), "time_limit: must be"),
    (("optimize", "--env", "gridworld", "--divergence", "kl", "--class", "x"), "class: unknown class 'x'"),
    (("optimize", "--env", "gridworld", "--divergence", "kl", "--rows", "1"),
     "rows: must be an integer in [2, 4096] (got 1)"),
    (("optimize", "--env", "gridworld", "--divergence", "kl", "--obstacle", "2,1"), "obstacles: must not cover"),
])
def test_optimize_bad_input(args, message):
    res = run(*args)
    assert res.exit_code == 2 and res.stdout == ""
    assert message in res.stderr.strip()


def test_estimate_json():
    doc = run_json("estimate", "--env", "bandit", "--divergence", "kl,rkl,js", "--samples", "200", "--repeats", "10",
                   "--estimator", "tabular", "--seed", "3")
    assert doc["env"] == "bandit" and doc["samples"] == 200 and doc["repeats"] == 10 and doc["estimator"] == "tabular"
    assert len(doc["results"]) == 9
    r = doc["results"][0]
    assert set(r) >= {"policy", "divergence", "true", "estimate_mean", "estimate_std"}
    assert set(doc["preferred"]) == {"kl", "rkl", "js"}
    again = run_json("estimate", "--env", "bandit", "--divergence", "kl,rkl,js", "--samples", "200", "--repeats", "10",
                     "--estimator", "tabular", "--seed", "3")
    assert again == doc
    g = run_json("estimate", "--env", "gridworld", "--samples", "100", "--repeats", "2", "--max-policies", "5",
                 "--estimator", "bounded")
    assert g["n_policies"] == 5 and g["class_size"] == 65536
    assert run("estimate", "--env", "bandit", "--samples", "50", "--repeats", "3").exit_code == 0


@pytest.mark.parametrize("args, message", [
    (("estimate", "--env", "bandit", "--estimator", "mle"), "estimator: unknown estimator 'mle'"),
    (("estimate", "--env", "bandit", "--samples", "0"), "samples: must be an integer >= 1"),
    (("estimate", "--env", "bandit", "--mode", "x"), "mode: must be one of rollouts, iid (got \"x\")"),
])
def test_estimate_bad_input(args, message):
    res = run(*args)
    assert res.exit_code == 2 and message in res.stderr


def test_landscape_train_h3_json():
    doc = run_json("landscape", "--env", "bandit", "--divergence", "rkl,kl", "--points", "90")
    assert len(doc["theta"]) == 90 and set(doc["values"]) == {"rkl", "kl"}
    m = doc["local_minima"]["rkl"][0]
    assert set(m) >= {"theta", "value", "kind"} and m["kind"] in ("collapsed", "covering")
    g = run_json("landscape", "--env", "gridworld", "--divergence", "rkl", "--points", "36")
    assert len(g["reference"]) == 8
    t = run_json("train", "--env", "bandit", "--algo", "rkl-vim", "--iterations", "5", "--seed", "1")
    assert t["algo"] == "rkl-vim" and t["env"] == "bandit" and t["seed"] == 1 and len(t["iterations"]) == 6
    assert set(t["iterations"][0]["divergences"]) == {"rkl", "js", "kl"}
    assert isinstance(t["collapsed"], bool) and len(t["final_policy"]) == 1
    assert (t["mode"] is None) == (not t["collapsed"])
    d = run_json("train", "--env", "gridworld", "--algo", "dre", "--iterations", "3")
    assert set(d["extras"]) >= {"gamma", "epsilon_class", "bound", "best_rkl"}
    h = run_json("h3", "--env", "bandit", "--seeds", "3", "--iterations", "10")
    assert set(h["results"]) == {"rkl-vim", "js-vim", "kl-vim"} and h["results"]["kl-vim"]["runs"] == 3
    for cmd in (("landscape", "--env", "bandit", "--points", "40"),
                ("train", "--env", "gridworld", "--algo", "bc", "--iterations", "3"),
                ("h3", "--env", "bandit", "--seeds", "2", "--iterations", "5", "--sampled")):
        assert run(*cmd).exit_code == 0


@pytest.mark.parametrize("args, message", [
    (("train", "--env", "bandit", "--algo", "gail"), "algo: unknown algorithm 'gail'"),
    (("train", "--env", "bandit", "--algo", "bc", "--iterations", "0"), "iterations: must be >= 1"),
    (("landscape", "--env", "bandit", "--points", "3"), "points: must be >= 8"),
    (("landscape", "--env", "bandit", "--mapping", "xyz"), "mapping: must be a permutation"),
    (("h3", "--env", "bandit", "--algos", "foo"), "algos: unknown algorithm 'foo'"),
])
def test_learning_bad_input(args, message):
    res = run(*args)
    assert res.exit_code == 2 and message in res.stderr


@pytest.mark.parametrize("estimator", ["tabular", "linear", "bounded", "fgan"])
def test_estimate_every_divergence_and_estimator_is_finite_or_inf(estimator):
    """`fdiv estimate --json` with every registry divergence: valid JSON (the writer refuses nan)."""
    doc = run_json("estimate", "--env", "bandit", "--estimator", estimator, "--divergence", ",".join(DIVS),
                   "--samples", "60", "--repeats", "2")
    assert {r["divergence"] for r in doc["results"]} == set(DIVS)
    for r in doc["results"]:
        for k in ("true", "estimate_mean", "estimate_std"):
            assert r[k] == "inf" or isinstance(r[k], float)


DIVS = ["kl", "rkl", "js", "tv", "hellinger", "pearson", "neyman", "jeffreys", "gan", "js_weighted", "alpha"]


@pytest.mark.parametrize("args, label", [
    (("enumerate", "--env", "gridworld", "--divergence", "kl"), "policies"),
    (("h3", "--env", "bandit", "--seeds", "3", "--iterations", "20"), "runs"),
    (("estimate", "--env", "bandit", "--samples", "50", "--repeats", "2"), "estimation"),
    (("train", "--env", "bandit", "--algo", "bc", "--iterations", "7"), "iterations"),
    (("sweep", "--env", "bandit", "--steps", "4"), "control noise"),
])
def test_progress_reaches_the_whole_work_and_stays_off_stdout(args, label):
    res = run(*args, "--json")
    assert res.exit_code == 0
    json.loads(res.stdout)  # stdout is the one document
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith(f"{label}: ")
    done, total = re.search(r"done, (\d+) of (\d+)", last).groups()
    assert done == total and int(total) > 0
