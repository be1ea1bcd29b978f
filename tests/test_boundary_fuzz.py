"""A fuzzer that finds the next surface by itself: every command and option, read from the typer app.

The commands and their options come from the application's click tree
(``typer.main.get_command(app)``), so a new command or option is fuzzed without
anyone adding it to a list.  Each option is fed bad values of its declared type
(wrong type, empty, repeated; huge and negative numbers) on top of a valid base
command line, and each file option mutated documents of its format (dense and
sparse JSON MDPs) and files that are not regular files.  The contract: exit 2,
one ``error:`` line naming the option or its field, no traceback, nothing
written, under 2 s.  Huge and negative numbers may also be valid (``--init -1``):
then the command must succeed, still quickly, and write nothing it was not asked
to.

The exhaustive part (every command x every option x wrong type and repeated) is
cheap: click refuses before any work.  The values that reach the library are
drawn by hypothesis with a modest ``max_examples``.
"""

from __future__ import annotations

import copy
import enum
import json
import os
from pathlib import Path
import time
import typing
from typing import Any, Callable
from unittest import mock

from hypothesis import HealthCheck, given, settings, strategies as st
import pytest
import typer.main
import typer.testing
from typer.testing import CliRunner

from tabular_fdiv_cli import app
from tabular_fdiv_cli.app import problem_options

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "two_paths.json"
VALID: dict[str, Any] = json.loads(EXAMPLE.read_text())
LIMIT_S = 2.0
GROUP = typer.main.get_command(app)

_cached = {id(app): GROUP}


def invoke(args: list[str]) -> tuple[Any, float]:
    """Run ``fdiv ARGS`` in-process on the app built once (CliRunner would rebuild the click tree per call)."""
    runner = CliRunner()
    with mock.patch.object(typer.testing, "_get_command", lambda a: _cached.get(id(a)) or typer.main.get_command(a)):
        t0 = time.perf_counter()
        res = runner.invoke(app, args)
        return res, time.perf_counter() - t0


# ------------------------------------------------------------------ the tree
def leaves(command: Any = GROUP, path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], Any]]:
    """Every runnable command of the tree, with its path (``("mujoco", "train")``)."""
    if hasattr(command, "commands"):
        return [leaf for name, sub in sorted(command.commands.items()) for leaf in leaves(sub, path + (name,))]
    return [(path, command)]


def options_of(command: Any) -> list[Any]:
    return [p for p in command.params if getattr(p, "param_type_name", "") == "option" and p.name != "help"]


def declared(p: Any) -> Any:
    """The type an option declares for one value: int, float, str, bool, an Enum, Path."""
    t = p.type_descriptor.validation_annotation
    while typing.get_origin(t) in (typing.Union, list, tuple) or str(typing.get_origin(t)) == "types.UnionType":
        args = [a for a in typing.get_args(t) if a is not type(None)]
        t = args[0] if args else str
    return t


LEAVES = leaves()
PROBLEM_BASE = ["--env", "bandit"]
#: Valid base command lines; a command not listed gets its required options filled by type (and is held to
#: exit 2 and one line, without the naming check).
BASE: dict[tuple[str, ...], list[str]] = {
    ("enumerate",): PROBLEM_BASE,
    ("optimize",): ["--divergence", "rkl", *PROBLEM_BASE],
    ("estimate",): ["--samples", "10", "--repeats", "1", *PROBLEM_BASE],
    ("landscape",): ["--points", "8", *PROBLEM_BASE],
    ("train",): ["--algo", "kl-vim", "--iterations", "2", *PROBLEM_BASE],
    ("h3",): ["--seeds", "1", "--iterations", "2", *PROBLEM_BASE],
    ("sweep",): ["--steps", "3", *PROBLEM_BASE],
    ("occupancy",): PROBLEM_BASE,
    ("divergence",): ["--learner", "A", *PROBLEM_BASE],
    ("export",): ["--out", "new.json", *PROBLEM_BASE],
    ("check",): ["--claim", "nope-never-a-claim"],
    ("reproduce",): ["--mujoco-runs", "no-such-runs"],
}
#: Commands whose valid base would start real work (training, Ray sweeps, the paper's run): only values click
#: itself refuses (wrong type, repeated) are sent, so nothing long ever starts.
CLICK_ONLY = ("mujoco", "reproduce", "check")


def base_args(path: tuple[str, ...], command: Any) -> list[str]:
    if path in BASE:
        return list(BASE[path])
    out: list[str] = []
    for p in options_of(command):
        if p.required:
            t = declared(p)
            value = ("1" if t is int else "0.5" if t is float else next(iter(t)).value
                     if isinstance(t, type) and issubclass(t, enum.Enum) else "x")
            out += [p.opts[0], value]
    return out


