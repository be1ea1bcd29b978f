"""The one boundary: the parsers (tabular_fdiv.inputs), the writer (tabular_fdiv.outputs), and the problem
options declared once on the factories' settings records."""

from __future__ import annotations

from dataclasses import dataclass
import importlib
import itertools
import json
import os
from pathlib import Path
import stat
import time
from typing import Any, ClassVar

import numpy as np
import pytest
import typer.main
from typer.testing import CliRunner

from tabular_fdiv import inputs, outputs
from tabular_fdiv.errors import FdivError

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "two_paths.json"
runner = CliRunner()


def run(*args: str) -> Any:
    from tabular_fdiv_cli import app

    return runner.invoke(app, list(args))


def one_line(res: Any, field: str) -> None:
    assert res.exit_code == 2 and res.stdout == "", (res.exit_code, res.stdout, res.stderr)
    assert res.stderr.startswith("error: ") and res.stderr.count("\n") == 1, res.stderr
    assert field in res.stderr, res.stderr
    assert "Traceback" not in res.output


# ------------------------------------------------------------------ parsers
@pytest.mark.parametrize("value, message", [
    (10**400, "beyond float range"), (-(10**309), "beyond float range"), (True, "not a boolean"),
    ("0.5", "must be a number"), (float("nan"), "not nan"), (float("inf"), "finite"), (1e-320, "at least"),
    ([0.5], "must be a number"), (None, "must be a number"),
])
def test_number_refuses_before_conversion(value: Any, message: str) -> None:
    with pytest.raises(FdivError, match=message) as e:
        inputs.number("x", value)
    assert str(e.value).startswith("x: ") and "(got " in str(e.value)


def test_number_accepts_integers_of_any_size_within_float_range_and_text_where_asked() -> None:
    assert inputs.number("x", 10**300) == 1e300
    assert inputs.number("x", np.int64(3)) == 3.0 and inputs.number("x", np.float32(0.5)) == 0.5
    assert inputs.number("x", "1e-3", text=True) == 1e-3
    assert inputs.number("x", "inf", text=True, allow_inf=True) == float("inf")
    with pytest.raises(FdivError, match="beyond float range"):
        inputs.number("x", "9" * 500, text=True)
    with pytest.raises(FdivError, match=r"x: must be a number in \(0, 1\)"):
        inputs.number("x", 1, lo=0, hi=1, lo_open=True, hi_open=True)


@pytest.mark.parametrize("word", ["no", "off", "2", "sometimes", "yes", "1", "", 1, 0, None, "False", "TRUE"])
def test_booleans_are_true_or_false_only(word: Any) -> None:
    with pytest.raises(FdivError, match=r"flag: must be true or false \(got "):
        inputs.boolean("flag", word)


def test_booleans_and_integers_and_sizes() -> None:
    assert inputs.boolean("b", "true") is True and inputs.boolean("b", "false") is False
    assert inputs.integer("n", 10**30, 0) == 10**30
    for bad in (1.0, "3", True):
        with pytest.raises(FdivError, match="n: must be an integer"):
            inputs.integer("n", bad, 0)
    assert inputs.integer("n", " 12 ", 0, text=True) == 12
    assert inputs.size("max-memory", "2GiB") == 2**31
    for bad in ("", "nope", "-5", "0", "1e400", "x" * 200):
        with pytest.raises(FdivError, match="max-memory: must be"):
            inputs.size("max-memory", bad)
    assert inputs.choice("noise", "Uniform", ["uniform", "none"]) == "uniform"
    with pytest.raises(FdivError, match="did you mean 'uniform'"):
        inputs.choice("noise", "unifrom", ["uniform", "none"])


