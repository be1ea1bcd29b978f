"""List options without repeats, label lists that name something, JSON objects without repeated keys.

Found by an independent battery after the boundary issue (23): ``--divergence kl,kl`` was run twice,
``"states": []`` in an MDP file fell back to the default labels, and a key given twice in any JSON object
kept its last value silently.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tabular_fdiv import inputs
from tabular_fdiv.errors import FdivError
from tabular_fdiv_cli import app

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]
VALID = json.loads((ROOT / "examples" / "two_paths.json").read_text())


def refused(args: list[str]) -> str:
    res = runner.invoke(app, args)
    assert res.exit_code == 2, (args, res.output)
    err = res.stderr
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in res.output, err
    return err


# ------------------------------------------------------------------ list options
@pytest.mark.parametrize("args", [
    ["enumerate", "--env", "bandit", "--divergence", "kl,kl"],
    ["enumerate", "--env", "bandit", "--divergence", "kl,KL"],
    ["optimize", "--env", "bandit", "--divergence", "rkl,rkl"],
    ["estimate", "--env", "bandit", "--samples", "10", "--repeats", "1", "--divergence", "js,kl,js"],
    ["landscape", "--env", "bandit", "--points", "8", "--divergence", "alpha=2,alpha=2.0"],
    ["sweep", "--env", "bandit", "--steps", "2", "--divergence", "tv, tv"],
    ["sweep", "--env", "bandit", "--exact", "--divergence", "tv,tv"],
    ["divergence", "--env", "bandit", "--learner", "uniform", "--divergence", "js,js"],
])
def test_a_divergence_named_twice_is_refused(args: list[str]) -> None:
    err = refused(args)
    assert err.startswith("error: divergence: lists ") and "more than once" in err, err
    assert f"(got {json.dumps(args[-1])})" in err, err


def test_an_algorithm_named_twice_is_refused() -> None:
    err = refused(["h3", "--env", "bandit", "--seeds", "1", "--iterations", "2", "--algos", "rkl-vim,kl-vim,RKL-VIM"])
    assert err.startswith("error: algos: lists ") and "more than once" in err, err


def test_an_unknown_algorithm_names_the_option_typed() -> None:
    err = refused(["h3", "--env", "bandit", "--algos", "nosuch"])
    assert err.startswith("error: algos: unknown algorithm 'nosuch'"), err


def test_a_repeatable_problem_option_given_the_same_value_twice_is_refused() -> None:
    err = refused(["enumerate", "--env", "gridworld", "--obstacle", "1,1", "--obstacle", "1,1"])
    assert err.startswith("error: obstacles: lists \"1,1\" more than once"), err


def test_a_claim_given_twice_is_refused() -> None:
    err = refused(["check", "--claim", "log-sum", "--claim", "log-sum"])
    assert err.startswith('error: claim: lists "log-sum" more than once'), err


def test_distinct_lists_still_run() -> None:
    res = runner.invoke(app, ["enumerate", "--env", "bandit", "--divergence", "kl,rkl,alpha=2,alpha=3", "--json"])
    assert res.exit_code == 0, res.output
    assert list(json.loads(res.stdout)["optimal"]) == ["kl", "rkl", "alpha=2", "alpha=3"]


def test_items_and_distinct() -> None:
    assert inputs.items("x", " a, b ,c") == ["a", "b", "c"]
    for bad in ("", "a,,b", "a,", "a,A", ["a", "a"], 3):
        with pytest.raises(FdivError, match=r"^x: .*\(got "):
            inputs.items("x", bad)
    assert inputs.distinct("x", [1, 2]) == [1, 2]
    with pytest.raises(FdivError, match=r"^x: lists 1 more than once; give each once \(got \[1, 2, 1\]\)$"):
        inputs.distinct("x", [1, 2, 1])


# ------------------------------------------------------------------ label lists in MDP files
@pytest.mark.parametrize("key", ["states", "actions"])
def test_an_empty_label_list_is_refused(tmp_path: Path, key: str) -> None:
    f = tmp_path / "m.json"
    f.write_text(json.dumps(VALID | {key: []}))
    err = refused(["occupancy", "--mdp", str(f)])
    assert err.startswith(f"error: {key}: must list one label per entry") and err.rstrip().endswith("(got [])"), err


def test_one_state_and_one_action_files_still_work(tmp_path: Path) -> None:
    """A 1-state, 1-action MDP with labels: the only policy, its occupancy 1 everywhere (brute force: the only
    trajectory), every divergence of a policy with itself f(1) = 0."""
    f = tmp_path / "one.json"
    f.write_text(json.dumps({"horizon": 3, "initial": [1.0], "transitions": [[[1.0]]], "states": ["s"],
                             "actions": ["a"], "policies": {"expert": [[1.0]]}}))
    res = runner.invoke(app, ["occupancy", "--mdp", str(f), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["states"] == ["s"] and out["actions"] == ["a"]
    assert np.array_equal(out["state_per_time"], [[1.0]] * 4) and out["state_action"] == [[1.0]]
    res = runner.invoke(app, ["divergence", "--mdp", str(f), "--learner", "expert", "--divergence", "kl,tv",
                              "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["state_action"] == {"kl": 0.0, "tv": 0.0}


# ------------------------------------------------------------------ JSON objects without a repeated key
def _with_repeat(doc: dict, where: str) -> str:
    """``doc`` as JSON text with one object's first key given a second time (a different value first)."""
    text = json.dumps(doc)
    if where == "top":
        return '{"horizon": 1, ' + text[1:]
    if where == "policies":
        return text.replace('"policies": {', '"policies": {"expert": [[1, 0]], ', 1)
    raise AssertionError(where)


