"""Defects found by the second independent battery (issue 23), each pinned by the case that showed it."""

from __future__ import annotations

import copy
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from tabular_fdiv import inputs
from tabular_fdiv.errors import FdivError

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = json.loads((ROOT / "examples" / "two_paths.json").read_text())
runner = CliRunner()


def run(*args: str) -> Any:
    from tabular_fdiv_cli import app

    return runner.invoke(app, list(args))


def one_line(res: Any, field: str) -> None:
    assert res.exit_code == 2 and res.stdout == "", (res.exit_code, res.stdout, res.stderr)
    assert res.stderr.startswith("error: ") and res.stderr.count("\n") == 1, res.stderr
    assert field in res.stderr, res.stderr
    assert "Traceback" not in res.output


def write(path: Path, doc: Any) -> Path:
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc, ensure_ascii=False), encoding="utf-8")
    return path


def sparse_doc() -> dict[str, Any]:
    doc = copy.deepcopy(EXAMPLE)
    T = doc["transitions"]
    doc["transitions"] = {"shape": [3, 2, 3], "entries": [[s, a, n, T[s][a][n]] for s in range(3) for a in range(2)
                                                          for n in range(3) if T[s][a][n] > 0]}
    return doc


# ------------------------------------------------------------------ [143] booleans: true / false only
@pytest.mark.parametrize("word", ["TRUE", "True", "FALSE", "False", " true", "true "])
def test_boolean_parser_takes_only_the_two_lower_case_words(word: str) -> None:
    with pytest.raises(FdivError, match=r"flag: must be true or false \(got "):
        inputs.boolean("flag", word)
    assert inputs.boolean("flag", "true") is True and inputs.boolean("flag", "false") is False


@pytest.mark.parametrize("word", ["TRUE", "False"])
def test_env_arg_boolean_other_spellings_refused(word: str) -> None:
    pytest.importorskip("gymnasium")
    one_line(run("occupancy", "--env", "FrozenLake-v1", "--horizon", "4", "--env-arg", f"is_slippery={word}"),
             "is_slippery")
    assert run("occupancy", "--env", "FrozenLake-v1", "--horizon", "4", "--env-arg", "is_slippery=false",
               "--json").exit_code == 0


# ------------------------------------------------------------------ [186] family fields in their domains
def _gridworld_doc(tmp_path: Path) -> dict[str, Any]:
    out = tmp_path / "g.json"
    assert run("export", "--env", "gridworld", "--out", str(out)).exit_code == 0
    return json.loads(out.read_text())


@pytest.mark.parametrize("field, value", [
    ("sharpness", -1), ("sharpness", 0), ("sharpness", 1e300), ("sharpness", "2.5"), ("sharpness", 10**400),
    ("free", [0, 0]), ("free", []), ("free", "all"), ("eps", 2), ("eps", -0.1), ("noise", 5), ("noise", "weird"),
    ("kind", 3), ("kind", "cosine"),
])
def test_family_fields_checked_in_their_domain(tmp_path: Path, field: str, value: Any) -> None:
    doc = _gridworld_doc(tmp_path)
    doc["family"][field] = value
    one_line(run("estimate", "--samples", "20", "--repeats", "1", "--mdp", str(write(tmp_path / "m.json", doc))),
             f"family.{field}" if field != "noise" or value != "weird" else "noise")


def test_softmax_family_takes_no_fields(tmp_path: Path) -> None:
    doc = copy.deepcopy(EXAMPLE)
    doc["family"] = {"kind": "softmax", "sharpness": 2.5}
    one_line(run("occupancy", "--mdp", str(write(tmp_path / "m.json", doc))), "family.sharpness")


def test_cosine_softmax_record_checks_its_fields() -> None:
    from tabular_fdiv.parametric import CosineSoftmax

    off, fixed = np.zeros((2, 3)), np.full((2, 3), 1 / 3)
    CosineSoftmax(off, np.array([0]), fixed, 2.5, "uniform", 0.1)
    for kw, name in [({"sharpness": -1.0}, "sharpness"), ({"eps": 1.5}, "eps"), ({"noise": "nope"}, "noise"),
                     ({"free": np.array([0, 0])}, "free"), ({"free": np.array([5])}, "free")]:
        args: dict[str, Any] = dict(offsets=off, free=np.array([0]), fixed=fixed, sharpness=2.5, noise="uniform",
                                    eps=0.1) | kw
        with pytest.raises(FdivError, match=f"family.{name}: "):
            CosineSoftmax(**args)


# ------------------------------------------------------------------ [238] / [239] huge sparse shapes
@pytest.mark.parametrize("shape", [[3, 10**400, 3], [10**400, 2, 10**400], [3, 2**63, 3], [2**40, 2**40, 2**40]])
@pytest.mark.parametrize("command", [("occupancy",), ("optimize", "--divergence", "tv")])
def test_huge_sparse_shape_refused_before_conversion(tmp_path: Path, shape: list[int], command: tuple[str, ...]
                                                     ) -> None:
    text = json.dumps(sparse_doc()).replace('"shape": [3, 2, 3]', f'"shape": {json.dumps(shape)}')
    one_line(run(*command, "--mdp", str(write(tmp_path / "m.json", text))), "transitions.shape")


