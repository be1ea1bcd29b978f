"""The MuJoCo commands inside the one boundary (issue 23, MuJoCo items): logs without a finite return, config
fields out of range or of the wrong type, finished runs asked with other settings, and ``mujoco train``'s
refusals made before torch is imported.  Synthetic logs only: no torch, no training."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tabular_fdiv import FdivError
from tabular_fdiv.mujoco.runlogs import COLUMNS, EXTRA_COLUMNS, WEIGHT_COLUMNS, run_dir_state
from tabular_fdiv_cli.app import app

runner = CliRunner()


def write_run(path: Path, task: str, div: str, seed: int, returns: list[float], *, every: int = 2048,
              weights: bool = True, **cfg: object) -> Path:
    """A run directory as ``train_vim`` leaves it (config.json, progress.csv, weights.csv; no checkpoint)."""
    path.mkdir(parents=True)
    config = {"env": task, "divergence": div, "seed": seed, "alpha": 0.2, "timesteps": every * len(returns),
              "imitation_scale": "running", "shift": True, "n_envs": 1, "reward_timing": "rollout",
              "n_steps": every, "disc_steps": 10, "batch": 256, "lr": 3e-4, "clip": 10.0, **cfg}
    (path / "config.json").write_text(json.dumps(config))
    with open(path / "progress.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS + EXTRA_COLUMNS)
        for k, r in enumerate(returns, 1):
            w.writerow([k * every, r, 0.0, 0.0, 1.0, float(k)])
    if weights:
        with open(path / "weights.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(WEIGHT_COLUMNS)
            for k in range(1, len(returns) + 1):
                row = {c: 0.5 for c in WEIGHT_COLUMNS}
                row.update(steps=k * every, update=k, batch=0, offset=0.0, expert_reward_mean=2.0 + seed,
                           learner_reward_mean=1.0)
                w.writerow([row[c] for c in WEIGHT_COLUMNS])
    return path


def sweep(root: Path, alpha: float = 0.2, nan_run: str | None = None) -> Path:
    """Hopper-v5, rkl and js, seeds 0-2, flat curves; ``nan_run`` (e.g. ``rkl-seed1``) logs nan in every row."""
    for div in ("rkl", "js"):
        for s in range(3):
            name = f"{div}-seed{s}"
            ys = [math.nan] * 12 if name == nan_run else [100.0 + s] * 12
            write_run(root / "Hopper-v5" / name, "Hopper-v5", div, s, ys, alpha=alpha)
    return root


def one_error_line(res, *needles: str) -> str:
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert "Traceback" not in res.output and not res.stdout
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


# ------------------------------------------------------------------ logs without a finite return
def _report_commands(tmp_path: Path, results: Path, baseline: Path) -> dict[str, list[str]]:
    return {"compare": ["mujoco", "compare", "--results", str(results)],
            "plot": ["mujoco", "plot", "--results", str(results), "--out", str(tmp_path / "fig.png")],
            "weights": ["mujoco", "weights", "--results", str(results)],
            "ablation": ["mujoco", "ablation", "--results", str(results), "--baseline", str(baseline)]}


@pytest.mark.parametrize("command", ["compare", "plot", "weights", "ablation"])
def test_reports_refuse_a_log_whose_returns_are_all_nan(tmp_path: Path, command: str) -> None:
    results = sweep(tmp_path / "ablation", alpha=0.0, nan_run="rkl-seed1")
    baseline = sweep(tmp_path / "baseline")
    args = _report_commands(tmp_path, results, baseline)[command]
    bad = results / "Hopper-v5" / "rkl-seed1" / "progress.csv"
    line = one_error_line(runner.invoke(app, args), str(bad), "mean_true_return")
    assert "no finite" in line
    assert not (tmp_path / "fig.png").exists()


@pytest.mark.parametrize("command", ["compare", "plot", "weights"])
def test_reports_refuse_an_all_nan_log_given_by_name_too(tmp_path: Path, command: str) -> None:
    root = sweep(tmp_path / "r", nan_run="js-seed2")
    bad = root / "Hopper-v5" / "js-seed2" / "progress.csv"
    res = runner.invoke(app, _report_commands(tmp_path, root, root)[command])
    one_error_line(res, str(bad))


def test_a_leading_nan_row_is_still_reported(tmp_path: Path) -> None:
    """A row before the first finished episode is nan by the log's rule; such a run is not refused."""
    root = sweep(tmp_path / "r")
    lead = root / "Hopper-v5" / "rkl-seed0" / "progress.csv"
    rows = lead.read_text().splitlines()
    rows[1] = rows[1].replace(",100.0,", ",nan,")
    lead.write_text("\n".join(rows) + "\n")
    res = runner.invoke(app, ["mujoco", "compare", "--results", str(root), "--json"])
    assert res.exit_code == 0, res.output