def _norm(text: str) -> str:
    return "".join(ch for ch in text.lower() if ch.isalnum())


def names_option(err: str, p: Any) -> bool:
    """Whether the message's field is the option as the user typed it (a spelling without dashes, ``algos``
    for ``--algos``, not the library's ``algo``) or its parameter name (``trajectory_limit``)."""
    field = err.removeprefix("error: ").split(": ", 1)[0]
    names = [f.split("[", 1)[0].split(".", 1)[0] for f in field.split(", ")]  # "samples, repeats"; "mdp" of "mdp.x"
    spellings = [o.lstrip("-") for o in p.opts] + [p.name]
    return any(_norm(n) == _norm(s) for n in names for s in spellings) or any(o in err for o in p.opts)


def snapshot(root: Path) -> dict[str, bytes | None]:
    return {str(q.relative_to(root)): (q.read_bytes() if q.is_file() else None) for q in sorted(root.rglob("*"))}


def assert_refused(args: list[str], cwd: Path, p: Any | None, *, check_name: bool = True) -> None:
    before = snapshot(cwd)
    res, seconds = invoke(args)
    err = res.stderr
    where = f"fdiv {' '.join(args)!r}: exit {res.exit_code}, stderr {err!r}, stdout {res.stdout[:200]!r}"
    assert "Traceback" not in res.output and "Traceback" not in err, where
    assert res.exit_code == 2 and isinstance(res.exception, SystemExit), where
    assert err.startswith("error: ") and err.count("\n") == 1 and err.endswith("\n"), where
    assert res.stdout == "", where
    if p is not None and check_name:
        assert names_option(err, p), f"the message names neither {p.opts} nor {p.name!r}; {where}"
    assert snapshot(cwd) == before, f"files changed; {where}"
    assert seconds < LIMIT_S, f"took {seconds:.2f} s; {where}"


@pytest.fixture
def cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "existing.txt").write_text("keep me\n")
    return tmp_path


# ------------------------------------------------------------------ bad values by declared type
def wrong_type_values(p: Any) -> list[str]:
    """Values no option of this declared type accepts (click refuses them before any work)."""
    t = declared(p)
    if p.is_flag:
        return []
    if t is int:
        return ["x", "1.5", "1e3", "--"]
    if t is float:
        return ["x", "1,5", "0x1p3"]
    if isinstance(t, type) and issubclass(t, enum.Enum):
        return ["no-such-choice", ""]
    return []


OPTION_CASES = [(path, p) for path, c in LEAVES for p in options_of(c)]


def _id(case: tuple[tuple[str, ...], Any]) -> str:
    return " ".join(case[0]) + " " + case[1].opts[0]


def test_the_tree_is_read_from_the_app() -> None:
    """Every command of the app is here (mujoco's too), and every problem command carries every factory option."""
    names = {" ".join(p) for p, _ in LEAVES}
    assert {"enumerate", "optimize", "export", "check", "reproduce"} <= names
    assert any(n.startswith("mujoco ") for n in names)
    assert len(OPTION_CASES) > 200


@pytest.mark.parametrize("case", OPTION_CASES, ids=_id)
def test_every_option_wrong_type_and_repeated(cwd: Path, case: tuple[tuple[str, ...], Any]) -> None:
    """Wrong-type values and a single-value option given twice: one line naming the option, exit 2."""
    path, p = case
    command = dict(LEAVES)[path]
    base = base_args(path, command)
    listed = path in BASE
    for value in wrong_type_values(p):
        assert_refused([*path, *base, p.opts[0], value], cwd, p, check_name=listed)
    if p.is_flag:
        assert_refused([*path, *base, f"{p.opts[0]}=3"], cwd, p, check_name=listed)
    if not p.multiple:  # a repeated option is refused whatever its value (before the values are read)
        twice = [p.opts[0]] if p.is_flag else [p.opts[0], "1"]
        args = [*path, *[a for a in base if a != p.opts[0]], *twice, *twice]
        if p.opts[0] in base:  # the base already gives it: give it once more
            args = [*path, *base, *twice]
        assert_refused(args, cwd, p, check_name=True)


def test_global_options_repeated(cwd: Path) -> None:
    for p in options_of(GROUP):
        if p.is_flag:
            assert_refused([p.opts[0], p.opts[0], "enumerate", *PROBLEM_BASE], cwd, p)
            continue
        assert_refused([p.opts[0], "1GB", p.opts[0], "2GB", "enumerate", *PROBLEM_BASE], cwd, p)
        assert_refused([p.opts[0], "", "enumerate", *PROBLEM_BASE], cwd, p)


# ------------------------------------------------------------------ values that reach the library
LIBRARY_CASES = [(path, p) for path, p in OPTION_CASES if path[0] not in CLICK_ONLY and not p.is_flag]


