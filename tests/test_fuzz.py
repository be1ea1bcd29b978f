"""Bad input, every command: one line on stderr starting ``error:``, exit status 2, no traceback,
nothing written to disk, and an answer in under two seconds.

The battery runs each case through the typer application in a fresh temporary
working directory (so that a command's default output folder would land
there) and compares the directory's files, names and bytes, before and after.
"""

from __future__ import annotations

import copy
import importlib
import json
import math
from pathlib import Path
import re
import shlex
import time
from typing import Any, Callable

from hypothesis import HealthCheck, event, given, settings, strategies as st
import pytest
import typer.main
from typer.testing import CliRunner

from tabular_fdiv_cli import app

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "two_paths.json"
VALID: dict[str, Any] = json.loads(EXAMPLE.read_text())
RUNS = ROOT / "results" / "mujoco"
LIMIT_S = 2.0

runner = CliRunner()


# ------------------------------------------------------------------ the contract
def _snapshot(root: Path) -> dict[str, bytes | None]:
    """Every path under ``root``: a file's bytes, ``None`` for a directory."""
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None) for p in sorted(root.rglob("*"))}


_GROUP = typer.main.get_command(app)  # built once: CliRunner would rebuild the whole click tree per call
# The app imports the library when a command runs (start-up, issue 26); import it here, as importing the app
# once did, so that LIMIT_S times each command and not the first import of numpy, scipy and the analyses.
importlib.import_module("tabular_fdiv_cli.reports")
importlib.import_module("tabular_fdiv_cli.render")


def invoke(args: list[str]) -> tuple[Any, float]:
    import typer.testing
    from unittest import mock

    with mock.patch.object(typer.testing, "_get_command", lambda a: _GROUP if a is app else typer.main.get_command(a)):
        t0 = time.perf_counter()
        res = runner.invoke(app, args)
        return res, time.perf_counter() - t0


def assert_one_line_error(res: Any, seconds: float, before: dict[str, bytes | None], after: dict[str, bytes | None],
                          expect: str | None = None) -> None:
    """The contract: one error line, exit 2, no traceback, nothing written, fast, values shown as values."""
    err = res.stderr
    where = f"exit {res.exit_code}, stderr {err!r}, stdout {res.stdout[:300]!r}, exception {res.exception!r}"
    assert "Traceback" not in res.output and "Traceback" not in err, where
    assert res.exit_code == 2, where
    assert isinstance(res.exception, SystemExit), where
    assert err.startswith("error: "), where  # no blank line (or anything else) before it
    assert err.endswith("\n") and err.count("\n") == 1, where  # exactly one line
    assert res.stdout == "", where
    if expect is not None:
        assert expect in err, f"expected {expect!r} in the message; {where}"
    assert after == before, f"files changed: {sorted(set(after) ^ set(before)) or 'contents'}; {where}"
    assert seconds < LIMIT_S, f"took {seconds:.2f} s; {where}"
    assert "np.float64(" not in err and "np.int64(" not in err and "array(" not in err, where



def check_bad(args: list[str], cwd: Path, expect: str | None = None) -> None:
    before = _snapshot(cwd)
    res, seconds = invoke(args)
    assert_one_line_error(res, seconds, before, _snapshot(cwd), expect)


@pytest.fixture
def cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty working directory (with an existing file ``existing.txt`` and folder ``somedir``)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "existing.txt").write_text("keep me\n")
    (tmp_path / "somedir").mkdir()
    return tmp_path


# ------------------------------------------------------------ bad JSON MDP files
def doc(**changes: Any) -> dict[str, Any]:
    """The valid example with top-level keys replaced (``None`` value: ``drop=``)."""
    d = copy.deepcopy(VALID)
    d.update(changes)
    return d


def without(*keys: str) -> dict[str, Any]:
    d = copy.deepcopy(VALID)
    for k in keys:
        d.pop(k)
    return d


def at(path: tuple[Any, ...], value: Any) -> dict[str, Any]:
    """The valid example with one nested entry replaced."""
    d = copy.deepcopy(VALID)
    x = d
    for k in path[:-1]:
        x = x[k]
    x[path[-1]] = value
    return d


def text(d: Any) -> bytes:
    """JSON text, NaN/Infinity allowed (the parser must refuse them as probabilities, not crash)."""
    return json.dumps(d).encode()


def raw(s: str) -> bytes:
    return s.encode()


def _horizon(literal: str) -> bytes:
    return raw(json.dumps(VALID).replace('"horizon": 3', f'"horizon": {literal}'))


def _initial(literal: str) -> bytes:
    return raw(json.dumps(VALID).replace('"initial": [1.0, 0.0, 0.0]', f'"initial": {literal}'))


P = VALID["transitions"]
SQUARE = [[[1.0, 0.0, 0.0]] * 2] * 3
EXPERT = VALID["policies"]["expert"]
BANDIT_LIKE_MODES = {"a": [[0, 0]], "b": [[0, 1]]}