# ------------------------------------------------------------------ config fields out of range or of a wrong type
BAD_FIELDS = [
    ("timesteps", "1" + "0" * 400), ("timesteps", "0"), ("timesteps", '"500000"'), ("timesteps", "2.5"),
    ("seed", "1" + "0" * 400), ("seed", '"zero"'), ("seed", "-1"), ("seed", str(2 ** 32)),
    ("n_envs", "1" + "0" * 400), ("n_envs", "0"), ("n_steps", '"x"'), ("n_steps", "1" + "0" * 400),
    ("disc_steps", "0"), ("batch", "true"), ("batch", "1" + "0" * 30), ("lr", '"0.1"'), ("lr", "1e400"),
    ("lr", "0"), ("clip", "-1"), ("clip", "1e400"), ("alpha", "1e400"), ("alpha", "null"), ("shift", '"yes"'),
    ("env", "1" + "0" * 400), ("divergence", "[]"), ("imitation_scale", '"huge"'), ("reward_timing", "7"),
]


def _with_field(run: Path, field: str, raw: str) -> Path:
    cfg = run / "config.json"
    doc = json.loads(cfg.read_text())
    doc[field] = "@@"
    cfg.write_text(json.dumps(doc).replace('"@@"', raw))
    return cfg


@pytest.mark.parametrize("field,raw", BAD_FIELDS, ids=[f"{f}={r[:12]}" for f, r in BAD_FIELDS])
def test_a_bad_config_field_is_refused_naming_the_file_and_the_field(tmp_path: Path, field: str, raw: str) -> None:
    root = sweep(tmp_path / "r")
    cfg = _with_field(root / "Hopper-v5" / "js-seed1", field, raw)
    line = one_error_line(runner.invoke(app, ["mujoco", "compare", "--results", str(root)]), str(cfg), field)
    assert len(line) < 400


@pytest.mark.parametrize("field,raw", [("timesteps", "1" + "0" * 400), ("seed", '"zero"'), ("n_steps", "-5")])
def test_train_refuses_a_run_whose_config_has_a_bad_field(tmp_path: Path, field: str, raw: str) -> None:
    pytest.importorskip("gymnasium")
    run = write_run(tmp_path / "run", "Hopper-v5", "rkl", 0, [1.0] * 5)
    cfg = _with_field(run, field, raw)
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    demos = _good_demos(tmp_path)
    res = runner.invoke(app, ["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos", str(demos),
                              "--timesteps", "10240", "--out", str(run)])
    one_error_line(res, str(cfg), field)
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before


# ------------------------------------------------------------------ a finished run asked with other settings
CONFIG = {"env": "Hopper-v5", "divergence": "rkl", "alpha": 0.2, "seed": 0, "shift": True,
          "imitation_scale": "running", "n_envs": 1, "reward_timing": "rollout"}


@pytest.mark.parametrize("checkpoint", [False, True], ids=["committed", "with-checkpoint"])
def test_a_finished_run_asked_with_another_budget_is_refused_unless_force(tmp_path: Path, checkpoint: bool) -> None:
    run = write_run(tmp_path / "run", "Hopper-v5", "rkl", 0, [1.0] * 10, alpha=0.2, timesteps=20_000)
    if checkpoint:
        (run / "checkpoint.zip").write_bytes(b"ckpt")
        (run / "discriminator.pt").write_bytes(b"disc")
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    # below the budget, below the logged steps; at the logged steps (above the budget) without a checkpoint
    for asked in (64, 10_000) + (() if checkpoint else (20_480,)):
        with pytest.raises(FdivError, match=r"timesteps=20000.*not timesteps=" + f"{asked}" + r".*--force"):
            run_dir_state(run, CONFIG, timesteps=asked)
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before
    assert run_dir_state(run, CONFIG, timesteps=20_000) == ("resume" if checkpoint else "done", 20_480)
    if checkpoint:  # a larger budget than the config's resumes from the checkpoint, as before
        assert run_dir_state(run, CONFIG, timesteps=20_480) == ("resume", 20_480)
        assert run_dir_state(run, CONFIG, timesteps=40_000) == ("resume", 20_480)
    else:  # a larger budget than logged without a checkpoint: refused (it would start over), as before
        with pytest.raises(FdivError, match="without a checkpoint"):
            run_dir_state(run, CONFIG, timesteps=40_000)
    assert run_dir_state(run, CONFIG, timesteps=64, force=True) == ("new", 0)
    assert not (run / "progress.csv").exists()


