"""The MuJoCo reports (issues 25 and 27): the committed logs found relative to the package and shipped in the
wheel, ``fdiv mujoco compare`` within 80 columns, and the claims table's weighting row computed from weights
logs.  Synthetic logs only: no torch."""

from __future__ import annotations

import csv
import fnmatch
import io
import json
import tomllib
from pathlib import Path

import pytest
from rich.console import Console
from typer.testing import CliRunner

from tabular_fdiv.mujoco.runlogs import COLUMNS, EXTRA_COLUMNS, WEIGHT_COLUMNS, find_runs
from tabular_fdiv_cli.app import app

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def write_run(path: Path, task: str, div: str, seed: int, returns: list[float], *, every: int = 100_000,
              weights: tuple[float, float] | None = None, **cfg: object) -> Path:
    path.mkdir(parents=True)
    config = {"env": task, "divergence": div, "seed": seed, "alpha": 0.2, "timesteps": every * len(returns),
              "imitation_scale": "running", "shift": True, "n_envs": 1, "reward_timing": "rollout", **cfg}
    (path / "config.json").write_text(json.dumps(config))
    with open(path / "progress.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS + EXTRA_COLUMNS)
        for k, r in enumerate(returns, 1):
            w.writerow([k * every, r, 0.0, 0.0, 1.0, float(k)])
    if weights is not None:  # (expert, learner) mean shifted imitation reward of every batch
        with open(path / "weights.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(WEIGHT_COLUMNS)
            for k in range(1, len(returns) + 1):
                row = {c: 0.5 for c in WEIGHT_COLUMNS}
                row.update(steps=k * every, update=k, batch=0, offset=0.0, expert_reward_mean=weights[0],
                           learner_reward_mean=weights[1])
                w.writerow([row[c] for c in WEIGHT_COLUMNS])
    return path


# ------------------------------------------------------------------ the committed logs, relative to the package
def test_committed_results_are_found_from_any_working_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from tabular_fdiv.paper.mujoco import committed_results
    from tabular_fdiv.paper.reproduce import Settings

    monkeypatch.chdir(tmp_path)
    assert committed_results() == ROOT / "results" / "mujoco"
    runs = Path(Settings.mujoco_runs)
    assert runs.is_absolute() and runs == ROOT / "results" / "mujoco" / "main"
    assert find_runs(Settings.mujoco_runs)  # the claims table reads the sweep wherever fdiv is run from


def test_an_installed_package_reads_its_own_data(tmp_path: Path) -> None:
    """A module beside ``mujoco_results/`` (the wheel's layout) reads that folder, not the checkout's."""
    import importlib.util

    src = ROOT / "tabular_fdiv" / "paper" / "mujoco.py"
    fake = tmp_path / "site" / "tabular_fdiv" / "paper"
    (fake / "mujoco_results" / "main").mkdir(parents=True)
    text = src.read_text()
    start = text.index("def committed_results")
    body = text[start:text.index("\n\n\n", start)]
    (fake / "probe.py").write_text(f"from pathlib import Path\nRESULTS_PACKAGE_DIR = 'mujoco_results'\n\n{body}\n")
    spec = importlib.util.spec_from_file_location("probe", fake / "probe.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.committed_results() == (fake / "mujoco_results").resolve()


def _shipped_patterns() -> tuple[str, list[str]]:
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    pkg = "tabular_fdiv.paper.mujoco_results"
    assert pkg in cfg["packages"]
    return cfg["package-dir"][pkg], cfg["package-data"][pkg]


def test_the_wheel_ships_every_log_the_claims_read_and_no_demos() -> None:
    folder, patterns = _shipped_patterns()
    assert (ROOT / folder) == ROOT / "results" / "mujoco"
    base = ROOT / folder
    files = {p.relative_to(base).as_posix() for p in base.rglob("*") if p.is_file()}
    shipped = {f for f in files if any(fnmatch.fnmatchcase(f, pat) and f.count("/") == pat.count("/")
                                       for pat in patterns)}
    needed = {f for f in files if f.rsplit("/", 1)[-1] in ("progress.csv", "config.json", "expert.json",
                                                             "convergence.json")
              or (f.startswith("main/") and f.endswith("/weights.csv"))}  # the weighting row reads main's
    assert needed and needed <= shipped, sorted(needed - shipped)[:5]
    assert not [f for f in shipped if f.endswith((".npz", ".zip", ".pt"))]
    assert not [f for f in shipped if f.endswith("weights.csv") and not f.startswith("main/")]
    size = sum((base / f).stat().st_size for f in shipped)
    assert size < 8e6, size  # a few MB


# ------------------------------------------------------------------ compare within 80 columns
def _long_results(root: Path) -> Path:
    for task in ("HalfCheetah-v5", "Walker2d-v5", "Humanoid-v5"):
        for div in ("rkl", "js"):
            for s in range(3):
                base = 12345.678 if div == "rkl" else 9876.54321
                write_run(root / task / f"{div}-seed{s}", task, div, s,
                          [base * k / 20 for k in range(1, 21)] + [base + s] * 10)
    return root


def test_compare_fits_80_columns_and_the_full_text_is_in_json_and_markdown(tmp_path: Path) -> None:
    root = _long_results(tmp_path / "r")
    res = runner.invoke(app, ["mujoco", "compare", "--results", str(root)], env={"COLUMNS": "80"})
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    wide = [(len(x), x) for x in lines if len(x) > 80]
    assert not wide, wide
    assert "…" not in res.stdout  # nothing cut: abbreviated or wrapped
    for name in ("HalfCheetah", "Walker2d", "Humanoid"):
        assert any(line.split()[:1] == [name] for line in lines), name
    assert "--json or --markdown" in res.stdout
    md = runner.invoke(app, ["mujoco", "compare", "--results", str(root), "--markdown"])
    assert md.exit_code == 0 and "| HalfCheetah-v5 | 3,000,000 |" in md.stdout and "12,346" not in md.stdout
    assert "1.235e+04 (1.235e+04 / 1.235e+04 / 1.235e+04)" in md.stdout  # every seed's final return
    doc = json.loads(runner.invoke(app, ["mujoco", "compare", "--results", str(root), "--json"]).stdout)
    assert {r["task"] for r in doc["tasks"]} == {"HalfCheetah-v5", "Walker2d-v5", "Humanoid-v5"}
    both = runner.invoke(app, ["mujoco", "compare", "--results", str(root), "--json", "--markdown"])
    assert both.exit_code == 2 and both.stderr.startswith("error: markdown:")


def test_compare_tables_fit_80_columns_on_the_committed_sweep() -> None:
    from tabular_fdiv.mujoco.runlogs import CONVERGENCE_SLOPE_FRACTION, CONVERGENCE_TAIL, GAIN_SHARE
    from tabular_fdiv.paper.mujoco import mujoco_verdict
    from tabular_fdiv_cli.mujoco import _nan_to_none
    from tabular_fdiv_cli.mujoco_tables import render_compare

    out = io.StringIO()
    doc = _nan_to_none(mujoco_verdict(ROOT / "results" / "mujoco" / "main"))
    render_compare(doc, Console(file=out, width=80, color_system=None), tail=CONVERGENCE_TAIL,
                   fraction=CONVERGENCE_SLOPE_FRACTION, share=GAIN_SHARE)
    lines = out.getvalue().splitlines()
    assert lines and max(len(x) for x in lines) <= 80 and "…" not in out.getvalue()


# ------------------------------------------------------------------ the claims table's weighting row
def _weighting_sweep(root: Path, rkl: tuple[float, float] | None, js: tuple[float, float] | None,
                     seeds: int = 3) -> list[Path]:
    for div, w in (("rkl", rkl), ("js", js)):
        for s in range(seeds):
            ratio = None if w is None else (w[0] + 0.01 * s, w[1])
            write_run(root / "Hopper-v5" / f"{div}-seed{s}", "Hopper-v5", div, s, [100.0] * 10, weights=ratio)
    return find_runs(root)


def test_weighting_row_is_not_run_without_weights_logs(tmp_path: Path) -> None:
    from tabular_fdiv.paper.mujoco_rows import weighting_row

    row = weighting_row(_weighting_sweep(tmp_path / "r", None, None))
    assert row["verdict"] == "not run" and "none of the 6 runs has a weights.csv" in row["measured"]
    assert weighting_row([])["verdict"] == "not run"


def test_weighting_row_verdict_is_computed_from_the_logs(tmp_path: Path) -> None:
    from tabular_fdiv.paper.mujoco_rows import weighting_row

    up = weighting_row(_weighting_sweep(tmp_path / "up", (3.0, 1.0), (1.5, 1.0)))  # RKL's ratio 3, JS's 1.5
    assert up["verdict"] == "holds" and up["where_holds"] == "Hopper-v5" and "RKL 3.01 vs JS 1.51" in up["measured"]
    down = weighting_row(_weighting_sweep(tmp_path / "down", (1.5, 1.0), (3.0, 1.0)))
    assert down["verdict"] == "does not hold"
    one = weighting_row(_weighting_sweep(tmp_path / "one", (3.0, 1.0), (1.5, 1.0), seeds=1))  # no interval
    assert one["verdict"].startswith("undecided")


def test_the_weighting_claim_names_the_weights_command() -> None:
    from tabular_fdiv.paper.claims import registered

    row = next(c for c in registered() if c.id == "mujoco-weighting")
    assert row.command.startswith("fdiv mujoco weights --results ")


def test_committed_main_sweep_weighting_row_says_not_run() -> None:
    """The main sweep was logged before weights.csv existed: the row says so, it does not guess."""
    from tabular_fdiv.paper.mujoco_rows import weighting_row

    main = ROOT / "results" / "mujoco" / "main"
    runs = find_runs(main)
    if any((r / "weights.csv").is_file() for r in runs):
        pytest.skip("the main sweep has weights logs now")
    row = weighting_row(runs)
    assert row["verdict"] == "not run" and "weights.csv" in row["measured"]



# ------------------------------------------------------------------ the sweep's remaining work and ETA
def test_remaining_work_from_measured_rates() -> None:
    from tabular_fdiv.mujoco.ray_sweep import remaining_work

    rows = [{"state": "running", "steps": 400_000, "timesteps": 500_000, "rate": 500.0},
            {"state": "pending", "steps": None, "timesteps": 200_000, "rate": None},  # priced at the median, 500
            {"state": "done", "steps": 500_000, "timesteps": 500_000, "rate": 900.0},
            {"state": "skipped", "steps": 500_000, "timesteps": 500_000, "rate": None, "expert": True}]
    w = remaining_work(rows, lanes=2, cap=1_000_000)
    assert w["runs_left"] == 2 and w["steps"] == 300_000 and w["unmeasured"] == 0
    assert w["rate"] == 900.0  # the median of the measured VIM rates (500 and 900: the upper middle)
    assert w["eta_s"] == pytest.approx(max((100_000 / 500 + 200_000 / 900) / 2, 200_000 / 900))
    assert w["cap_steps"] == 600_000 + 1_000_000
    one = remaining_work(rows, lanes=1)
    assert one["eta_s"] == pytest.approx(100_000 / 500 + 200_000 / 900) and "cap_steps" not in one
    fresh = remaining_work([{"state": "pending", "steps": None, "timesteps": 10, "rate": None},
                            {"state": "pending", "steps": None, "timesteps": 10, "rate": None, "expert": True}],
                           lanes=4)
    assert fresh["eta_s"] is None and fresh["unmeasured"] == 2
    expert = remaining_work([{"state": "running", "steps": 0, "timesteps": 1000, "rate": 10.0, "expert": True},
                             {"state": "pending", "steps": None, "timesteps": 1000, "rate": None}], lanes=1)
    assert expert["unmeasured"] == 1 and expert["eta_s"] == pytest.approx(100.0)  # a run is never priced as an expert
    assert remaining_work([], lanes=1)["eta_s"] is None or remaining_work([], lanes=1)["runs_left"] == 0


def test_the_sweep_view_prints_the_remaining_work() -> None:
    from tabular_fdiv_cli.mujoco import _SweepView

    view = _SweepView({"Hopper-v5/expert": 1_000_000, "Hopper-v5/rkl-seed0": 500_000, "Hopper-v5/js-seed0": 500_000},
                      cap=1_000_000)
    out = io.StringIO()
    view.console = Console(file=out, width=200, color_system=None)
    view({"event": "state", "run": "Hopper-v5/expert", "state": "skipped", "time": 0.0})
    view({"event": "state", "run": "Hopper-v5/rkl-seed0", "state": "running", "time": 0.0})
    view({"event": "chunk", "run": "Hopper-v5/rkl-seed0", "steps": 100_000, "timesteps": 500_000,
          "mean_true_return": 10.0, "elapsed_s": 200.0, "time": 0.0})
    text = out.getvalue()
    assert "remaining: 2 run(s), 900,000 steps this round" in text and "500 steps/s a run, 1 at a time" in text
    assert "about 0.5 h" in text  # (400k + 500k) / 500 / 1 lane = 1,800 s
    assert "to the 1,000,000-step cap at most 1,900,000 steps, about 1.1 h" in text


def test_run_time_table_has_every_task_and_algorithm_from_the_logs(tmp_path: Path) -> None:
    from tabular_fdiv.paper.mujoco import mujoco_markdown

    root = tmp_path / "mujoco"
    for div in ("rkl", "js"):
        for s in range(2):
            write_run(root / "main" / "Hopper-v5" / f"{div}-seed{s}", "Hopper-v5", div, s, [1.0] * 10, every=1000)
    (root / "main" / "Hopper-v5" / "expert").mkdir()
    (root / "main" / "Hopper-v5" / "expert" / "expert.json").write_text(json.dumps(
        {"env": "Hopper-v5", "algo": "sac", "timesteps": 36_000, "expert_return": 3000.0, "expert_return_std": 1.0,
         "random_return": 10.0, "demo_pairs": 5, "elapsed_s": 360.0, "learn_s": 100.0}))
    md = mujoco_markdown(root)
    assert "| setting | task | algorithm | runs | steps | steps/s | run hours (sum) |" in md
    assert "| main | Hopper-v5 | SAC expert | 1 | 36,000 | 100 | 0.10 |" in md  # all calls' elapsed_s
    # progress.csv's elapsed_s column is the row number here: 10,000 steps over 10 s
    assert "| main | Hopper-v5 | RKL-VIM | 2 | 10,000 | 1000 | 0.01 |" in md
    assert "| main | Hopper-v5 | JS-VIM | 2 | 10,000 | 1000 | 0.01 |" in md


@pytest.mark.parametrize("args", [
    ["ablation", "--results", "results/mujoco/alpha0", "--baseline", "results/mujoco/main"],
    ["ablation", "--results", "results/mujoco/alpha0-vanilla", "--baseline", "results/mujoco/main", "--vanilla"],
    ["weights", "--results", "results/mujoco/demo-weights"]], ids=["ablation", "vanilla", "weights"])
def test_ablation_and_weights_tables_fit_80_columns(args: list[str]) -> None:
    args = [str(ROOT / a) if a.startswith("results/") else a for a in args]
    res = runner.invoke(app, ["mujoco", *args], env={"COLUMNS": "80"})
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert lines and max(len(x) for x in lines) <= 80 and "…" not in res.stdout, res.stdout
    assert "--json" in res.stdout


def test_the_ablation_table_reports_time_to_threshold_beside_the_final_return(tmp_path: Path) -> None:
    from tabular_fdiv.paper.mujoco import mujoco_markdown

    root = tmp_path / "mujoco"
    for s in range(2):
        write_run(root / "main" / "Hopper-v5" / f"rkl-seed{s}", "Hopper-v5", "rkl", s,
                  [10.0 * k for k in range(1, 11)], every=1000)  # 60 (the threshold) at step 6,000
        write_run(root / "alpha0" / "Hopper-v5" / f"rkl-seed{s}", "Hopper-v5", "rkl", s, [10.0] * 10, every=1000,
                  alpha=0.0)
        write_run(root / "main" / "Hopper-v5" / f"js-seed{s}", "Hopper-v5", "js", s, [50.0] * 10, every=1000)
        write_run(root / "alpha0" / "Hopper-v5" / f"js-seed{s}", "Hopper-v5", "js", s, [50.0] * 10, every=1000,
                  alpha=0.0)
    (root / "main" / "Hopper-v5" / "expert").mkdir()
    (root / "main" / "Hopper-v5" / "expert" / "expert.json").write_text(json.dumps(
        {"env": "Hopper-v5", "timesteps": 1000, "expert_return": 110.0, "random_return": 10.0, "learn_s": 1.0}))
    md = mujoco_markdown(root)
    assert "time to threshold α=0 / α=0.2" in md
    rkl = next(x for x in md.splitlines() if x.startswith("| Hopper-v5 | rkl | 10,000 |"))
    js = next(x for x in md.splitlines() if x.startswith("| Hopper-v5 | js | 10,000 |"))
    assert "| 0/2 / 2/2 (6,000) |" in rkl and "| 0/2 / 0/2 |" in js