FILES: list[tuple[str, bytes, str | None]] = [
    # (id, file bytes, a substring the message must hold)
    ("binary", bytes(range(256)), "UTF-8"),
    ("utf16-bom", json.dumps(VALID).encode("utf-16"), "UTF-8"),
    ("utf8-bom", b"\xef\xbb\xbf" + text(VALID), "mdp"),
    ("latin1-name", raw(json.dumps(VALID)).replace(b'"two-paths"', b'"caf\xe9"'), "UTF-8"),
    ("empty", b"", "mdp"),
    ("whitespace", b"  \n\t ", "mdp"),
    ("truncated", text(VALID)[:40], "malformed JSON"),
    ("trailing-garbage", text(VALID) + b" }", "malformed JSON"),
    ("deeply-nested-array", b"[" * 100_000 + b"]" * 100_000, "nests deeper"),
    ("deeply-nested-object", b'{"a":' * 5000 + b"1" + b"}" * 5000, "nests deeper"),
    ("nested-9-levels-in-policies", text(at(("policies", "expert"), [[[[[[[[[0.5]]]]]]]]])), None),
    ("top-level-array", b"[1, 2, 3]", "object"),
    ("top-level-string", b'"mdp"', "object"),
    ("top-level-null", b"null", "object"),
    ("top-level-number", b"3", "object"),
    ("horizon-1e30", _horizon("1e30"), "horizon"),
    ("horizon-10**30", _horizon(str(10**30)), "horizon"),
    ("horizon-string", _horizon('"3"'), "horizon"),
    ("horizon-true", _horizon("true"), "horizon"),
    ("horizon-negative", _horizon("-1"), "horizon"),
    ("horizon-zero", _horizon("0"), "horizon"),
    ("horizon-2.5", _horizon("2.5"), "horizon"),
    ("horizon-3.0", _horizon("3.0"), "horizon"),
    ("horizon-null", _horizon("null"), "horizon"),
    ("horizon-NaN", _horizon("NaN"), "horizon"),
    ("horizon-Infinity", _horizon("Infinity"), "horizon"),
    ("horizon-beyond-1e6", _horizon("1000001"), "horizon"),
    ("horizon-list", _horizon("[3]"), "horizon"),
    ("initial-strings", text(doc(initial=["1.0", "0", "0"])), "initial"),
    ("initial-half-string", text(doc(initial=["0.5", 0.5, 0.0])), "initial"),
    ("initial-booleans", text(doc(initial=[True, False, False])), "initial"),
    ("initial-null", text(doc(initial=[None, 0.0, 1.0])), "initial"),
    ("initial-NaN", _initial("[NaN, 0.0, 1.0]"), "initial"),
    ("initial-Infinity", _initial("[Infinity, 0.0, 0.0]"), "initial"),
    ("initial-negative", text(doc(initial=[-0.5, 1.5, 0.0])), "initial"),
    ("initial-sum-0.9", text(doc(initial=[0.5, 0.4, 0.0])), "initial"),
    ("initial-sum-1.1", text(doc(initial=[0.6, 0.5, 0.0])), "initial"),
    ("initial-all-zero", text(doc(initial=[0.0, 0.0, 0.0])), "initial"),
    ("initial-2d", text(doc(initial=[[1.0, 0.0, 0.0]])), "initial"),
    ("initial-short", text(doc(initial=[1.0, 0.0])), None),
    ("initial-long", text(doc(initial=[1.0, 0.0, 0.0, 0.0])), None),
    ("initial-empty", text(doc(initial=[])), None),
    ("initial-object", text(doc(initial={"start": 1.0})), "initial"),
    ("initial-scalar", text(doc(initial=1.0)), "initial"),
    ("transition-string", text(at(("transitions", 0, 0, 1), "0.9")), "transitions"),
    ("transition-boolean", text(at(("transitions", 0, 0), [False, True, False])), "transitions"),
    ("transition-null", text(at(("transitions", 0, 0, 1), None)), "transitions"),
    ("transition-NaN", raw(json.dumps(at(("transitions", 0, 0, 1), math.nan))), "transitions"),
    ("transition-Infinity", raw(json.dumps(at(("transitions", 0, 0, 1), math.inf))), "transitions"),
    ("transition-minus-Infinity", raw(json.dumps(at(("transitions", 0, 0, 1), -math.inf))), "transitions"),
    ("transition-negative", text(at(("transitions", 0, 0), [0.2, 0.9, -0.1])), "transitions"),
    ("transition-row-sum-0.9", text(at(("transitions", 0, 0), [0.0, 0.8, 0.1])), "transitions"),
    ("transition-row-sum-1+1e-6", text(at(("transitions", 0, 0), [0.0, 0.9, 0.100001])), "transitions"),
    ("transition-row-all-zero", text(at(("transitions", 2, 1), [0.0, 0.0, 0.0])), "transitions"),
    ("transitions-ragged-row", text(at(("transitions", 1, 0), [0.0, 1.0])), "transitions"),
    ("transitions-ragged-actions", text(at(("transitions", 1), [[0.0, 1.0, 0.0]])), "transitions"),
    ("transitions-ragged-states", text(doc(transitions=P[:2])), None),
    ("transitions-2d", text(doc(transitions=[[1.0, 0.0, 0.0]] * 3)), "transitions"),
    ("transitions-4d", text(doc(transitions=[[[[1.0, 0.0, 0.0]]] * 2] * 3)), "transitions"),
    ("transitions-next-state-count", text(doc(transitions=[[[1.0, 0.0]] * 2] * 3)), None),
    ("transitions-empty", text(doc(transitions=[])), None),
    ("transitions-string", text(doc(transitions="P")), "transitions"),
    ("transitions-object", text(doc(transitions={"0": SQUARE})), "transitions"),
    ("policies-empty", text(doc(policies={})), "policies"),
    ("policies-list", text(doc(policies=[EXPERT])), "policies"),
    ("policy-string", text(at(("policies", "left", 0, 0), "1.0")), "policies.left"),
    ("policy-boolean", text(at(("policies", "left", 1), [True, False])), "policies.left"),
    ("policy-null", text(at(("policies", "left", 1, 0), None)), "policies.left"),
    ("policy-NaN", raw(json.dumps(at(("policies", "left", 1, 0), math.nan))), "policies.left"),
    ("policy-Infinity", raw(json.dumps(at(("policies", "left", 1, 0), math.inf))), "policies.left"),
    ("policy-negative", text(at(("policies", "left", 0), [1.5, -0.5])), "policies.left"),
    ("policy-row-sum-0.9", text(at(("policies", "left", 0), [0.5, 0.4])), "policies.left"),
    ("policy-too-few-states", text(at(("policies", "left"), EXPERT[:2])), "policies.left"),
    ("policy-too-many-actions", text(at(("policies", "left"), [[1.0, 0.0, 0.0]] * 3)), "policies.left"),
    ("policy-ragged", text(at(("policies", "left"), [[1.0, 0.0], [1.0], [0.5, 0.5]])), "policies.left"),
    ("policy-flat", text(at(("policies", "left"), [0.5, 0.5])), "policies.left"),
    ("policy-object", text(at(("policies", "left"), {"start": [1.0, 0.0]})), "policies.left"),
    ("states-too-few", text(doc(states=["start", "left"])), "states"),
    ("states-too-many", text(doc(states=["a", "b", "c", "d"])), "states"),
    ("states-numbers", text(doc(states=[0, 1, 2])), "states"),
    ("states-duplicated", text(doc(states=["start", "left", "left"])), "states"),
    ("states-string", text(doc(states="start,left,right")), "states"),
    ("states-null-label", text(doc(states=["start", None, "right"])), "states"),
    ("actions-too-few", text(doc(actions=["go_left"])), "actions"),
    ("actions-too-many", text(doc(actions=["a", "b", "c"])), "actions"),
    ("actions-numbers", text(doc(actions=[1, 2])), "actions"),
    ("actions-duplicated", text(doc(actions=["go", "go"])), "actions"),
    ("name-number", text(doc(name=5)), "name"),
    ("name-list", text(doc(name=["two", "paths"])), "name"),
    ("unknown-top-level-key", text(doc(rewards=[0, 1])), "rewards"),
    ("unknown-top-level-key-typo", text(doc(polices={})), "polices"),
    ("missing-horizon", text(without("horizon")), "horizon"),
    ("missing-initial", text(without("initial")), "initial"),
    ("missing-transitions", text(without("transitions")), "transitions"),
    ("missing-policies", text(without("policies")), "policies"),
    ("expert-unknown", text(doc(expert="nobody")), "expert"),
    ("expert-number", text(doc(expert=0)), "expert"),
    ("expert-null", text(doc(expert=None)), "expert"),
    ("no-expert-policy", text(doc(policies={"left": VALID["policies"]["left"]})), "expert"),
    ("class-kind-unknown", text(doc(**{"class": {"kind": "stochastic-ish"}})), "class"),
    ("class-kind-number", text(doc(**{"class": {"kind": 3}})), "class.kind"),
    ("class-noise-unknown", text(doc(**{"class": {"noise": "loud"}})), "noise"),
    ("class-noise-number", text(doc(**{"class": {"noise": 1}})), "class.noise"),
    ("class-eps-2", text(doc(**{"class": {"eps": 2}})), "eps"),
    ("class-eps-negative", text(doc(**{"class": {"eps": -0.1}})), "eps"),
    ("class-eps-string", text(doc(**{"class": {"eps": "0.1"}})), "class.eps"),
    ("class-eps-true", text(doc(**{"class": {"eps": True}})), "class.eps"),
    ("class-eps-NaN", raw(json.dumps(doc(**{"class": {"eps": math.nan}}))), "eps"),
    ("class-eps-Infinity", raw(json.dumps(doc(**{"class": {"eps": math.inf}}))), "eps"),
    ("class-unknown-key", text(doc(**{"class": {"kind": "deterministic", "size": 4}})), "size"),
    ("class-not-object", text(doc(**{"class": "deterministic"})), "class"),
    ("class-fixed-outside", text(doc(**{"class": {"fixed": [7]}})), "class.fixed"),
    ("class-fixed-not-list", text(doc(**{"class": {"fixed": 0}})), "class.fixed"),
    ("class-fixed-label-unknown", text(doc(**{"class": {"fixed": ["middle"]}})), "class.fixed"),
    ("class-listed-with-fixed", text(doc(**{"class": {"kind": "listed", "fixed": [0]}})), "class.fixed"),
    ("class-listed-expert-only", text(doc(policies={"expert": EXPERT}, **{"class": {"kind": "listed"}})), "class"),
    ("modes-state-outside", text(doc(modes={"a": [[7, 0]]})), "modes.a"),
    ("modes-action-outside", text(doc(modes={"a": [[0, 5]]})), "modes.a"),
    ("modes-label-unknown", text(doc(modes={"a": [["middle", 0]]})), "modes.a"),
    ("modes-action-label-unknown", text(doc(modes={"a": [[0, "jump"]]})), "modes.a"),
    ("modes-negative-state", text(doc(modes={"a": [[-1, 0]]})), "modes.a"),
    ("modes-boolean-state", text(doc(modes={"a": [[True, 0]]})), "modes.a"),
    ("modes-not-pairs", text(doc(modes={"a": [[0]]})), "modes.a"),
    ("modes-empty", text(doc(modes={})), "modes"),
    ("modes-list", text(doc(modes=[[0, 0]])), "modes"),
    ("modes-empty-mode", text(doc(modes={"a": []})), "modes.a"),
    ("mode-scope-without-modes", text(doc(mode_scope=[[0, 0]])), "mode_scope"),
    ("mode-scope-outside", text(doc(modes=BANDIT_LIKE_MODES, mode_scope=[[9, 9]])), "mode_scope"),
    ("layout-too-big", text(doc(layout={"rows": 10, "cols": 10})), "layout"),
    ("layout-rows-zero", text(doc(layout={"rows": 0, "cols": 3})), "layout.rows"),
    ("layout-rows-string", text(doc(layout={"rows": "1", "cols": 3})), "layout.rows"),
    ("layout-rows-missing", text(doc(layout={"cols": 3})), "layout.rows"),
    ("layout-start-outside", text(doc(layout={"rows": 1, "cols": 3, "start": 9})), "layout.start"),
    ("layout-marks-bad", text(doc(layout={"rows": 1, "cols": 3, "marks": [[0]]})), "layout.marks"),
    ("layout-marks-outside", text(doc(layout={"rows": 1, "cols": 3, "marks": [[5, "T"]]})), "layout.marks"),
    ("layout-unknown-key", text(doc(layout={"rows": 1, "cols": 3, "colour": "red"})), "colour"),
    ("layout-not-object", text(doc(layout=[1, 3])), "layout"),
    ("family-kind-unknown", text(doc(family={"kind": "gaussian"})), "family.kind"),
    ("family-kind-number", text(doc(family={"kind": 7})), "family.kind"),
    ("family-unknown-key", text(doc(family={"kind": "softmax", "temperature": 2})), "temperature"),
    ("family-cosine-no-offsets", text(doc(family={"kind": "cosine_softmax", "free": [0]})), "family.offsets"),
    ("family-cosine-offsets-shape", text(doc(family={"kind": "cosine_softmax", "offsets": [[0.0]], "free": [0]})),
     "family.offsets"),
    ("family-cosine-no-free", text(doc(family={"kind": "cosine_softmax", "offsets": [[0.0, 1.0]] * 3})),
     "family.free"),
    ("family-cosine-sharpness-string", text(doc(family={"kind": "cosine_softmax", "offsets": [[0.0, 1.0]] * 3,
                                                        "free": [0], "sharpness": "2.5"})), "family.sharpness"),
    ("family-cosine-eps-2", text(doc(family={"kind": "cosine_softmax", "offsets": [[0.0, 1.0]] * 3,
                                             "free": [0], "eps": 2})), "eps"),
    ("family-cosine-noise-unknown", text(doc(family={"kind": "cosine_softmax", "offsets": [[0.0, 1.0]] * 3,
                                                     "free": [0], "noise": "loud"})), "noise"),
    ("family-not-object", text(doc(family="softmax")), "family"),
]