def test_train_never_reports_done_for_a_finished_run_of_another_budget(tmp_path: Path) -> None:
    pytest.importorskip("gymnasium")
    run = write_run(tmp_path / "hopper-rkl", "Hopper-v5", "rkl", 0, [1.0] * 10, timesteps=20_000)
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    res = runner.invoke(app, ["mujoco", "train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos",
                              str(_good_demos(tmp_path)), "--timesteps", "64", "--out", str(run)])
    one_error_line(res, "timesteps=20000", "not timesteps=64", "--force")
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before


# ------------------------------------------------------------------ train's refusals come before torch
def _good_demos(tmp_path: Path) -> Path:
    import numpy as np

    p = tmp_path / "demos.npz"
    if not p.exists():
        np.savez(p, observations=np.zeros((8, 11)), actions=np.zeros((8, 3)))
    return p


def _train_in_a_fresh_process(args: list[str], env: dict[str, str] | None = None) -> tuple[int, str, list[str]]:
    """``fdiv mujoco train ARGS`` in a new interpreter: exit code, stderr, and which of torch and
    stable_baselines3 it imported."""
    code = ("import sys\nfrom tabular_fdiv_cli.app import app\nsys.argv = ['fdiv'] + sys.argv[1:]\n"
            "try:\n    app()\nexcept SystemExit as e:\n    rc = e.code\n"
            "print('imported:', ' '.join(m for m in ('torch', 'stable_baselines3') if m in sys.modules))\n"
            "sys.exit(rc)\n")
    res = subprocess.run([sys.executable, "-c", code, "mujoco", "train", *args], capture_output=True, text=True,
                         timeout=120, env={**os.environ, **(env or {})})
    imported = res.stdout.strip().rpartition("imported:")[2].split()
    return res.returncode, res.stderr, imported


def _bad_demos(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    import numpy as np

    nan = tmp_path / "nan.npz"
    obs = np.zeros((8, 11))
    obs[3, 2] = np.nan
    np.savez(nan, observations=obs, actions=np.zeros((8, 3)))
    junk = tmp_path / "junk.npz"
    junk.write_text("not a zip")
    short = tmp_path / "short.npz"
    np.savez(short, observations=np.zeros((8, 11)), actions=np.zeros((7, 3)))
    missing = tmp_path / "nokeys.npz"
    np.savez(missing, obs=np.zeros((8, 11)))
    return {"nan": (nan, "must be finite"), "junk": (junk, "cannot read"), "short": (short, "equal length"),
            "nokeys": (missing, "cannot read")}


@pytest.mark.parametrize("case", ["nan", "junk", "short", "nokeys"])
def test_train_refuses_bad_demos_before_importing_torch(tmp_path: Path, case: str) -> None:
    pytest.importorskip("gymnasium")
    path, what = _bad_demos(tmp_path)[case]
    rc, err, imported = _train_in_a_fresh_process(["--env", "Hopper-v5", "--divergence", "rkl", "--demos", str(path),
                                                   "--timesteps", "64", "--out", str(tmp_path / "run")])
    assert rc == 2 and err.startswith("error: demos:") and what in err and str(path) in err, err
    assert len(err.strip().splitlines()) == 1 and imported == [], (err, imported)
    assert not (tmp_path / "run").exists()


def test_train_refuses_an_unavailable_cuda_before_importing_torch(tmp_path: Path) -> None:
    pytest.importorskip("gymnasium")
    rc, err, imported = _train_in_a_fresh_process(
        ["--env", "Hopper-v5", "--divergence", "rkl", "--demos", str(_good_demos(tmp_path)), "--timesteps", "64",
         "--out", str(tmp_path / "run"), "--device", "cuda"], env={"CUDA_VISIBLE_DEVICES": ""})
    assert rc == 2 and err.startswith("error: device: cuda is not available") and "(got 'cuda')" in err, err
    assert len(err.strip().splitlines()) == 1 and imported == [], (err, imported)
    assert not (tmp_path / "run").exists()


def test_cuda_precheck_reads_the_machine_without_torch(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    from tabular_fdiv.mujoco import demos

    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "-1")
    assert "CUDA_VISIBLE_DEVICES" in (demos.cuda_unavailable() or "")
    monkeypatch.delenv("CUDA_VISIBLE_DEVICES")
    monkeypatch.setattr(demos, "NVIDIA_DRIVER", str(tmp_path / "no-driver"))
    monkeypatch.setattr(sys, "platform", "linux")
    assert "driver" in (demos.cuda_unavailable() or "")
    (tmp_path / "no-driver").write_text("NVRM version: 1")
    assert demos.cuda_unavailable() is None  # a driver is there: torch decides, after its import