def test_input_files_must_be_regular(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "pipe")
    (tmp_path / "dir").mkdir()
    t0 = time.perf_counter()
    for name, what in (("pipe", "FIFO"), ("dir", "directory"), ("missing", "no such file")):
        with pytest.raises(FdivError, match=f"mdp: .*{what}"):
            inputs.read_input("mdp", tmp_path / name)
    with pytest.raises(FdivError, match="character device"):
        inputs.read_input("mdp", "/dev/null")
    assert time.perf_counter() - t0 < 1.0
    (tmp_path / "f").write_bytes(b"abc")
    assert inputs.read_input("mdp", tmp_path / "f") == b"abc"


# ------------------------------------------------------------------ the writer
def test_writer_checks_before_work_and_never_replaces(tmp_path: Path) -> None:
    target = tmp_path / "a.json"
    dest = outputs.output_file(target)
    assert list(tmp_path.iterdir()) == []  # the probe left nothing
    dest.write_json({"x": 1})
    assert json.loads(target.read_text()) == {"x": 1}
    with pytest.raises(FdivError, match="out: exists; .*--force"):
        outputs.output_file(target)
    dest2 = outputs.output_file(tmp_path / "b.json")
    (tmp_path / "b.json").write_text("the user's\n")  # appears between the check and the write
    with pytest.raises(FdivError, match="exists"):
        dest2.write_text("ours")
    assert (tmp_path / "b.json").read_text() == "the user's\n"
    outputs.output_file(target, force=True).write_text("replaced")
    assert target.read_text() == "replaced"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.json"]  # no temporary file left


@pytest.mark.parametrize("path, message", [
    ("", "must not be empty"), ("/proc/x.json", "cannot write in the folder"), ("nowhere/x.json", "does not exist"),
    ("x" * 300 + ".json", "longer than"), (".", "not a folder"),
])
def test_writer_refuses_unwritable_paths_fast(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, path: str,
                                              message: str) -> None:
    monkeypatch.chdir(tmp_path)
    t0 = time.perf_counter()
    with pytest.raises(FdivError, match=f"out: .*{message}"):
        outputs.output_file(path)
    assert time.perf_counter() - t0 < 1.0
    assert list(tmp_path.iterdir()) == []


def test_writer_honours_the_umask_and_leaves_nothing_on_failure(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        outputs.output_file(tmp_path / "a.txt").write_text("x")
        assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644
        os.umask(0o077)
        outputs.output_file(tmp_path / "b.txt").write_text("x")
        assert stat.S_IMODE((tmp_path / "b.txt").stat().st_mode) == 0o600
    finally:
        os.umask(old)
    dest = outputs.output_file(tmp_path / "c.txt")
    with pytest.raises(RuntimeError), dest.open("w") as fh:
        fh.write("half")
        raise RuntimeError("the work failed")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]