@pytest.mark.parametrize("content, expect", [pytest.param(c, e, id=i) for i, c, e in FILES])
def test_bad_file_occupancy(cwd: Path, content: bytes, expect: str | None) -> None:
    (cwd / "bad.json").write_bytes(content)
    check_bad(["occupancy", "--mdp", "bad.json"], cwd, expect)


#: A few files through every command that reads a problem.
FILE_COMMANDS = {
    "enumerate": ["enumerate"],
    "sweep": ["sweep", "--steps", "3"],
    "optimize": ["optimize", "--divergence", "rkl"],
    "estimate": ["estimate", "--samples", "10", "--repeats", "1"],
    "landscape": ["landscape", "--points", "16"],
    "train": ["train", "--algo", "kl-vim", "--iterations", "2"],
    "h3": ["h3", "--seeds", "1", "--iterations", "2"],
    "occupancy": ["occupancy"],
    "divergence": ["divergence", "--learner", "left"],
    "export": ["export", "--out", "new.json"],
}
FEW_FILES = {i: c for i, c, _ in FILES if i in ("utf16-bom", "horizon-1e30", "transition-NaN", "policy-row-sum-0.9",
                                                 "states-duplicated", "class-eps-2")}


@pytest.mark.parametrize("command", list(FILE_COMMANDS))
@pytest.mark.parametrize("case", list(FEW_FILES))
def test_bad_file_every_command(cwd: Path, command: str, case: str) -> None:
    (cwd / "bad.json").write_bytes(FEW_FILES[case])
    check_bad(FILE_COMMANDS[command] + ["--mdp", "bad.json"], cwd)


@pytest.mark.parametrize("command", list(FILE_COMMANDS))
def test_missing_file_and_directory_every_command(cwd: Path, command: str) -> None:
    check_bad(FILE_COMMANDS[command] + ["--mdp", "nowhere.json"], cwd, "nowhere.json")
    check_bad(FILE_COMMANDS[command] + ["--mdp", "somedir"], cwd, "somedir")


# ----------------------------------------------------------------------- flags
MDP = str(EXAMPLE)