# ------------------------------------------------------------------ [247] a file destination naming a folder
@pytest.mark.parametrize("out", ["newdir/", "sub/newdir/", ".", "..", "x/.."])
def test_file_destination_naming_a_folder_refused_before_work(tmp_path: Path, monkeypatch: Any, out: str) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    (tmp_path / "x").mkdir()
    before = sorted(p.name for p in tmp_path.rglob("*"))
    one_line(run("export", "--env", "bandit", "--out", out), "out")
    one_line(run("optimize", "--env", "bandit", "--divergence", "tv", "--npz", out), "npz")
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


# ------------------------------------------------------------------ [467] export round-trips every policy
def _same_problem(a: Any, b: Any) -> None:
    from tabular_fdiv.policy import ProductClass

    assert a.mdp.states == b.mdp.states and a.mdp.actions == b.mdp.actions and a.mdp.name == b.mdp.name
    assert a.mdp.horizon == b.mdp.horizon and np.array_equal(a.mdp.rho0, b.mdp.rho0)
    assert a.mdp.sparse == b.mdp.sparse
    dense = [x.toarray() if hasattr(x, "toarray") else np.asarray(x) for x in (a.mdp.P, b.mdp.P)]
    assert np.array_equal(*dense)
    if a.mdp.sparse:
        assert all(np.array_equal(x, y) for x, y in zip(a.mdp.edges(), b.mdp.edges()))
    assert np.array_equal(a.expert, b.expert)
    assert list(a.named_policies) == list(b.named_policies)
    for k in a.named_policies:
        assert np.array_equal(a.named_policies[k], b.named_policies[k]), k
    assert a.class_spec == b.class_spec and type(a.policy_class) is type(b.policy_class)
    if isinstance(a.policy_class, ProductClass):
        assert a.policy_class.labels == b.policy_class.labels
        assert all(np.array_equal(x, y) for x, y in zip(a.policy_class.options, b.policy_class.options))
    else:
        assert a.policies.names == b.policies.names and np.array_equal(a.policies.pi, b.policies.pi)
    assert (a.layout is None) == (b.layout is None) and (a.modes is None) == (b.modes is None)
    if a.layout is not None:
        assert a.layout.to_dict() == b.layout.to_dict()
    if a.modes is not None:
        assert a.modes.to_dict() == b.modes.to_dict()


UNICODE = copy.deepcopy(EXAMPLE) | {"name": "двa-путі ✓", "states": ["início", "ü", "終"], "actions": ["→", "←"],
                                     "policies": {"expert": EXAMPLE["policies"]["expert"],
                                                  "política-ü": EXAMPLE["policies"]["left"]}}
DEMO = copy.deepcopy(EXAMPLE) | {"expert": "demo", "policies": {"expert": EXAMPLE["policies"]["left"],
                                                                "demo": EXAMPLE["policies"]["expert"],
                                                                "mixed": EXAMPLE["policies"]["mixed"]}}
LISTED = copy.deepcopy(EXAMPLE) | {"class": {"kind": "listed"}}


@pytest.mark.parametrize("doc", [EXAMPLE, UNICODE, DEMO, LISTED, sparse_doc()], ids=["two_paths", "unicode",
                                                                                    "demo", "listed", "sparse"])
def test_export_round_trips_every_policy_and_label(tmp_path: Path, doc: dict[str, Any]) -> None:
    from tabular_fdiv.problems.files import load_problem

    src = write(tmp_path / "m.json", doc)
    res = run("export", "--mdp", str(src), "--out", str(tmp_path / "o.json"))
    assert res.exit_code == 0, res.output
    first, again = load_problem(src), load_problem(tmp_path / "o.json")
    _same_problem(first, again)
    assert set(doc["policies"]) <= set(json.loads((tmp_path / "o.json").read_text(encoding="utf-8"))["policies"])
    res = run("occupancy", "--mdp", str(tmp_path / "o.json"), "--policy", list(doc["policies"])[-1], "--json")
    assert res.exit_code == 0, res.output


@pytest.mark.parametrize("env", [("bandit",), ("gridworld",)])
def test_export_round_trips_the_paper_problems(tmp_path: Path, env: tuple[str, ...]) -> None:
    from tabular_fdiv.problems.files import load_problem
    from tabular_fdiv.problems.registry import make_problem

    assert run("export", "--env", *env, "--out", str(tmp_path / "o.json")).exit_code == 0
    again = load_problem(tmp_path / "o.json")
    _same_problem(again, load_problem(write(tmp_path / "o2.json", json.loads((tmp_path / "o.json").read_text()))))
    built = make_problem(env[0])
    assert np.array_equal(built.expert, again.expert)
    for k, v in built.named_policies.items():
        assert np.array_equal(v, again.named_policies[k]), k