def test_output_dirs_refuse_files_and_existing_names(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(FdivError, match="not a folder"):
        outputs.output_dir(tmp_path / "file")
    with pytest.raises(FdivError, match="not a folder"):
        outputs.output_dir(tmp_path / "file" / "sub")
    d = outputs.output_dir(tmp_path / "new" / "deeper", files=["a.png"])
    assert not (tmp_path / "new").exists()  # made only when the first file is written
    d.file("a.png").write_bytes(b"png")
    assert (tmp_path / "new" / "deeper" / "a.png").read_bytes() == b"png"
    with pytest.raises(FdivError, match="exists; .*--force"):
        outputs.output_dir(tmp_path / "new" / "deeper", files=["a.png"])
    outputs.output_dir(tmp_path / "new" / "deeper", files=["a.png"], force=True).file("a.png").write_bytes(b"2")
    empty = outputs.output_dir(tmp_path / "unused")
    empty.discard_if_empty()
    assert not (tmp_path / "unused").exists()


# ------------------------------------------------------------------ every CLI writer through it
def test_export_and_npz_refuse_existing_files_without_force(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "old.npz").write_bytes(b"the user's")
    (tmp_path / "old.json").write_bytes(b"the user's")
    one_line(run("occupancy", "--env", "bandit", "--npz", "old.npz"), "npz")
    one_line(run("optimize", "--env", "bandit", "--divergence", "rkl", "--npz", "old.npz"), "npz")
    one_line(run("export", "--env", "bandit", "--out", "old.json"), "out")
    one_line(run("export", "--env", "bandit", "--out", ""), "out")
    one_line(run("occupancy", "--env", "bandit", "--npz", ""), "npz")
    assert (tmp_path / "old.npz").read_bytes() == b"the user's" == (tmp_path / "old.json").read_bytes()
    assert run("occupancy", "--env", "bandit", "--npz", "old.npz", "--force").exit_code == 0
    assert set(np.load(tmp_path / "old.npz")) == {"state_per_time", "state", "state_action"}
    assert run("export", "--env", "bandit", "--out", "old.json", "--force").exit_code == 0
    assert json.loads((tmp_path / "old.json").read_text())["name"] == "bandit"
    old = os.umask(0o022)
    try:
        assert run("export", "--env", "bandit", "--out", "new.json").exit_code == 0
        assert run("occupancy", "--env", "bandit", "--npz", "new.npz").exit_code == 0
    finally:
        os.umask(old)
    for name in ("new.json", "new.npz", "old.json", "old.npz"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o644, name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["new.json", "new.npz", "old.json", "old.npz"]


# ------------------------------------------------------------------ the bugs of the issue
def test_json_integers_beyond_float_range_are_one_line(tmp_path: Path) -> None:
    doc = json.loads(EXAMPLE.read_text())
    big = str(10**400)
    cases = {
        "initial": json.dumps(doc).replace('"initial": [1.0, 0.0, 0.0]', f'"initial": [{big}, 0, 0]'),
        "transitions": json.dumps(doc).replace("[[0.0, 1.0, 0.0]", f"[[0.0, {big}, 0.0]", 1),
        "class.eps": json.dumps(doc | {"class": {"eps": 0}}).replace('"eps": 0', f'"eps": {big}'),
        "entries": json.dumps(doc | {"transitions": {"shape": [3, 2, 3], "entries": [[0, 0, 0, 1]] * 6}}
                              ).replace("[0, 0, 0, 1]]", f"[0, 0, 0, {big}]]"),
        "layout.marks": json.dumps(doc | {"layout": {"rows": 1, "cols": 3, "marks": 5}}),
        "family.free": json.dumps(doc | {"family": {"kind": "cosine_softmax", "offsets": [[0.0, 1.0]] * 3,
                                                    "free": 0}}),
    }
    for field, text in cases.items():
        (tmp_path / "m.json").write_text(text)
        one_line(run("occupancy", "--mdp", str(tmp_path / "m.json")), field.split(".")[0])


def test_huge_sparse_shape_is_refused_before_allocation(tmp_path: Path) -> None:
    doc = json.loads(EXAMPLE.read_text())
    doc["transitions"] = {"shape": [100_000_000, 1, 100_000_000], "entries": [[0, 0, 0, 1.0]]}
    doc["initial"] = [1.0]
    (tmp_path / "m.json").write_text(json.dumps(doc))
    t0 = time.perf_counter()
    one_line(run("enumerate", "--mdp", str(tmp_path / "m.json")), "transitions.shape")
    assert time.perf_counter() - t0 < 1.0


def test_fifo_as_mdp_is_refused_at_once(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "pipe")
    t0 = time.perf_counter()
    one_line(run("enumerate", "--mdp", str(tmp_path / "pipe")), "FIFO")
    assert time.perf_counter() - t0 < 1.0


def test_env_arg_booleans_and_repeated_options() -> None:
    pytest.importorskip("gymnasium")
    for word in ("no", "off", "2", "sometimes"):
        one_line(run("occupancy", "--env", "FrozenLake-v1", "--horizon", "3", "--env-arg", f"is_slippery={word}"),
                 "is_slippery")
    one_line(run("--max-memory", "1GB", "--max-memory", "2GB", "enumerate", "--env", "bandit"), "--max-memory")
    one_line(run("enumerate", "--env", "bandit", "--top", "2", "--top", "3"), "--top")


def test_expert_kind_and_expert_policy_are_two_names() -> None:
    pytest.importorskip("gymnasium")
    base = ("divergence", "--env", "FrozenLake-v1", "--horizon", "10", "--learner", "uniform", "--json")
    uniform = json.loads(run(*base, "--expert", "uniform").stdout)
    optimal = json.loads(run(*base, "--expert", "optimal").stdout)
    assert uniform["state_action"]["kl"] == 0.0  # the uniform expert against the uniform learner
    assert optimal["state_action"]["kl"] > 0.1
    same = json.loads(run(*base, "--expert-policy", "uniform").stdout)
    assert same["state_action"]["kl"] == 0.0
    one_line(run(*base[:-1], "--expert", "expert"), "--expert")


def test_top_is_capped_at_the_class_size() -> None:
    t0 = time.perf_counter()
    res = run("enumerate", "--env", "bandit", "--top", str(10**20), "--json")
    assert res.exit_code == 0 and len(json.loads(res.stdout)["policies"]) == 3
    assert time.perf_counter() - t0 < 5.0


def test_a_table_of_the_whole_class_prints_a_bounded_number_of_rows() -> None:
    """--top beyond the class size lists the class (1,024 policies here) in --json; the table prints the first
    render.MAX_TABLE_POLICIES (the 3x3 gridworld's 65,536 rows took 223 s to print, found by a battery)."""
    from tabular_fdiv_cli.render import MAX_TABLE_POLICIES

    args = ("enumerate", "--env", "gridworld", "--rows", "2", "--cols", "3", "--top", str(10**20))
    res = run(*args)
    assert res.exit_code == 0, res.output[-500:]
    assert f"best policies (1024 of 1024; the first {MAX_TABLE_POLICIES} shown, --json lists all)" in res.stdout
    assert len(json.loads(run(*args, "--json").stdout)["policies"]) == 1024


@pytest.mark.parametrize("alpha", ["1e300", "2e154", "-1e200"])
def test_alpha_beyond_its_domain_is_refused_never_zero(alpha: str) -> None:
    for env in ("bandit", "gridworld"):
        one_line(run("enumerate", "--env", env, "--divergence", f"alpha={alpha}", "--json"), "alpha")


# ------------------------------------------------------------------ 1-state and 1-action MDPs
ONE_STATE: dict[str, Any] = {"horizon": 3, "initial": [1.0], "transitions": [[[1.0], [1.0]]],
                             "policies": {"expert": [[0.3, 0.7]], "other": [[0.9, 0.1]]}, "class": {"kind": "listed"}}
ONE_ACTION: dict[str, Any] = {"horizon": 2, "initial": [0.5, 0.5], "transitions": [[[0.5, 0.5]], [[0.2, 0.8]]],
                              "policies": {"expert": [[1.0], [1.0]]}}


def _brute_force_sa(doc: dict[str, Any], pi: np.ndarray) -> np.ndarray:
    """The average state-action distribution by summing over every trajectory."""
    P = np.array(doc["transitions"], dtype=float)
    rho0, T = np.array(doc["initial"]), doc["horizon"]
    S, A = pi.shape
    out = np.zeros((S, A))
    for traj in itertools.product(range(S), range(A), repeat=T):
        s, prob = traj[0::2], 1.0
        a = traj[1::2]
        prob *= rho0[s[0]]
        for t in range(T):
            prob *= pi[s[t], a[t]]
            if t + 1 < T:
                prob *= P[s[t], a[t], s[t + 1]]
        for t in range(T):
            out[s[t], a[t]] += prob / T
    return out


def test_one_state_and_one_action_mdps_against_brute_force(tmp_path: Path) -> None:
    from tabular_fdiv.divergences import get_divergence

    for name, doc in (("one_state", ONE_STATE), ("one_action", ONE_ACTION)):
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(doc))
        occ = run("occupancy", "--mdp", str(path), "--json")
        assert occ.exit_code == 0, occ.stderr
        expert = np.array(doc["policies"]["expert"])
        sa = np.array(json.loads(occ.stdout)["state_action"])
        np.testing.assert_allclose(sa, _brute_force_sa(doc, expert), rtol=0, atol=1e-12)
        learner = "other" if name == "one_state" else "uniform"
        div = run("divergence", "--mdp", str(path), "--learner", learner, "--divergence", "kl,tv", "--json")
        assert div.exit_code == 0, div.stderr
        q = _brute_force_sa(doc, np.array(doc["policies"].get(learner, np.full_like(expert, 1.0 / expert.shape[1]))))
        p = _brute_force_sa(doc, expert)
        got = json.loads(div.stdout)["state_action"]
        for k in ("kl", "tv"):
            want = float(get_divergence(k)(p.ravel(), q.ravel()))
            assert abs(got[k] - want) <= 1e-12, (name, k, got[k], want)
        assert run("enumerate", "--mdp", str(path), "--json").exit_code == 0


# ------------------------------------------------------------------ problem options, declared once
def test_a_new_factory_option_appears_on_every_problem_command() -> None:
    """A factory registered with a new settings field gets an option on every command that takes a problem,
    with no CLI edit; choices declared on the field become the option's Enum."""
    from tabular_fdiv.problems import registry
    from tabular_fdiv.problems.bandit import BanditSettings
    from tabular_fdiv.problems.record import option
    app_module = importlib.import_module("tabular_fdiv_cli.app")

    @dataclass(frozen=True)
    class LoudBandit(BanditSettings):
        kind: ClassVar[str] = "loud-bandit"
        loudness: int = option(3, type=int, help="How loud the bandit is.")
        colour: str = option("red", help="Its colour.", choices=("red", "blue"))

        def build(self) -> Any:
            return BanditSettings(self.eps, self.noise).build()

    factory = registry.Factory("loud-bandit", LoudBandit, "a test factory")
    registry.ENVIRONMENTS.register(factory)
    try:
        new: Any = typer.main.get_command(app_module.build_app())
        for name, _, without in app_module.PROBLEM_COMMANDS:
            flags = {o for p in new.commands[name].params for o in getattr(p, "opts", [])}
            assert {"--loudness", "--colour"} <= flags, name
        res = runner.invoke(app_module.build_app(), ["enumerate", "--env", "loud-bandit", "--loudness", "5",
                                                     "--colour", "BLUE", "--json"])
        assert res.exit_code == 0, res.stderr
        assert json.loads(res.stdout)["problem"]["settings"] == {"eps": 0.28, "noise": "uniform"}
        bad = runner.invoke(app_module.build_app(), ["enumerate", "--env", "loud-bandit", "--colour", "green"])
        one_line(bad, "--colour")
        other = runner.invoke(app_module.build_app(), ["enumerate", "--env", "bandit", "--loudness", "5"])
        one_line(other, "loudness")
    finally:
        registry.ENVIRONMENTS.unregister("loud-bandit")


def test_problem_options_are_the_factories_fields() -> None:
    """Every option of every problem command that is not the command's own is a declared settings field."""
    app_module = importlib.import_module("tabular_fdiv_cli.app")

    declared = {o.flag for o in app_module.problem_options()} | {"--env", "--mdp"}
    group: Any = typer.main.get_command(app_module.app)
    for name, fn, without in app_module.PROBLEM_COMMANDS:
        flags = {p.opts[0] for p in group.commands[name].params if getattr(p, "param_type_name", "") == "option"}
        assert declared - {o.flag for o in app_module.problem_options() if o.name in without} <= flags, name
    assert {"--eps", "--noise", "--horizon", "--rows", "--obstacle", "--env-arg", "--expert", "--gamma"} <= declared


# ------------------------------------------------------------------ outputs checked before the work
def test_reproduce_and_check_refuse_their_out_before_any_work(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                                              ) -> None:
    from tabular_fdiv.analysis import check
    from tabular_fdiv.paper import reproduce

    called: list[str] = []
    monkeypatch.setattr(reproduce, "run_experiments", lambda *a, **k: called.append("reproduce"))
    def no_checks(*a: Any, **k: Any) -> list[Any]:
        called.append("check")
        return []

    monkeypatch.setattr(check, "run_checks", no_checks)
    (tmp_path / "figs").mkdir()
    (tmp_path / "figs" / "table1.png").write_bytes(b"mine")
    (tmp_path / "file").write_text("x")
    (tmp_path / "ce").mkdir()
    claim = check.CLAIM_IDS[0]
    (tmp_path / "ce" / f"{claim}--kl.json").write_text("mine")
    cases = [(["reproduce", "--quick", "--out", "/proc/x"], "out"), (["reproduce", "--quick", "--out", ""], "out"),
             (["reproduce", "--quick", "--out", str(tmp_path / "figs")], "table1.png"),
             (["reproduce", "--quick", "--out", str(tmp_path / "file")], "out"),
             (["check", "--out", "/proc/x"], "out"), (["check", "--out", ""], "out"),
             (["check", "--out", str(tmp_path / "file")], "out"),
             (["check", "--claim", claim, "--out", str(tmp_path / "ce")], f"{claim}--kl.json")]
    for args, field in cases:
        t0 = time.perf_counter()
        one_line(run(*args), field)
        assert time.perf_counter() - t0 < 2.0, args
    assert called == []
    assert (tmp_path / "figs" / "table1.png").read_bytes() == b"mine"
    assert (tmp_path / "ce" / f"{claim}--kl.json").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ce", "figs", "file"]


@pytest.mark.slow
def test_optimize_keeps_its_time_limit() -> None:
    """fdiv optimize --env FrozenLake8x8-v1 --horizon 50 --divergence js --time-limit 60 returns within 66 s
    (the root program alone takes minutes): the best policy so far, certified: false."""
    pytest.importorskip("gymnasium")
    t0 = time.perf_counter()
    res = run("optimize", "--env", "FrozenLake8x8-v1", "--horizon", "50", "--divergence", "js", "--time-limit", "60",
              "--json")
    seconds = time.perf_counter() - t0
    assert res.exit_code == 0, res.stderr
    o = json.loads(res.stdout)["optima"]["js"]
    assert seconds < 66.0 and o["certified"] is False and o["stopped"] == "time_limit", (seconds, o["seconds"])
    assert o["value"] >= 0.0 and (o["lower_bound"] == "-inf" or o["lower_bound"] <= o["value"])


def test_optimize_time_limit_is_one_budget_for_every_divergence() -> None:
    """Three divergences under --time-limit 3 on a problem none of them finishes in 3 s: about 3 s in all."""
    pytest.importorskip("gymnasium")
    t0 = time.perf_counter()
    res = run("optimize", "--env", "FrozenLake8x8-v1", "--horizon", "8", "--divergence", "kl,rkl,js",
              "--time-limit", "3", "--json")
    seconds = time.perf_counter() - t0
    assert res.exit_code == 0, res.stderr
    optima = json.loads(res.stdout)["optima"]
    assert sum(o["seconds"] for o in optima.values()) < 3.0 * 1.1 + 2.0, {k: o["seconds"] for k, o in optima.items()}
    assert seconds < 3.0 + 10.0


def test_optimize_tiny_control_noise_is_an_answer_or_one_line() -> None:
    """eps = 1e-300 on the gridworld made SCS raise ValueError ("ScsWork allocation error!") through the
    search: now a failed solver (certified: false) or a one-line error, never a traceback."""
    res = run("optimize", "--env", "gridworld", "--horizon", "2", "--eps", "1e-300", "--divergence", "pearson",
              "--time-limit", "3", "--json")
    assert "Traceback" not in res.output and res.exit_code in (0, 2), (res.exit_code, res.stderr[-500:])
    if res.exit_code == 0:
        o = json.loads(res.stdout)["optima"]["pearson"]
        assert o["lower_bound"] == "-inf" or o["lower_bound"] <= o["value"]
    else:
        one_line(res, "")