FLAGS: list[tuple[str, list[str], str | None]] = [
    # (id, args, a substring the message must hold)
    ("no-such-command", ["nope"], "nope"),
    ("no-such-option", ["enumerate", "--env", "bandit", "--bogus"], "--bogus"),
    ("option-missing-value", ["enumerate", "--env"], "--env"),
    ("flag-given-value", ["enumerate", "--env", "bandit", "--json=3"], "--json"),
    ("env-and-mdp", ["enumerate", "--env", "bandit", "--mdp", MDP], None),
    ("env-unknown", ["enumerate", "--env", "nope"], "nope"),
    ("max-memory-text", ["--max-memory", "nope", "enumerate", "--env", "bandit"], "max-memory"),
    ("max-memory-negative", ["--max-memory", "-5", "enumerate", "--env", "bandit"], "max-memory"),
    ("max-memory-zero", ["--max-memory", "0", "enumerate", "--env", "bandit"], "max-memory"),
    ("max-memory-nan", ["--max-memory", "nan", "enumerate", "--env", "bandit"], "max-memory"),
    ("max-memory-after-the-command", ["enumerate", "--env", "bandit", "--max-memory", "1GB"], "--max-memory"),
    ("env-empty", ["enumerate", "--env", ""], "env"),
    # enumerate
    ("enumerate-level-nope", ["enumerate", "--env", "bandit", "--level", "nope"], "level"),
    ("enumerate-divergence-empty", ["enumerate", "--env", "bandit", "--divergence", ""], "divergence"),
    ("enumerate-divergence-double-comma", ["enumerate", "--env", "bandit", "--divergence", "kl,,rkl"], "divergence"),
    ("enumerate-divergence-trailing-comma", ["enumerate", "--env", "bandit", "--divergence", "kl,"], "divergence"),
    ("enumerate-divergence-comma", ["enumerate", "--env", "bandit", "--divergence", ","], "divergence"),
    ("enumerate-divergence-alpha-empty", ["enumerate", "--env", "bandit", "--divergence", "alpha="], "divergence"),
    ("enumerate-divergence-alpha-x", ["enumerate", "--env", "bandit", "--divergence", "alpha=x"], "divergence"),
    ("enumerate-divergence-alpha-1", ["enumerate", "--env", "bandit", "--divergence", "alpha=1"], "divergence"),
    ("enumerate-divergence-alpha-0", ["enumerate", "--env", "bandit", "--divergence", "alpha=0"], "divergence"),
    ("enumerate-divergence-alpha-nan", ["enumerate", "--env", "bandit", "--divergence", "alpha=nan"], "divergence"),
    ("enumerate-divergence-alpha-inf", ["enumerate", "--env", "bandit", "--divergence", "alpha=inf"], "divergence"),
    ("enumerate-divergence-js-weighted-1.5", ["enumerate", "--env", "bandit", "--divergence", "js_weighted=1.5"],
     "divergence"),
    ("enumerate-divergence-kl-param", ["enumerate", "--env", "bandit", "--divergence", "kl=2"], "divergence"),
    ("enumerate-divergence-unknown", ["enumerate", "--env", "bandit", "--divergence", "kl,nope"], "nope"),
    ("enumerate-top-0", ["enumerate", "--env", "bandit", "--top", "0"], "top"),
    ("enumerate-top-negative", ["enumerate", "--env", "bandit", "--top", "-3"], "top"),
    ("enumerate-top-text", ["enumerate", "--env", "bandit", "--top", "x"], "'x'"),
    ("enumerate-trajectory-limit-negative", ["enumerate", "--env", "bandit", "--trajectory-limit", "-5"],
     "trajectory_limit"),
    ("enumerate-trajectory-limit-0", ["enumerate", "--env", "bandit", "--trajectory-limit", "0"], "trajectory_limit"),
    ("enumerate-noise-loud", ["enumerate", "--env", "bandit", "--noise", "loud"], "noise"),
    ("enumerate-eps-2", ["enumerate", "--env", "bandit", "--eps", "2"], "eps"),
    ("enumerate-eps-negative", ["enumerate", "--env", "bandit", "--eps", "-0.1"], "eps"),
    ("enumerate-eps-nan", ["enumerate", "--env", "bandit", "--eps", "nan"], "eps"),
    ("enumerate-eps-inf", ["enumerate", "--env", "bandit", "--eps", "inf"], "eps"),
    ("enumerate-eps-text", ["enumerate", "--env", "bandit", "--eps", "half"], "'half'"),
    ("enumerate-gridworld-eps-2", ["enumerate", "--env", "gridworld", "--eps", "2"], "eps"),
    ("enumerate-eps2-bandit", ["enumerate", "--env", "bandit", "--eps2", "0.1"], "eps2"),
    ("enumerate-horizon-bandit", ["enumerate", "--env", "bandit", "--horizon", "3"], "horizon"),
    ("enumerate-rows-bandit", ["enumerate", "--env", "bandit", "--rows", "3"], "rows"),
    ("enumerate-env-arg-bandit", ["enumerate", "--env", "bandit", "--env-arg", "is_slippery=false"], "env_arg"),
    ("enumerate-gamma-bandit", ["enumerate", "--env", "bandit", "--gamma", "0.9"], "gamma"),
    ("enumerate-expert-bandit", ["enumerate", "--env", "bandit", "--expert", "optimal"], "expert"),
    ("enumerate-gridworld-horizon-0", ["enumerate", "--env", "gridworld", "--horizon", "0"], "horizon"),
    ("enumerate-gridworld-horizon-huge", ["enumerate", "--env", "gridworld", "--horizon", str(10**30)], "horizon"),
    ("enumerate-gridworld-eps2-2", ["enumerate", "--env", "gridworld", "--eps2", "2"], "eps2"),
    ("enumerate-gridworld-transition-noise", ["enumerate", "--env", "gridworld", "--transition-noise", "wobbly"],
     "transition"),
    ("enumerate-gridworld-start-outside", ["enumerate", "--env", "gridworld", "--start", "7,7"], "start"),
    ("enumerate-gridworld-start-malformed", ["enumerate", "--env", "gridworld", "--start", "a,b"], "start"),
    ("enumerate-gridworld-start-one-number", ["enumerate", "--env", "gridworld", "--start", "2"], "start"),
    ("enumerate-gridworld-terminal-is-start", ["enumerate", "--env", "gridworld", "--terminal", "2,1"], None),
    ("enumerate-gridworld-rows-1", ["enumerate", "--env", "gridworld", "--rows", "1"], "rows"),
    ("enumerate-gridworld-rows-huge", ["enumerate", "--env", "gridworld", "--rows", "100000"], "rows"),
    ("enumerate-gridworld-obstacle-outside", ["enumerate", "--env", "gridworld", "--obstacle", "9,9"], "obstacle"),
    ("enumerate-gridworld-obstacle-on-start", ["enumerate", "--env", "gridworld", "--obstacle", "2,1"], None),
    ("enumerate-mdp-eps2", ["enumerate", "--mdp", MDP, "--eps2", "0.1"], "eps2"),
    ("enumerate-mdp-horizon", ["enumerate", "--mdp", MDP, "--horizon", "3"], "horizon"),
    ("enumerate-mdp-eps-2", ["enumerate", "--mdp", MDP, "--eps", "2"], "eps"),
    ("enumerate-mdp-noise-loud", ["enumerate", "--mdp", MDP, "--noise", "loud"], "noise"),
    # sweep
    ("sweep-steps-0", ["sweep", "--env", "bandit", "--steps", "0"], "steps"),
    ("sweep-steps-negative", ["sweep", "--env", "bandit", "--steps", "-4"], "steps"),
    ("sweep-steps-huge", ["sweep", "--env", "bandit", "--steps", str(10**12)], "steps"),
    ("sweep-steps-float", ["sweep", "--env", "bandit", "--steps", "1.5"], "'1.5'"),
    ("sweep-eps-from-after-to", ["sweep", "--env", "bandit", "--eps-from", "0.4", "--eps-to", "0.1"], "eps_from"),
    ("sweep-eps-from-nan", ["sweep", "--env", "bandit", "--eps-from", "nan"], "eps_from"),
    ("sweep-eps-to-0.9", ["sweep", "--env", "bandit", "--eps-to", "0.9"], "eps_to"),
    ("sweep-eps-from-negative", ["sweep", "--env", "bandit", "--eps-from", "-0.1"], "eps_from"),
    ("sweep-eps-not-an-option", ["sweep", "--env", "bandit", "--eps", "0.1"], "--eps"),
    ("sweep-eps2-bandit", ["sweep", "--env", "bandit", "--eps2", "0.1"], "eps2"),
    ("sweep-divergence-empty", ["sweep", "--env", "bandit", "--divergence", ""], "divergence"),
    ("sweep-level-nope", ["sweep", "--env", "bandit", "--level", "nope"], "level"),
    # optimize
    ("optimize-divergence-missing", ["optimize", "--env", "bandit"], "--divergence"),
    ("optimize-divergence-js", ["optimize", "--env", "bandit", "--divergence", "js", "--level", "trajectory"],
     "divergence"),
    ("optimize-level-nope", ["optimize", "--env", "bandit", "--divergence", "kl", "--level", "nope"], "level"),
    ("optimize-time-limit-nan", ["optimize", "--env", "bandit", "--divergence", "kl", "--time-limit", "nan"],
     "time_limit"),
    ("optimize-divergence-empty", ["optimize", "--env", "bandit", "--divergence", ""], "divergence"),
    ("optimize-class-nope", ["optimize", "--env", "bandit", "--divergence", "kl", "--class", "nope"], "class"),
    ("optimize-max-nodes-0", ["optimize", "--env", "bandit", "--divergence", "kl", "--max-nodes", "0"], "max_nodes"),
    ("optimize-max-nodes-negative", ["optimize", "--env", "gridworld", "--divergence", "rkl", "--max-nodes", "-3"],
     "max_nodes"),
    ("optimize-noise-loud", ["optimize", "--env", "gridworld", "--divergence", "rkl", "--noise", "loud"], "noise"),
    # estimate
    ("estimate-samples-0", ["estimate", "--env", "bandit", "--samples", "0"], "samples"),
    ("estimate-samples-negative", ["estimate", "--env", "bandit", "--samples", "-10"], "samples"),
    ("estimate-repeats-0", ["estimate", "--env", "bandit", "--repeats", "0"], "repeats"),
    ("estimate-estimator-nope", ["estimate", "--env", "bandit", "--estimator", "nope"], "estimator"),
    ("estimate-mode-nope", ["estimate", "--env", "bandit", "--mode", "nope"], "mode"),
    ("estimate-seed-negative", ["estimate", "--env", "bandit", "--seed", "-1"], "seed"),
    ("estimate-seed-float", ["estimate", "--env", "bandit", "--seed", "1e30"], "'1e30'"),
    ("estimate-max-policies-0", ["estimate", "--env", "bandit", "--max-policies", "0"], "max_policies"),
    ("estimate-divergence-double-comma", ["estimate", "--env", "bandit", "--divergence", "kl,,rkl"], "divergence"),
    ("estimate-divergence-alpha-empty", ["estimate", "--env", "bandit", "--divergence", "alpha="], "divergence"),
    # landscape
    ("landscape-points-3", ["landscape", "--env", "bandit", "--points", "3"], "points"),
    ("landscape-points-0", ["landscape", "--env", "bandit", "--points", "0"], "points"),
    ("landscape-points-huge", ["landscape", "--env", "bandit", "--points", str(10**9)], "points"),
    ("landscape-mapping-abd", ["landscape", "--env", "bandit", "--mapping", "abd"], "mapping"),
    ("landscape-mapping-gridworld", ["landscape", "--env", "gridworld", "--mapping", "acb"], "mapping"),
    ("landscape-mapping-file", ["landscape", "--mdp", MDP, "--mapping", "acb"], "mapping"),
    ("landscape-level-nope", ["landscape", "--env", "bandit", "--level", "nope"], "level"),
    ("landscape-divergence-alpha-x", ["landscape", "--env", "bandit", "--divergence", "alpha=x"], "divergence"),
    # train
    ("train-algo-missing", ["train", "--env", "bandit"], "--algo"),
    ("train-algo-nope", ["train", "--env", "bandit", "--algo", "nope"], "algo"),
    ("train-iterations-0", ["train", "--env", "bandit", "--algo", "kl-vim", "--iterations", "0"], "iterations"),
    ("train-samples-0", ["train", "--env", "bandit", "--algo", "kl-vim", "--samples", "0"], "samples"),
    ("train-seed-negative", ["train", "--env", "bandit", "--algo", "kl-vim", "--seed", "-1"], "seed"),
    ("train-init-nan", ["train", "--env", "bandit", "--algo", "kl-vim", "--init", "nan"], "init"),
    ("train-init-inf", ["train", "--env", "bandit", "--algo", "kl-vim", "--init", "inf"], "init"),
    ("train-exact-dre", ["train", "--env", "bandit", "--algo", "dre", "--exact"], "exact"),
    ("train-mapping-gridworld", ["train", "--env", "gridworld", "--algo", "kl-vim", "--mapping", "acb"], "mapping"),
    ("train-mapping-abd", ["train", "--env", "bandit", "--algo", "kl-vim", "--mapping", "abd"], "mapping"),
    # h3
    ("h3-algos-empty", ["h3", "--env", "bandit", "--algos", ""], "algos"),
    ("h3-algos-double-comma", ["h3", "--env", "bandit", "--algos", "kl-vim,,rkl-vim"], "algos"),
    ("h3-algos-unknown", ["h3", "--env", "bandit", "--algos", "kl-vim,nope"], "nope"),
    ("h3-seeds-0", ["h3", "--env", "bandit", "--seeds", "0"], "seeds"),
    ("h3-iterations-0", ["h3", "--env", "bandit", "--iterations", "0"], "iterations"),
    ("h3-mapping-gridworld", ["h3", "--env", "gridworld", "--mapping", "acb"], "mapping"),
    ("h3-mapping-abd", ["h3", "--env", "bandit", "--mapping", "abd"], "mapping"),
    # occupancy
    ("occupancy-policy-unknown", ["occupancy", "--env", "bandit", "--policy", "nope"], "nope"),
    ("occupancy-policy-empty", ["occupancy", "--env", "bandit", "--policy", ""], "policy"),
    ("occupancy-mdp-policy-unknown", ["occupancy", "--mdp", MDP, "--policy", "right"], "right"),
    ("occupancy-gridworld-policy-malformed", ["occupancy", "--env", "gridworld", "--policy", "UUU/UUU"], "UUU/UUU"),
    # divergence
    ("divergence-learner-missing", ["divergence", "--env", "bandit"], "--learner"),
    ("divergence-learner-unknown", ["divergence", "--env", "bandit", "--learner", "nope"], "nope"),
    ("divergence-expert-unknown", ["divergence", "--env", "bandit", "--learner", "A", "--expert-policy", "nope"],
     "nope"),
    ("divergence-trajectory-limit-negative", ["divergence", "--env", "bandit", "--learner", "A",
                                              "--trajectory-limit", "-5"], "trajectory_limit"),
    ("divergence-trajectory-limit-0", ["divergence", "--env", "bandit", "--learner", "A", "--trajectory-limit", "0"],
     "trajectory_limit"),
    ("divergence-mc-samples-0", ["divergence", "--env", "bandit", "--learner", "A", "--mc-samples", "0"],
     "mc_samples"),
    ("divergence-seed-negative", ["divergence", "--env", "bandit", "--learner", "A", "--seed", "-1"], "seed"),
    ("divergence-divergence-empty", ["divergence", "--env", "bandit", "--learner", "A", "--divergence", ""],
     "divergence"),
    ("divergence-divergence-alpha-empty", ["divergence", "--env", "bandit", "--learner", "A", "--divergence",
                                           "alpha="], "divergence"),
    ("divergence-mdp-learner-unknown", ["divergence", "--mdp", MDP, "--learner", "nobody"], "nobody"),
    # export
    ("export-out-missing", ["export", "--env", "bandit"], "--out"),
    ("export-out-existing-file", ["export", "--env", "bandit", "--out", "existing.txt"], "existing.txt"),
    ("export-out-directory", ["export", "--env", "bandit", "--out", "somedir"], "somedir"),
    ("export-out-missing-folder", ["export", "--env", "bandit", "--out", "nofolder/x.json"], "nofolder"),
    ("export-out-under-a-file", ["export", "--env", "bandit", "--out", "existing.txt/x.json"], "not a folder"),
    ("export-eps-2", ["export", "--env", "bandit", "--eps", "2", "--out", "new.json"], "eps"),
    ("export-env-unknown", ["export", "--env", "nope", "--out", "new.json"], "nope"),
    # reproduce
    ("reproduce-out-existing-file", ["reproduce", "--out", "existing.txt"], "existing.txt"),
    ("reproduce-quick-out-existing-file", ["reproduce", "--quick", "--out", "existing.txt"], "existing.txt"),
    ("reproduce-out-under-a-file", ["reproduce", "--quick", "--out", "existing.txt/figs"], "existing.txt"),
    ("reproduce-seed-negative", ["reproduce", "--seed", "-1"], "seed"),
    ("reproduce-quick-seed-negative", ["reproduce", "--quick", "--seed", "-1"], "seed"),
    ("reproduce-seed-text", ["reproduce", "--seed", "zero"], "'zero'"),
    ("reproduce-mujoco-runs-missing", ["reproduce", "--quick", "--mujoco-runs", "no/such/dir"], "mujoco_runs"),
    ("reproduce-mujoco-runs-a-file", ["reproduce", "--quick", "--mujoco-runs", "existing.txt"], "mujoco_runs"),
    ("reproduce-mujoco-runs-empty-dir", ["reproduce", "--quick", "--mujoco-runs", "somedir"], "mujoco_runs"),
    ("reproduce-unknown-option", ["reproduce", "--fast"], "--fast"),
    # check
    ("check-out-existing-file", ["check", "--claim", "log-sum", "--cases", "1", "--out", "existing.txt"],
     "existing.txt"),
    ("check-out-existing-file-all-claims", ["check", "--out", "existing.txt"], "existing.txt"),
    ("check-out-under-a-file", ["check", "--claim", "gap-identity", "--cases", "2", "--out", "existing.txt/cx"],
     "existing.txt"),
    ("check-seed-negative", ["check", "--claim", "log-sum", "--cases", "1", "--seed", "-1"], "seed"),
    ("check-seed-negative-all-claims", ["check", "--seed", "-1"], "seed"),
    ("check-cases-0", ["check", "--cases", "0"], "cases"),
    ("check-cases-negative", ["check", "--cases", "-5"], "cases"),
    ("check-cases-huge", ["check", "--cases", str(10**12)], "cases"),
    ("check-claim-unknown", ["check", "--claim", "nope"], "nope"),
    ("check-claim-unknown-second", ["check", "--claim", "log-sum", "--claim", "nope"], "nope"),
    # mujoco (the command line, not the training: each of these fails before any work)
    ("mujoco-no-such-subcommand", ["mujoco", "fly"], "fly"),
    ("mujoco-expert-env-missing", ["mujoco", "expert", "--timesteps", "10", "--out", "x"], "--env"),
    ("mujoco-expert-timesteps-0", ["mujoco", "expert", "--env", "Hopper-v5", "--timesteps", "0", "--out", "x"],
     "timesteps"),
    ("mujoco-expert-timesteps-text", ["mujoco", "expert", "--env", "Hopper-v5", "--timesteps", "many", "--out", "x"],
     "'many'"),
    ("mujoco-train-divergence-unknown", ["mujoco", "train", "--env", "Hopper-v5", "--divergence", "nope", "--demos",
                                         "d.npz", "--timesteps", "10", "--out", "x"], "nope"),
    ("mujoco-train-divergence-empty", ["mujoco", "train", "--env", "Hopper-v5", "--divergence", "", "--demos",
                                       "d.npz", "--timesteps", "10", "--out", "x"], "divergence"),
    ("mujoco-train-demos-missing", ["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos",
                                    "nowhere.npz", "--timesteps", "10", "--out", "x"], "demos"),
    ("mujoco-train-device-tpu", ["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos",
                                 "d.npz", "--timesteps", "10", "--out", "x", "--device", "tpu"], "device"),
    ("mujoco-expert-seed-negative", ["mujoco", "expert", "--env", "Reacher-v5", "--timesteps", "10", "--out", "x",
                                     "--seed", "-1"], "--seed"),
    ("mujoco-train-seed-negative", ["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos",
                                    "d.npz", "--timesteps", "10", "--out", "x", "--seed", "-1"], "--seed"),
    ("mujoco-train-alpha-2", ["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos",
                              "d.npz", "--timesteps", "10", "--out", "x", "--alpha", "2"], "--alpha"),
    ("mujoco-train-alpha-nan", ["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos",
                                "d.npz", "--timesteps", "10", "--out", "x", "--alpha", "nan"], "--alpha"),
    ("mujoco-train-alpha-negative", ["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos",
                                     "d.npz", "--timesteps", "10", "--out", "x", "--alpha", "-0.5"], "--alpha"),
    ("mujoco-train-demos-a-directory", ["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos",
                                        "somedir", "--timesteps", "10", "--out", "x"], "demos"),
    ("mujoco-train-timesteps-0", ["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos",
                                  "d.npz", "--timesteps", "0", "--out", "x"], "timesteps"),
    ("mujoco-plot-runs-missing", ["mujoco", "plot"], "runs"),
    ("mujoco-plot-no-runs-flag", ["mujoco", "plot", str(RUNS / "hopper-rkl")], "runs"),
    ("mujoco-plot-run-nowhere", ["mujoco", "plot", "--runs", "no/such/run"], "no/such/run"),
    ("mujoco-plot-second-run-nowhere", ["mujoco", "plot", "--runs", str(RUNS / "hopper-rkl"), "no/such/run"],
     "no/such/run"),
    ("mujoco-plot-run-not-a-run", ["mujoco", "plot", "--runs", "somedir"], "somedir"),
    ("mujoco-plot-out-suffix", ["mujoco", "plot", "--runs", str(RUNS / "hopper-rkl"), "--out", "fig.txt"], "out"),
    ("mujoco-plot-out-under-a-file", ["mujoco", "plot", "--runs", str(RUNS / "hopper-rkl"), "--out",
                                      "existing.txt/fig.png"], "existing.txt"),
    ("mujoco-plot-out-a-directory", ["mujoco", "plot", "--runs", str(RUNS / "hopper-rkl"), "--out", "somedir.png"],
     None),
    ("mujoco-ablation-baseline-missing", ["mujoco", "ablation", "--results", "somedir"], "--baseline"),
    ("mujoco-ablation-results-nowhere", ["mujoco", "ablation", "--results", "no/such/dir", "--baseline", "somedir"],
     "results"),
    ("mujoco-ablation-baseline-a-file", ["mujoco", "ablation", "--results", "somedir", "--baseline",
                                         "existing.txt"], "baseline"),
    ("mujoco-ablation-seed-negative", ["mujoco", "ablation", "--results", "somedir", "--baseline", "somedir",
                                       "--seed", "-1"], "seed"),
]