# ------------------------------------------------------------------ [456] / [457] budgets hold
def _exact_value(problem: Any, key: str, policy: np.ndarray) -> float:
    from tabular_fdiv.analysis.evaluate import divergence_table, level_distributions
    from tabular_fdiv.divergences import DIVERGENCES

    p, q = level_distributions(problem.mdp, problem.expert, policy[None], "state_action")
    return float(divergence_table(p, q, [DIVERGENCES[key]])[key][0])


def test_certified_optimum_holds_a_short_limit_through_the_first_compilation() -> None:
    """Gridworld 12 x 12, T = 30, rkl: the root program's compilation alone took 12 s, so a 3 s limit ran
    15.5 s; the search now runs in a worker stopped at the limit, with the best policy so far."""
    import multiprocessing

    from tabular_fdiv.analysis.certify import certified_optimum
    from tabular_fdiv.problems.registry import make_problem

    problem = make_problem("gridworld", rows=12, cols=12, horizon=30)
    t0 = time.perf_counter()
    c = certified_optimum(problem, "rkl", time_limit=2.0)
    wall = time.perf_counter() - t0
    assert wall <= 2.2 and c.seconds <= 2.2, (wall, c.seconds)
    assert c.certified is False and c.stopped == "time_limit"
    assert c.lower_bound <= c.value and math.isfinite(c.value)
    assert _exact_value(problem, "rkl", c.policy) == pytest.approx(c.value, rel=1e-14)
    assert not multiprocessing.active_children()  # the worker is stopped and reaped


def test_a_stopped_search_keeps_a_valid_bound_and_its_best_policy() -> None:
    """The gridworld's js search takes 69 programs (certified 0.17696...): stopped part-way, its bound is
    still below the optimum and its value the exact value of its policy."""
    from tabular_fdiv.analysis.certify import certified_optimum
    from tabular_fdiv.problems.registry import make_problem

    problem = make_problem("gridworld")
    full = certified_optimum(problem, "js", worker=False)
    assert full.certified
    for limit in (1.0, 2.0):
        c = certified_optimum(problem, "js", time_limit=limit)
        assert c.seconds <= 1.1 * limit
        assert c.lower_bound <= full.value + 1e-9 * max(1.0, full.value) and c.value >= full.value - 1e-12
        assert _exact_value(problem, "js", c.policy) == pytest.approx(c.value, rel=1e-14)
        assert c.certified or c.stopped == "time_limit"
    same = certified_optimum(problem, "js")  # in a worker, unhurried: the same certificate as in process
    assert (same.value, same.lower_bound, same.choices, same.nodes, same.ties) == (
        full.value, full.lower_bound, full.choices, full.nodes, full.ties)


def test_optimize_time_limit_holds_on_the_problems_that_overran() -> None:
    pytest.importorskip("gymnasium")
    for args in (("--env", "FrozenLake8x8-v1", "--horizon", "20", "--divergence", "js"),
                 ("--env", "gridworld", "--rows", "12", "--cols", "12", "--horizon", "30", "--divergence", "rkl")):
        t0 = time.perf_counter()
        res = run("optimize", *args, "--time-limit", "2", "--json")
        wall = time.perf_counter() - t0
        assert res.exit_code == 0, res.output
        o = next(iter(json.loads(res.stdout)["optima"].values()))
        assert o["seconds"] <= 2.2 and o["certified"] is False and o["stopped"] == "time_limit", o["seconds"]
        assert wall <= 2.2 + 1.0, wall  # the budget, and rendering the report


def test_stochastic_time_indexed_program_holds_its_limit() -> None:
    """--class stochastic --time-indexed is one convex program (12 s to compile on this problem): it runs in
    a worker stopped at the limit; out of time, the options' means with their exact value, no bound."""
    warm = run("optimize", "--env", "gridworld", "--divergence", "rkl", "--class", "stochastic", "--time-indexed",
               "--json")  # the command's imports, once, outside the measured call
    assert warm.exit_code == 0 and json.loads(warm.stdout)["optima"]["rkl"]["certified"] is True, warm.output
    t0 = time.perf_counter()
    res = run("optimize", "--env", "gridworld", "--rows", "12", "--cols", "12", "--horizon", "30", "--divergence",
              "rkl", "--class", "stochastic", "--time-indexed", "--time-limit", "2", "--json")
    wall = time.perf_counter() - t0
    assert res.exit_code == 0, res.output
    o = json.loads(res.stdout)["optima"]["rkl"]
    assert o["certified"] is False and o["status"] == "time_limit" and o["lower_bound"] == "-inf", o
    assert o["seconds"] <= 2.2 and wall <= 2.2 + 1.0, (o["seconds"], wall)  # the budget, and the report
    from tabular_fdiv.analysis.certify import occupancy_program
    from tabular_fdiv.problems.registry import make_problem

    small = make_problem("gridworld")
    assert occupancy_program(small, "js", time_limit=60).value == occupancy_program(small, "js").value