def library_values(p: Any) -> st.SearchStrategy[str]:
    t = declared(p)
    if t is int:
        return st.sampled_from(["-1", "0", str(10**30), str(-(10**30)), "99999999999"])
    if t is float:
        return st.sampled_from(["nan", "inf", "-inf", "-1", "1e308", "-1e308", "1e-320"])
    if isinstance(t, type) and issubclass(t, enum.Enum):
        return st.sampled_from(["no-such-choice", ""])
    return st.sampled_from(["", " ", "\x00", "x" * 300, "nope", "-1", "1e400", ",", "a=b=c", "é"])


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                   HealthCheck.too_slow])
@given(data=st.data())
def test_library_values_are_refused_or_valid(cwd: Path, data: st.DataObject) -> None:
    """Empty, huge, negative, non-finite values on every option that reaches the library: exit 2 and one line
    naming the option or field, or a fast success that writes nothing beyond what it was asked to."""
    path, p = data.draw(st.sampled_from(LIBRARY_CASES), label="option")
    value = data.draw(library_values(p), label="value")
    command = dict(LEAVES)[path]
    base = [a for a in base_args(path, command)]
    if p.opts[0] in base:  # replace the base's own value
        i = base.index(p.opts[0])
        base = base[:i] + base[i + 2:]
    takes_json = "--json" in {o for q in options_of(command) for o in q.opts}
    as_json = ["--json"] if takes_json and p.opts[0] != "--json" else []
    args = [*path, *base, p.opts[0], value, *as_json]
    before = snapshot(cwd)
    res, seconds = invoke(args)
    where = f"fdiv {' '.join(map(repr, args))}: exit {res.exit_code}, stderr {res.stderr!r}"
    if res.exit_code == 0 and as_json:
        json.loads(res.stdout)  # stdout holds the one JSON document and nothing else (no solver's prints)
    assert "Traceback" not in res.output and "Traceback" not in res.stderr, where
    assert res.exit_code in (0, 2), where
    if res.exit_code == 2:
        assert_refused(args, cwd, p, check_name=path in BASE)
    else:
        assert seconds < 10 * LIMIT_S, f"took {seconds:.2f} s; {where}"
        added = set(snapshot(cwd)) - set(before)
        assert added <= {"new.json", value}, f"wrote {sorted(added)}; {where}"  # only what it was asked to write
        for name in added:
            (cwd / name).unlink()


PROBLEM_OPTION_NAMES = {o.name for o in problem_options()} | {"env", "mdp"}
#: Every text and number option of a listed command (the problem's own options once, on enumerate), and values
#: no such option takes: a name nothing registers and, for a list option, one item twice; -1 and 10**30 for an
#: integer (a refusal of the size names the options it multiplies: ``samples, repeats``); nan for a float.
BAD_BY_TYPE: dict[Any, tuple[str, ...]] = {str: ("nope",), int: ("-1", str(10**30)), float: ("nan",)}
NAMED_CASES = sorted({(path, p.opts[0], v) for path, p in LIBRARY_CASES if path in BASE and declared(p) in BAD_BY_TYPE
                      and (path == ("enumerate",) or p.name not in PROBLEM_OPTION_NAMES)
                      for v in BAD_BY_TYPE[declared(p)] + (("kl,kl",) if p.name in ("divergence", "algos") else ())})


@pytest.mark.parametrize("case", NAMED_CASES, ids=lambda c: " ".join(c[0]) + f" {c[1]} {c[2]}")
def test_every_option_refusal_names_the_option_typed(cwd: Path, case: tuple[tuple[str, ...], str, str]) -> None:
    """The field of every refusal is the option as typed (``algos`` for ``--algos``, never the library's
    ``algo``): each option of :data:`NAMED_CASES` given a value of its type that it refuses (or takes)."""
    path, flag, value = case
    command = dict(LEAVES)[path]
    p = next(q for q in options_of(command) if q.opts[0] == flag)
    base = base_args(path, command)
    if flag in base:
        i = base.index(flag)
        base = base[:i] + base[i + 2:]
    res, _ = invoke([*path, *base, flag, value])
    if res.exit_code == 0:  # may be valid (a file name to write, --init -1): then nothing else is asked here
        for q in cwd.iterdir():
            if q.name.startswith("nope"):
                q.unlink()
        return
    assert_refused([*path, *base, flag, value], cwd, p)


# ------------------------------------------------------------------ file options
def file_options() -> list[tuple[tuple[str, ...], Any]]:
    """Options that name a file to read (metavar FILE, or a name the problem layer reads as one)."""
    return [(path, p) for path, p in OPTION_CASES if path[0] not in CLICK_ONLY and (p.metavar == "FILE" or
                                                                                    p.name == "mdp")]


FILE_CASES = file_options()