@pytest.mark.parametrize("args, expect", [pytest.param(a, e, id=i) for i, a, e in FLAGS])
def test_bad_flags(cwd: Path, args: list[str], expect: str | None) -> None:
    if args[0] == "mujoco" and args[1:2] == ["plot"]:
        if not RUNS.is_dir():
            pytest.skip("no logged runs")
        (cwd / "somedir.png").mkdir()
    if args[0] == "mujoco" and args[1:2] == ["train"]:
        import numpy as np

        np.savez(cwd / "d.npz", observations=np.zeros((4, 11), np.float32), actions=np.zeros((4, 3), np.float32))
    check_bad(args, cwd, expect)


def test_existing_out_file_is_left_unchanged(cwd: Path) -> None:
    """check, reproduce and export refuse an existing --out file before any work, leaving it as it was."""
    for args in (["check", "--out", "existing.txt"], ["reproduce", "--out", "existing.txt"],
                 ["reproduce", "--quick", "--out", "existing.txt"], ["export", "--env", "gridworld", "--out",
                                                                     "existing.txt"]):
        check_bad(args, cwd, "existing.txt")
        assert (cwd / "existing.txt").read_text() == "keep me\n"


# ------------------------------------------------------------ gymnasium problems
GYM: list[tuple[str, list[str], str | None]] = [
    ("gym-unknown-id", ["enumerate", "--env", "FrozenLake-v99", "--horizon", "3"], "FrozenLake-v99"),
    ("gym-unknown-name", ["occupancy", "--env", "NoSuchEnv-v0", "--horizon", "3"], "NoSuchEnv-v0"),
    ("gym-horizon-missing", ["occupancy", "--env", "FrozenLake-v1"], "horizon"),
    ("gym-horizon-0", ["occupancy", "--env", "FrozenLake-v1", "--horizon", "0"], "horizon"),
    ("gym-horizon-huge", ["occupancy", "--env", "FrozenLake-v1", "--horizon", str(10**30)], "horizon"),
    ("gym-env-arg-no-equals", ["occupancy", "--env", "FrozenLake-v1", "--horizon", "3", "--env-arg",
                               "is_slippery"], "env-arg"),
    ("gym-env-arg-empty-key", ["occupancy", "--env", "FrozenLake-v1", "--horizon", "3", "--env-arg", "=1"],
     "env-arg"),
    ("gym-env-arg-empty", ["occupancy", "--env", "FrozenLake-v1", "--horizon", "3", "--env-arg", ""], "env-arg"),
    ("gym-env-arg-unknown-key", ["occupancy", "--env", "FrozenLake-v1", "--horizon", "3", "--env-arg",
                                 "wobble=1"], "wobble"),
    ("gym-env-arg-bad-map", ["occupancy", "--env", "FrozenLake-v1", "--horizon", "3", "--env-arg",
                             "map_name=99x99"], "99x99"),
    ("gym-expert-nope", ["occupancy", "--env", "FrozenLake-v1", "--horizon", "3", "--expert", "nope"], "expert"),
    ("gym-gamma-2", ["occupancy", "--env", "FrozenLake-v1", "--horizon", "3", "--gamma", "2"], "gamma"),
    ("gym-gamma-nan", ["occupancy", "--env", "FrozenLake-v1", "--horizon", "3", "--gamma", "nan"], "gamma"),
    ("gym-eps-2", ["occupancy", "--env", "FrozenLake-v1", "--horizon", "3", "--eps", "2"], "eps"),
    ("gym-eps2", ["occupancy", "--env", "FrozenLake-v1", "--horizon", "3", "--eps2", "0.1"], "eps2"),
    ("gym-rows", ["occupancy", "--env", "FrozenLake-v1", "--horizon", "3", "--rows", "3"], "rows"),
    ("gym-mapping", ["landscape", "--env", "FrozenLake-v1", "--horizon", "3", "--mapping", "acb"], "mapping"),
    ("gym-not-toy-text", ["occupancy", "--env", "CartPole-v1", "--horizon", "3"], "CartPole-v1"),
    ("gym-policy-unknown", ["occupancy", "--env", "FrozenLake-v1", "--horizon", "3", "--policy", "nope"], "nope"),
    ("gym-export-existing", ["export", "--env", "FrozenLake-v1", "--horizon", "3", "--out", "existing.txt"],
     "existing.txt"),
    ("mujoco-expert-unknown-id", ["mujoco", "expert", "--env", "Nope-v0", "--timesteps", "10", "--out", "x"],
     "Nope-v0"),
    ("mujoco-train-unknown-id", ["mujoco", "train", "--env", "Nope-v0", "--divergence", "rkl", "--demos", "d.npz",
                                 "--timesteps", "10", "--out", "x"], "Nope-v0"),
]


