"""The MuJoCo commands against the second independent battery's defects (issue 23 item 5): run logs that are a
FIFO or a link to ``/dev/zero``, integer options beyond any sane range, demonstrations of another task's sizes
or with nan returns or complex values, sweep options that only Ray used to check, a user's file where a sweep
needs a folder, configs that disagree with their folders, and the same run twice.  Each is refused in one line
``error: FIELD: ...`` with exit 2, before any work, and nothing is written.  Synthetic logs; no torch, no Ray."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tabular_fdiv_cli.app import app
from test_mujoco_boundary import one_error_line, runner, sweep, write_run

BIG = "1" + "0" * 30


@pytest.fixture(autouse=True)
def no_hang() -> Iterator[None]:
    """A command that blocks (on a FIFO) fails the test after 20 s instead of hanging the suite, and one that
    reads /dev/zero whole fails with a MemoryError at 1 GiB more address space instead of filling the machine."""
    import resource

    def hung(*_: object) -> None:
        raise TimeoutError("the command blocked for 20 s")

    vm = next(int(line.split()[1]) * 1024 for line in Path("/proc/self/status").read_text().splitlines()
              if line.startswith("VmSize:"))
    limits = resource.getrlimit(resource.RLIMIT_AS)
    cap = vm + 2 ** 30
    resource.setrlimit(resource.RLIMIT_AS, (cap if limits[1] == resource.RLIM_INFINITY else min(cap, limits[1]),
                                            limits[1]))
    old = signal.signal(signal.SIGALRM, hung)
    signal.alarm(20)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
        resource.setrlimit(resource.RLIMIT_AS, limits)


def refused(args: list[str], *needles: str, cwd: Path | None = None) -> str:
    """``fdiv ARGS`` refused in one line naming each of ``needles``, in under 2 CPU seconds (the battery's
    measure: wall time follows the shared machine's load; a blocking read is caught by :func:`no_hang`), leaving
    ``cwd`` as it was."""
    before = sorted(p.relative_to(cwd) for p in cwd.rglob("*")) if cwd is not None else None
    t0 = time.process_time()
    res = runner.invoke(app, args)
    took = time.process_time() - t0
    line = one_error_line(res, *needles)
    assert took < 2.0, (args, took)
    if cwd is not None:
        assert sorted(p.relative_to(cwd) for p in cwd.rglob("*")) == before, args
    return line


def _swap(path: Path, kind: str) -> None:
    path.unlink()
    if kind == "fifo":
        os.mkfifo(path)
    else:
        path.symlink_to("/dev/zero")


# ------------------------------------------------------------------ run logs that are not regular files
REPORTS = {"compare": lambda r, b, t: ["mujoco", "compare", "--results", str(r)],
           "plot": lambda r, b, t: ["mujoco", "plot", "--results", str(r), "--out", str(t / "fig.png")],
           "weights": lambda r, b, t: ["mujoco", "weights", "--results", str(r)],
           "ablation": lambda r, b, t: ["mujoco", "ablation", "--results", str(r), "--baseline", str(b)]}
CASES = [(c, f, k) for c in REPORTS for f in ("progress.csv", "config.json", "weights.csv")
         for k in ("fifo", "devzero") if f != "weights.csv" or c == "weights"]


@pytest.mark.parametrize("command,name,kind", CASES, ids=[f"{c}-{f}-{k}" for c, f, k in CASES])
def test_a_run_log_that_is_not_a_regular_file_is_refused_unopened(tmp_path: Path, command: str, name: str,
                                                                 kind: str) -> None:
    results = sweep(tmp_path / "ablation", alpha=0.0 if command == "ablation" else 0.2)
    baseline = sweep(tmp_path / "baseline")
    target = results / "Hopper-v5" / "rkl-seed1" / name
    _swap(target, kind)
    what = "a FIFO" if kind == "fifo" else "a character device"
    refused(REPORTS[command](results, baseline, tmp_path), str(target), what, "not a regular file", cwd=tmp_path)


def test_reproduce_refuses_a_progress_log_linked_to_dev_zero(tmp_path: Path) -> None:
    results = sweep(tmp_path / "runs")
    target = results / "Hopper-v5" / "js-seed2" / "progress.csv"
    _swap(target, "devzero")
    refused(["reproduce", "--quick", "--mujoco-runs", str(results)], "mujoco_runs", str(target),
            "a character device")


def test_a_run_log_over_the_size_limit_is_refused_before_it_is_read(tmp_path: Path, monkeypatch) -> None:
    from tabular_fdiv.mujoco import runlogs

    results = sweep(tmp_path / "runs")
    monkeypatch.setattr(runlogs, "LOG_MAX_BYTES", 100)  # the logs written here are larger than 100 bytes
    line = refused(["mujoco", "compare", "--results", str(results)], "progress.csv", "over the limit of 100")
    assert "bytes" in line


# ------------------------------------------------------------------ integer options in a declared range
INT_CASES = [
    (["mujoco", "expert", "--env", "Hopper-v5", "--timesteps", "64", "--out", "e"], "--seed", BIG, "seed"),
    (["mujoco", "expert", "--env", "Hopper-v5", "--out", "e"], "--timesteps", BIG, "timesteps"),
    (["mujoco", "expert", "--env", "Hopper-v5", "--timesteps", "64", "--out", "e"], "--eval-every", BIG,
     "eval-every"),
    (["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos", "d.npz", "--timesteps", "64",
      "--out", "r"], "--n-envs", BIG, "n-envs"),
    (["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos", "d.npz", "--timesteps", "64",
      "--out", "r"], "--seed", str(2 ** 32), "seed"),
    (["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos", "d.npz", "--out", "r"],
     "--timesteps", BIG, "timesteps"),
] + [(["mujoco", "sweep", "--tasks", "Hopper-v5", "--timesteps", "64", "--out", "sw"], opt, BIG, opt[2:])
     for opt in ("--expert-timesteps", "--expert-episodes", "--n-envs", "--num-cpus", "--cpus-per-run")] + [
    (["mujoco", "sweep", "--tasks", "Hopper-v5", "--out", "sw"], "--timesteps", BIG, "timesteps"),
    (["mujoco", "sweep", "--tasks", "Hopper-v5", "--timesteps", "64", "--out", "sw", "--until-converged",
      "--max-timesteps", "1000"], "--grow-timesteps", BIG, "grow-timesteps"),
    (["mujoco", "sweep", "--tasks", "Hopper-v5", "--timesteps", "64", "--out", "sw", "--until-converged"],
     "--max-timesteps", BIG, "max-timesteps"),
    (["mujoco", "sweep", "--tasks", "Hopper-v5", "--timesteps", "64", "--out", "sw"], "--seeds", f"0,{BIG}",
     "seeds"),
    (["mujoco", "compare", "--results", "res"], "--seed", BIG, "seed"),
    (["mujoco", "ablation", "--results", "res", "--baseline", "res"], "--seed", BIG, "seed"),
]


@pytest.mark.parametrize("args,option,value,field", INT_CASES, ids=[f"{a[1]}{o}" for a, o, _, _ in INT_CASES])
def test_every_integer_option_has_a_declared_range(tmp_path: Path, monkeypatch, args: list[str], option: str,
                                                   value: str, field: str) -> None:
    import numpy as np

    from tabular_fdiv_cli.mujoco import INT_OPTIONS

    assert option[2:] in INT_OPTIONS
    monkeypatch.chdir(tmp_path)
    np.savez(tmp_path / "d.npz", observations=np.zeros((8, 11)), actions=np.zeros((8, 3)))
    (tmp_path / "res").mkdir()
    line = refused(args + [option, value], f"{field}: must be an integer in [", cwd=tmp_path)
    assert value.rpartition(",")[2] in line


# ------------------------------------------------------------------ demonstrations
def test_task_sizes_are_gymnasiums(recwarn) -> None:
    gym = pytest.importorskip("gymnasium")
    pytest.importorskip("mujoco")
    from tabular_fdiv.mujoco.runconfig import MUJOCO_TASKS, MUJOCO_VERSIONS, TASK_SIZES

    assert set(TASK_SIZES) == {f"{t}-{v}" for t in MUJOCO_TASKS for v in MUJOCO_VERSIONS}
    checked = 0
    for task, (obs, act) in TASK_SIZES.items():
        try:
            env = gym.make(task)
        except ImportError:  # Pusher-v4 needs mujoco < 3
            continue
        assert (env.observation_space.shape, env.action_space.shape) == ((obs,), (act,)), task
        env.close()
        checked += 1
    assert checked >= len(TASK_SIZES) - 1


def _fresh_train(args: list[str]) -> tuple[int, str, list[str], float]:
    code = ("import sys\nfrom tabular_fdiv_cli.app import app\nsys.argv = ['fdiv'] + sys.argv[1:]\n"
            "try:\n    app()\nexcept SystemExit as e:\n    rc = e.code\n"
            "print('imported:', ' '.join(m for m in ('torch', 'gymnasium', 'stable_baselines3') if m in sys.modules))\n"
            "sys.exit(rc)\n")
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", code, "mujoco", "train", *args], capture_output=True, text=True,
                         timeout=120)
    return res.returncode, res.stderr, res.stdout.rpartition("imported:")[2].split(), time.perf_counter() - t0


@pytest.mark.parametrize("env,sizes", [("Reacher-v5", (11, 3)), ("Hopper-v5", (10, 2))])
def test_demos_of_another_task_are_refused_before_torch_and_gymnasium(tmp_path: Path, env: str,
                                                                      sizes: tuple[int, int]) -> None:
    import numpy as np

    demos = tmp_path / "d.npz"
    np.savez(demos, observations=np.zeros((8, sizes[0])), actions=np.zeros((8, sizes[1])))
    rc, err, imported, _ = _fresh_train(["--env", env, "--divergence", "rkl", "--demos", str(demos),
                                         "--timesteps", "64", "--out", str(tmp_path / "r")])
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith(f"error: demos: {demos}: observation and action sizes {sizes[0]}, {sizes[1]} do not "
                          f"match {env}'s"), err
    assert imported == [], imported  # torch and gymnasium took the 5.7 s the battery measured
    assert not (tmp_path / "r").exists()


def _demos(tmp_path: Path, name: str, **over: Any) -> Path:
    import numpy as np

    arrays = {"observations": np.zeros((8, 11)), "actions": np.zeros((8, 3)), "episode_returns": np.ones(2),
              **over}
    p = tmp_path / f"{name}.npz"
    np.savez(p, **{k: v for k, v in arrays.items() if v is not None})
    return p


def test_demos_are_validated_on_load(tmp_path: Path) -> None:
    import numpy as np

    from tabular_fdiv import FdivError
    from tabular_fdiv.mujoco.demos import load_demos

    bad = {"nan-returns": ({"episode_returns": np.full(2, np.nan)}, "episode_returns", "must be finite"),
           "inf-returns": ({"episode_returns": np.array([1.0, np.inf])}, "episode_returns", "must be finite"),
           "2d-returns": ({"episode_returns": np.ones((2, 2))}, "episode_returns", "1-D"),
           "text-returns": ({"episode_returns": np.array(["a", "b"])}, "episode_returns", "real floats"),
           "complex-obs": ({"observations": np.zeros((8, 11), dtype=np.complex64)}, "observations", "real floats"),
           "int-actions": ({"actions": np.zeros((8, 3), dtype=np.int64)}, "actions", "real floats"),
           "bool-obs": ({"observations": np.zeros((8, 11), dtype=bool)}, "observations", "real floats"),
           "no-columns": ({"actions": np.zeros((8, 0))}, "actions", "non-empty"),
           "short": ({"actions": np.zeros((7, 3))}, "equal length", "")}
    for name, (over, field, what) in bad.items():
        with pytest.raises(FdivError) as e:
            load_demos(_demos(tmp_path, name, **over))
        assert str(e.value).startswith("demos: ") and field in str(e.value) and what in str(e.value), (name, e.value)
    good = load_demos(_demos(tmp_path, "good", observations=np.zeros((8, 11), dtype=np.float32)))
    assert good["observations"].shape == (8, 11)
    assert load_demos(_demos(tmp_path, "no-returns", episode_returns=None))["actions"].shape == (8, 3)
    fifo = tmp_path / "fifo.npz"
    os.mkfifo(fifo)
    with pytest.raises(FdivError, match="demos: cannot read .*fifo.npz: is a FIFO"):
        load_demos(fifo)


@pytest.mark.parametrize("case", ["nan-returns", "complex-obs"])
def test_train_refuses_such_demos_in_one_line(tmp_path: Path, case: str) -> None:
    import numpy as np

    cases: dict[str, dict[str, Any]] = {"nan-returns": {"episode_returns": np.full(2, np.nan)},
                                        "complex-obs": {"observations": np.zeros((8, 11), dtype=np.complex64)}}
    over = cases[case]
    demos = _demos(tmp_path, case, **over)
    refused(["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos", str(demos), "--timesteps",
             "64", "--out", str(tmp_path / "r")], "demos:", str(demos), cwd=tmp_path)


@pytest.mark.parametrize("kind", ["fifo", "devzero"])
def test_train_refuses_demos_that_are_not_a_regular_file(tmp_path: Path, kind: str) -> None:
    demos = _demos(tmp_path, "d")
    _swap(demos, kind)
    refused(["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos", str(demos), "--timesteps",
             "64", "--out", str(tmp_path / "r")], "demos:", "not a regular file", cwd=tmp_path)


# ------------------------------------------------------------------ the sweep's options, before Ray
SWEEP = ["mujoco", "sweep", "--tasks", "Hopper-v5", "--timesteps", "64"]


@pytest.mark.parametrize("extra,needles", [
    (["--num-cpus", "1", "--cpus-per-run", "4"], ("cpus-per-run: must be at most --num-cpus (1)", "(got 4)")),
    (["--num-cpus", "1" + "0" * 25], ("num-cpus: must be an integer in [1, 4096]",)),
    (["--divergences", "rkl,RKL"], ("divergences: lists \"RKL\" more than once",)),
    (["--divergences", "rkl,,js"], ("divergences: must be a comma-separated list without empty items",)),
    (["--seeds", "0,00"], ("seeds: lists 0 more than once",)),
    (["--seeds", "0,-1"], ("seeds: must be an integer in [0, 4294967295]",)),
    (["--tasks", "Hopper-v5,hopper-v5"], ("tasks: lists",)),
], ids=["cpus-per-run", "num-cpus", "divergences-case", "divergences-empty", "seeds-twice", "seeds-negative",
        "tasks-case"])
def test_sweep_options_are_checked_in_the_parser(tmp_path: Path, extra: list[str], needles: tuple[str, ...]) -> None:
    pytest.importorskip("gymnasium")
    base = SWEEP if "--tasks" not in extra else SWEEP[:2] + SWEEP[4:]  # the case's own --tasks
    refused(base + ["--out", str(tmp_path / "sw")] + extra, *needles, cwd=tmp_path)


@pytest.mark.parametrize("where", ["Hopper-v5", "Hopper-v5/expert", "Hopper-v5/js-seed1"])
def test_a_users_file_where_the_sweep_needs_a_folder_is_refused_before_work(tmp_path: Path, where: str) -> None:
    pytest.importorskip("gymnasium")
    out = tmp_path / "sw"
    (out / where).parent.mkdir(parents=True, exist_ok=True)
    (out / where).write_text("precious")
    refused(SWEEP + ["--out", str(out)], "out: holds a file where the sweep needs a folder", str(out / where),
            cwd=tmp_path)
    assert (out / where).read_text() == "precious"


# ------------------------------------------------------------------ configs against their folders; runs once
def _edit(run: Path, **kv: object) -> None:
    cfg = json.loads((run / "config.json").read_text())
    cfg.update(kv)
    (run / "config.json").write_text(json.dumps(cfg))


@pytest.mark.parametrize("command", ["compare", "plot", "weights"])
@pytest.mark.parametrize("field,value", [("env", "Ant-v5"), ("seed", 7), ("divergence", "kl")])
def test_a_config_that_disagrees_with_its_folders_is_refused(tmp_path: Path, command: str, field: str,
                                                             value: object) -> None:
    results = sweep(tmp_path / "runs")
    run = results / "Hopper-v5" / "rkl-seed0"
    _edit(run, **{field: value})
    line = refused(REPORTS[command](results, results, tmp_path), f"{run / 'config.json'}: {field}: disagrees",
                   cwd=tmp_path)
    assert json.dumps(value) in line


def test_a_task_folder_of_an_unknown_task_is_refused(tmp_path: Path) -> None:
    results = sweep(tmp_path / "runs")
    os.rename(results / "Hopper-v5", results / "Bogus-v0")
    refused(REPORTS["plot"](results, results, tmp_path), "task folder: not a supported MuJoCo task", "Bogus-v0",
            cwd=tmp_path)


def test_folders_named_otherwise_are_not_read(tmp_path: Path) -> None:
    """``--runs my-run`` (no task folder, no ``-seedN`` name) is plotted as before."""
    a = write_run(tmp_path / "mine" / "first", "Hopper-v5", "rkl", 3, [1.0, 2.0, 3.0])
    b = write_run(tmp_path / "mine" / "second", "Hopper-v5", "js", 5, [1.0, 2.0, 3.0])
    res = runner.invoke(app, ["mujoco", "plot", "--runs", str(a), str(b), "--out", str(tmp_path / "f.png"), "--json"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "f.png").is_file()


@pytest.mark.parametrize("spelling", ["same", "slash", "dot", "results"])
def test_plot_refuses_the_same_run_twice(tmp_path: Path, spelling: str) -> None:
    results = sweep(tmp_path / "runs")
    run = results / "Hopper-v5" / "js-seed0"
    second = {"same": str(run), "slash": f"{run}/", "dot": str(run / "." / ".." / run.name),
              "results": str(run)}[spelling]
    args = ["mujoco", "plot", "--runs", str(run), "--runs", second, "--out", str(tmp_path / "f.png")]
    if spelling == "results":
        args = ["mujoco", "plot", "--results", str(results), "--runs", second, "--out", str(tmp_path / "f.png")]
    refused(args, "runs: lists", "more than once", cwd=tmp_path)