def test_file_options_are_found() -> None:
    assert {" ".join(path) for path, _ in FILE_CASES} >= {"enumerate", "optimize", "export", "occupancy"}


@pytest.mark.parametrize("case", FILE_CASES, ids=_id)
def test_file_options_refuse_what_is_not_a_regular_file(cwd: Path, case: tuple[tuple[str, ...], Any]) -> None:
    """A missing file, a directory, a FIFO (which would block an open forever), an empty and a binary file."""
    path, p = case
    base = [a for a in base_args(path, dict(LEAVES)[path])]
    base = [a for i, a in enumerate(base) if a not in ("--env", "bandit")]
    (cwd / "folder").mkdir()
    os.mkfifo(cwd / "pipe")
    (cwd / "empty.json").write_bytes(b"")
    (cwd / "binary.json").write_bytes(bytes(range(256)))
    for name in ("missing.json", "folder", "pipe", "empty.json", "binary.json", "/dev/null", ""):
        assert_refused([*path, *base, p.opts[0], name], cwd, p)


def _leaf_paths(x: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = []
    items = x.items() if isinstance(x, dict) else enumerate(x) if isinstance(x, list) else []
    for k, v in items:
        out.append(prefix + (k,))
        out.extend(_leaf_paths(v, prefix + (k,)))
    return out


def sparse(doc: dict[str, Any]) -> dict[str, Any]:
    """The same MDP with sparse transitions."""
    P = doc["transitions"]
    S, A = len(P), len(P[0])
    entries = [[s, a, t, P[s][a][t]] for s in range(S) for a in range(A) for t in range(S) if P[s][a][t]]
    return doc | {"transitions": {"shape": [S, A, S], "entries": entries}}


DOCUMENTS = {"dense": VALID, "sparse": sparse(VALID)}
ODD = st.one_of(st.none(), st.booleans(), st.integers(-3, 7), st.sampled_from([10**400, -(10**309), 2**1024]),
                st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(["", "0.5", "x" * 300]),
                st.just([]), st.just({}), st.just([[0, 0]]), st.just({"kind": "nope"}),
                st.sampled_from([[100_000_000, 1, 100_000_000], [3, 2, 3]]))


@st.composite
def mutated(draw: Callable[..., Any]) -> bytes:
    d = copy.deepcopy(DOCUMENTS[draw(st.sampled_from(sorted(DOCUMENTS)))])
    paths = _leaf_paths(d)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(paths))
        parent: Any = d
        try:
            for k in path[:-1]:
                parent = parent[k]
            kind = draw(st.sampled_from(["replace", "drop", "wrap"]))
            if kind == "replace":
                parent[path[-1]] = draw(ODD)
            elif kind == "drop":
                del parent[path[-1]]
            else:
                parent[path[-1]] = [parent[path[-1]]]
        except (KeyError, IndexError, TypeError):
            continue
    for key in ("layout", "family", "class"):
        if draw(st.integers(0, 5)) == 0:
            d[key] = {"layout": {"rows": 1, "cols": 3, "marks": draw(ODD)},
                      "family": {"kind": "cosine_softmax", "offsets": [[0.0, 1.0]] * 3, "free": draw(ODD)},
                      "class": {"eps": draw(ODD)}}[key]
    return json.dumps(d).encode()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                  HealthCheck.too_slow])
@given(data=st.data())
def test_mutated_documents_every_file_option(cwd: Path, data: st.DataObject) -> None:
    """Mutated dense and sparse documents (integers beyond float range, non-list fields, huge sparse shapes)
    through every file option: valid, or one line, exit 2, nothing written, fast."""
    path, p = data.draw(st.sampled_from(FILE_CASES), label="option")
    (cwd / "m.json").write_bytes(data.draw(mutated(), label="document"))
    base = [a for a in base_args(path, dict(LEAVES)[path]) if a not in ("--env", "bandit")]
    as_json = ["--json"] if "--json" in {o for q in options_of(dict(LEAVES)[path]) for o in q.opts} else []
    args = [*path, *base, p.opts[0], "m.json", *as_json]
    before = snapshot(cwd)
    res, seconds = invoke(args)
    where = f"fdiv {' '.join(args)}: exit {res.exit_code}, stderr {res.stderr!r}"
    if res.exit_code == 0 and as_json:
        json.loads(res.stdout)
    assert "Traceback" not in res.output and "Traceback" not in res.stderr, where
    assert res.exit_code in (0, 2), where
    if res.exit_code == 2:
        assert res.stderr.startswith("error: ") and res.stderr.count("\n") == 1, where
        assert snapshot(cwd) == before, where
        assert seconds < LIMIT_S, f"took {seconds:.2f} s; {where}"
    else:
        assert seconds < 10 * LIMIT_S, where
        for name in set(snapshot(cwd)) - set(before):
            (cwd / name).unlink()