@pytest.mark.parametrize("args, expect", [pytest.param(a, e, id=i) for i, a, e in GYM])
def test_bad_gymnasium_input(cwd: Path, args: list[str], expect: str | None) -> None:
    pytest.importorskip("gymnasium")
    if args[0] == "mujoco":
        import numpy as np

        np.savez(cwd / "d.npz", observations=np.zeros((4, 11), np.float32), actions=np.zeros((4, 3), np.float32))
    check_bad(args, cwd, expect)


#: Cases that reach tabular_fdiv/deep.py (torch imported).  ``True``: a known failure whose fix lies
#: there (not in this battery's files), strict so that a fix shows.
DEEP_CASES: list[tuple[str, list[str], str | None, bool]] = [
    ("mujoco-train-demos-not-npz", ["mujoco", "train", "--env", "Reacher-v5", "--divergence", "rkl", "--demos",
                                    "existing.txt", "--timesteps", "10", "--out", "x"], "demos", False),
    # shapes are checked after `out` is created: the folder x is left behind
    ("mujoco-train-demos-wrong-shape", ["mujoco", "train", "--env", "Reacher-v5", "--divergence", "rkl", "--demos",
                                        "hopper.npz", "--timesteps", "10", "--out", "x"], "demos", True),
    # np.load raises EOFError, which click turns into "Abort" (exit 1, a blank line first)
    ("mujoco-train-demos-empty-file", ["mujoco", "train", "--env", "Reacher-v5", "--divergence", "rkl", "--demos",
                                       "empty.npz", "--timesteps", "10", "--out", "x"], "demos", True),
]