@pytest.mark.parametrize("where", ["top", "policies"])
def test_a_key_given_twice_in_an_mdp_file_is_refused(tmp_path: Path, where: str) -> None:
    f = tmp_path / "m.json"
    f.write_text(_with_repeat(VALID, where))
    err = refused(["occupancy", "--mdp", str(f)])
    key = "horizon" if where == "top" else "expert"
    assert err.startswith(f"error: mdp: {f}: gives the key \"{key}\" twice in one object"), err
    assert err.rstrip().endswith(f'(got "{key}")'), err


def test_a_key_given_twice_in_a_sparse_transitions_object_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "m.json"
    f.write_text(json.dumps(VALID | {"transitions": {"shape": [1, 1, 1], "entries": [[0, 0, 0, 1.0]]}})
                 .replace('"shape": [1, 1, 1]', '"shape": [9, 9, 9], "shape": [1, 1, 1]'))
    err = refused(["occupancy", "--mdp", str(f)])
    assert 'gives the key "shape" twice' in err, err


def test_json_text() -> None:
    assert inputs.json_text('{"a": {"b": 1}, "c": [{"b": 2}, {"b": 3}]}', "f") == {"a": {"b": 1},
                                                                                  "c": [{"b": 2}, {"b": 3}]}
    with pytest.raises(inputs.DuplicateKeyError, match=r'^f: gives the key "b" twice in one object'):
        inputs.json_text('{"a": [{"b": 1, "b": 2}]}', "f")
    with pytest.raises(json.JSONDecodeError):  # other errors stay json's own, for the caller's message
        inputs.json_text('{"a": ', "f")


def test_a_run_config_with_a_key_given_twice_is_refused(tmp_path: Path) -> None:
    """The MuJoCo run logs read their JSON through the same loader (a run's config.json)."""
    from tabular_fdiv.mujoco.runlogs import load_config

    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text('{"env": "Hopper-v5", "divergence": "rkl", "seed": 0, "seed": 1}')
    with pytest.raises(FdivError, match=r'config.json: gives the key "seed" twice in one object'):
        load_config(run)


def test_every_json_read_of_a_user_file_goes_through_the_loader() -> None:
    """No module of the package or the CLI calls json.load / json.loads itself (the README checker reads a
    command's own output, not a user's file)."""
    import re

    offenders = []
    for path in sorted((ROOT / "tabular_fdiv").rglob("*.py")) + sorted((ROOT / "cli").rglob("*.py")):
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if re.search(r"\bjson\.loads?\(", line) and path.name != "inputs.py" and not (
                    path.name == "readme.py" and "done.stdout" in line):
                offenders.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not offenders, offenders


def test_a_path_with_a_nul_character_is_refused() -> None:
    """os.stat raises ValueError (not OSError) for it: a traceback once --mdp was checked before the library."""
    nul = r'^mdp: must not contain a NUL character \(got "\\u0000"\)$'
    with pytest.raises(FdivError, match=nul):
        inputs.input_file("mdp", "\x00")
    err = refused(["enumerate", "--mdp", "a\x00b"])
    assert err.startswith("error: mdp: must not contain a NUL character"), err