@pytest.mark.parametrize("args, expect", [
    pytest.param(a, e, id=i) for i, a, e, _ in DEEP_CASES])
def test_bad_mujoco_input_in_deep(cwd: Path, args: list[str], expect: str | None) -> None:
    pytest.importorskip("gymnasium")
    pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    import numpy as np

    import tabular_fdiv.mujoco.training  # noqa: F401  (seconds, once: not part of any case's time)

    np.savez(cwd / "reacher.npz", observations=np.zeros((4, 10), np.float32), actions=np.zeros((4, 2), np.float32))
    np.savez(cwd / "hopper.npz", observations=np.zeros((4, 11), np.float32), actions=np.zeros((4, 3), np.float32))
    (cwd / "empty.npz").write_bytes(b"")
    check_bad(args, cwd, expect)


# ----------------------------------------------------- malformed logged MuJoCo runs
def _run_dir(root: Path, config: bytes, progress: bytes) -> Path:
    root.mkdir()
    (root / "config.json").write_bytes(config)
    (root / "progress.csv").write_bytes(progress)
    return root


GOOD_CONFIG = json.dumps({"env": "Hopper-v5", "divergence": "rkl", "alpha": 0.2, "seed": 0, "timesteps": 10}).encode()
GOOD_PROGRESS = b"steps,mean_true_return,discriminator_objective,divergence_estimate\n1,2.0,0.1,0.2\n"
RUN_LOGS: list[tuple[str, bytes, bytes]] = [
    ("config-not-json", b"{", GOOD_PROGRESS),
    ("config-binary", bytes(range(256)), GOOD_PROGRESS),
    ("config-a-list", b"[1, 2]", GOOD_PROGRESS),
    ("config-no-env", json.dumps({"divergence": "rkl", "timesteps": 10}).encode(), GOOD_PROGRESS),
    ("progress-no-columns", GOOD_CONFIG, b"a,b\n1,2\n"),
    ("progress-text-value", GOOD_CONFIG, GOOD_PROGRESS.replace(b"2.0", b"two")),
    ("progress-binary", GOOD_CONFIG, bytes(range(256))),
    ("progress-header-only", GOOD_CONFIG, GOOD_PROGRESS.split(b"\n")[0] + b"\n"),
]


@pytest.mark.parametrize("config, progress", [pytest.param(c, p, id=i) for i, c, p in RUN_LOGS])
def test_bad_run_logs_reproduce(cwd: Path, config: bytes, progress: bytes) -> None:
    _run_dir(cwd / "runs", config, progress)
    check_bad(["reproduce", "--quick", "--mujoco-runs", "runs"], cwd, "runs")


@pytest.mark.parametrize("sibling, config", [
    ("alpha0", GOOD_CONFIG),  # an ablation at the baseline's own alpha
    ("alpha0",
     json.dumps({"env": "Hopper-v5", "divergence": "rkl", "alpha": None, "seed": 0, "timesteps": 10}).encode()),
    ("raw", json.dumps({"env": "Hopper-v5", "divergence": "rkl", "alpha": 0.2, "seed": 0, "timesteps": 10,
                        "imitation_scale": "raw"}).encode()),  # one good run, then a malformed one
])
def test_bad_sibling_logs_reproduce(cwd: Path, sibling: str, config: bytes) -> None:
    """The raw/ and alpha0/ siblings the claims read are checked before the experiments too."""
    (cwd / "sweep").mkdir()
    _run_dir(cwd / "sweep" / "main", GOOD_CONFIG, GOOD_PROGRESS)
    _run_dir(cwd / "sweep" / sibling, config, GOOD_PROGRESS)
    if sibling == "raw":
        _run_dir(cwd / "sweep" / sibling / "second", config, b"a,b\n1,2\n")
    check_bad(["reproduce", "--quick", "--mujoco-runs", "sweep/main"], cwd, "mujoco_runs")


@pytest.mark.parametrize("config, progress", [
    pytest.param(c, p, id=i) for i, c, p in RUN_LOGS])
def test_bad_run_logs_plot(cwd: Path, config: bytes, progress: bytes) -> None:
    _run_dir(cwd / "run", config, progress)
    check_bad(["mujoco", "plot", "--runs", "run", "--out", "fig.png"], cwd, "run")


# --------------------------------------------------------- hypothesis: mutated files
def _leaf_paths(x: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path into the document (objects and arrays), the root excluded."""
    out = []
    if isinstance(x, dict):
        for k, v in x.items():
            out.append(prefix + (k,))
            out.extend(_leaf_paths(v, prefix + (k,)))
    elif isinstance(x, list):
        for i, v in enumerate(x):
            out.append(prefix + (i,))
            out.extend(_leaf_paths(v, prefix + (i,)))
    return out


PATHS = _leaf_paths(VALID)
ODD_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-3, 10**6 + 2), st.sampled_from([10**30, -1, 0, 2, 7]),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(["", "0.5", "expert", "NaN", "x" * 300]),
    st.just([]), st.just({}), st.lists(st.floats(0, 1), max_size=4), st.just([[[[[[[[[1.0]]]]]]]]]),
    st.just({"kind": "nope"}), st.just([[0, 0]]))
EXTRA_KEYS = st.sampled_from(["class", "modes", "mode_scope", "layout", "family", "expert", "extra", "states",
                              "actions", "name"])


@st.composite
def mutated_documents(draw: Callable[..., Any]) -> bytes:
    d = copy.deepcopy(VALID)
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["replace", "drop", "add", "wrap", "truncate", "duplicate"]))
        path = draw(st.sampled_from(PATHS))
        parent: Any = d
        try:
            for k in path[:-1]:
                parent = parent[k]
            key = path[-1]
            if kind == "replace":
                parent[key] = draw(ODD_VALUES)
            elif kind == "drop":
                del parent[key]
            elif kind == "add":
                d[draw(EXTRA_KEYS)] = draw(ODD_VALUES)
            elif kind == "wrap":
                parent[key] = [parent[key]]
            elif kind == "truncate" and isinstance(parent[key], list):
                parent[key] = parent[key][:-1]
            elif kind == "duplicate" and isinstance(parent[key], list) and parent[key]:
                parent[key] = parent[key] + parent[key][-1:]
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed the path: try the next one
    out = json.dumps(d).encode()
    if draw(st.booleans()) and draw(st.integers(0, 9)) == 0:
        out = out[: draw(st.integers(0, len(out)))]  # cut the text itself
    return out


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                  HealthCheck.too_slow])
@given(content=mutated_documents())
def test_mutated_files_are_valid_or_one_line_errors(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "mutated.json"
    path.write_bytes(content)
    for command in (["occupancy", "--json"], ["enumerate", "--json"]):
        before = _snapshot(tmp_path)
        res, seconds = invoke(command + ["--mdp", str(path)])
        assert "Traceback" not in res.output, res.output
        event(f"{command[0]}: exit {res.exit_code}")
        if res.exit_code == 0:
            json.loads(res.stdout)
            assert seconds < 10 * LIMIT_S
        else:
            assert_one_line_error(res, seconds, before, _snapshot(tmp_path))


# ------------------------------------------------- examples/mujoco_runs.sh parses
def _script_commands() -> list[list[str]]:
    """Every ``fdiv ...`` command of the script, continuation lines joined, variables given sample values."""
    script = (ROOT / "examples" / "mujoco_runs.sh").read_text().replace("\\\n", " ")
    values = {"out": "runs", "steps": "500000", "expert": "1000000", "s": "main",
              "tasks": "Hopper-v5,HalfCheetah-v5,Walker2d-v5,Ant-v5,Humanoid-v5,Reacher-v5",
              "two": "Hopper-v5,HalfCheetah-v5", "ablation": "Reacher-v5,Hopper-v5,HalfCheetah-v5"}
    common = "--divergences rkl,js --seeds 0,1,2 --timesteps $steps --expert-timesteps $expert"
    commands = []
    for line in script.splitlines():
        line = line.strip()
        if not line.startswith("fdiv "):
            continue
        line = re.split(r"\s(?:\d?>|&)", line)[0]  # the command, without redirections and '&'
        line = line.replace('"${common[@]}"', common)
        line = re.sub(r"\$\{?(\w+)\}?", lambda m: values[m.group(1)], line)
        commands.append(shlex.split(line)[1:])
    return commands


def test_mujoco_runs_script_command_lines_parse() -> None:
    """Each command line of examples/mujoco_runs.sh parses with the app (types, required options, extra
    arguments) without running: click's make_context does all of the parsing and none of the work."""
    commands = _script_commands()
    assert [c[:2] for c in commands] == [["mujoco", "sweep"]] * 3 + [["mujoco", "plot"], ["mujoco", "compare"],
                                                                     ["mujoco", "ablation"]]
    group = typer.main.get_command(app)
    for args in commands:
        ctx = group.make_context("fdiv", list(args), resilient_parsing=False)
        name, sub, rest = group.resolve_command(ctx, list(args))
        mctx = sub.make_context(name, rest, parent=ctx)
        sname, leaf, leaf_args = sub.resolve_command(mctx, rest)
        params = leaf.make_context(sname, leaf_args, parent=mctx).params
        if sname == "sweep":
            assert params["timesteps"] == 500000 and str(params["out"]).startswith("runs/")
        elif sname == "ablation":
            assert (str(params["results"]), str(params["baseline"])) == ("runs/alpha0", "runs/main")
        else:
            assert str(params["results"]) == "runs/main"


def test_plot_accepts_several_runs_after_one_flag_and_repeated(tmp_path: Path) -> None:
    if not RUNS.is_dir():
        pytest.skip("no logged runs")
    pytest.importorskip("matplotlib")
    a, b = str(RUNS / "hopper-rkl"), str(RUNS / "hopper-js")
    for k, args in enumerate((["--runs", a, b], ["--runs", a, "--runs", b])):
        out = tmp_path / f"fig{k}.png"
        res = runner.invoke(app, ["mujoco", "plot", *args, "--out", str(out), "--json"])
        assert res.exit_code == 0, res.output
        assert json.loads(res.stdout) == {"figure": str(out), "runs": [a, b]}
        assert out.stat().st_size > 1000
    res = runner.invoke(app, ["mujoco", "plot", "--runs", a, "--out", str(tmp_path / "t.png")])
    assert res.exit_code == 0 and "figure" in res.stdout and not res.stdout.lstrip().startswith("{")


def test_mujoco_commands_print_tables_or_json(cwd: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """expert and train print a table by default and the library's summary as JSON with --json
    (the training itself replaced: this checks the command line, not torch)."""
    pytest.importorskip("gymnasium")
    import tabular_fdiv_cli.mujoco as M

    summary = {"env": "Hopper-v5", "timesteps": 10, "seed": 0, "expert_return": 12.5, "random_return": -1.0}

    class FakeDeep:
        @staticmethod
        def check_device(device: str) -> str:
            return device

        @staticmethod
        def train_expert(env: str, **kw: Any) -> dict[str, Any]:
            return summary

        @staticmethod
        def train_vim(env: str, **kw: Any) -> dict[str, Any]:
            return {"env": env, "divergence": kw["divergence"], "steps": 10, "final_mean_true_return": math.nan}

    monkeypatch.setattr(M, "_deep", lambda: FakeDeep)
    __import__("numpy").savez(cwd / "d.npz", observations=[[0.0] * 11], actions=[[0.0] * 3])  # read before torch
    expert = ["mujoco", "expert", "--env", "Hopper-v5", "--timesteps", "10", "--out", "x"]
    train = ["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos", "d.npz", "--timesteps", "10",
             "--out", "x"]
    table = runner.invoke(app, expert)
    assert table.exit_code == 0 and "expert return" in table.stdout and "12.5" in table.stdout
    assert json.loads(runner.invoke(app, expert + ["--json"]).stdout) == summary
    table = runner.invoke(app, train)
    assert table.exit_code == 0 and "final mean true return" in table.stdout
    doc = json.loads(runner.invoke(app, train + ["--json"]).stdout)
    assert doc["divergence"] == "rkl" and doc["final_mean_true_return"] is None  # nan (no episode yet): null


def test_quick_reproduce_writes_figures_quick_by_default(cwd: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A quick run never lands on the full run's reproduction/ unless --out says so (experiments replaced)."""
    from tabular_fdiv.paper import reproduce

    seen: list[tuple[bool, str]] = []
    monkeypatch.setattr(reproduce, "run_experiments", lambda settings, progress=None: {"quick": settings.check_cases})
    monkeypatch.setattr(reproduce, "write_figures",
                        lambda data, out: seen.append((data["quick"] != 200, str(getattr(out, "path", out)))) or [])
    monkeypatch.setattr(reproduce, "claims", lambda data: [])
    from tabular_fdiv.paper import report_html

    monkeypatch.setattr(report_html, "write_report_html", lambda *a, **k: "report.html")
    for args in (["--quick"], [], ["--quick", "--out", "mine"]):
        res = runner.invoke(app, ["reproduce", *args, "--json"])
        assert res.exit_code == 0, res.output
    assert seen == [(True, "reproduction/quick"), (False, "reproduction"), (True, "mine")]
    assert not (cwd / "reproduction").exists()  # write_figures was replaced: nothing else creates it
