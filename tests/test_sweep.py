"""Sweeps on Ray (tabular_fdiv.mujoco.ray_sweep), logged runs (tabular_fdiv.mujoco.runlogs) and the paper's verdict
on them (tabular_fdiv.paper.mujoco).

The statistics and the plan need neither torch nor ray; the sweep itself runs
on a local Ray of 2 CPUs with InvertedPendulum-v5 and tiny budgets (about 40 s
with Ray's start-up).
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tabular_fdiv import FdivError
from tabular_fdiv.mujoco.ray_sweep import expert_state, plan_sweep, run_state, run_sweep
from tabular_fdiv.mujoco.runlogs import COLUMNS, CROSSES_MARGIN, final_return, interval_curves
from tabular_fdiv.paper.mujoco import (PAPER_MUJOCO, REFERENCE_BUDGET, alpha_ablation, compare_final_returns,
                                       mujoco_verdict)
from tabular_fdiv_cli.app import app

runner = CliRunner()


# ------------------------------------------------------------------ synthetic logs with a known answer
def write_run(path: Path, task: str, div: str, seed: int, returns: list[float], *, every: int = 1000,
              **cfg: object) -> Path:
    path.mkdir(parents=True)
    config = {"env": task, "divergence": div, "seed": seed, "alpha": 0.2, "timesteps": every * len(returns),
              "imitation_scale": "running", "shift": True, "n_envs": 1, "reward_timing": "rollout", **cfg}
    (path / "config.json").write_text(json.dumps(config))
    with open(path / "progress.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for k, r in enumerate(returns, 1):
            w.writerow([k * every, r, 0.0, 0.0])
    return path


def curve(final: float, n: int = 20, start: float = 0.0) -> list[float]:
    """A curve rising to ``final``, flat over its last 30% (so the final return is exactly ``final`` and the
    run has converged: its slope over the last 20% is 0)."""
    flat = max(2, round(0.3 * n))
    rise = list(np.linspace(start, final, n - flat + 1))
    return rise + [final] * (flat - 1)


@pytest.fixture
def results(tmp_path: Path) -> Path:
    root = tmp_path / "results"
    finals = {  # task: (rkl seeds, js seeds)
        "Hopper-v5": ([3000, 3100, 3050], [2000, 2100, 2050]),     # better, as the paper says
        "Walker2d-v5": ([2000, 2040, 2020], [2010, 2030, 2050]),   # similar (within its margin), as the paper says
        "Reacher-v5": ([-40, -42, -41], [-10, -11, -12]),          # worse: the paper says similar
        "Ant-v5": ([900], [500]),                                  # one seed: undecided
        "InvertedPendulum-v5": ([10, 11], [10, 11]),               # not in the paper
    }
    for task, (rkl, js) in finals.items():
        for div, xs in (("rkl", rkl), ("js", js)):
            for s, f in enumerate(xs):
                write_run(root / task / f"{div}-seed{s}", task, div, s, curve(float(f)))
    write_expert(root, "Walker2d-v5", 4000.0, 0.0)  # margin 5% of 4000: 200
    return root


def write_expert(root: Path, task: str, expert: float, random: float) -> None:
    """``root/task/expert/expert.json``: the task's references, so its readings have a margin."""
    (root / task / "expert").mkdir(parents=True, exist_ok=True)
    (root / task / "expert" / "expert.json").write_text(json.dumps({"expert_return": expert,
                                                                   "random_return": random}))


def test_final_return_is_the_mean_of_the_last_tenth(tmp_path: Path) -> None:
    run = write_run(tmp_path / "r", "Hopper-v5", "rkl", 0, list(range(1, 21)))  # last 2 of 20: 19, 20
    assert final_return(run) == pytest.approx(19.5)
    run = write_run(tmp_path / "s", "Hopper-v5", "rkl", 0, [1.0, 2.0, 3.0])  # ceil(0.3) = 1 point
    assert final_return(run) == 3.0
    run = write_run(tmp_path / "t", "Hopper-v5", "rkl", 0, [math.nan] * 5)  # no episode finished
    assert math.isnan(final_return(run))


def test_verdict_on_synthetic_logs(results: Path) -> None:
    rows = {r["task"]: r for r in compare_final_returns(results)}
    assert rows["Hopper-v5"]["reading"] == "better" and rows["Hopper-v5"]["agrees"] is True
    assert rows["Hopper-v5"]["difference"] == pytest.approx(1000.0)
    lo, hi = rows["Hopper-v5"]["interval"]
    assert 900 <= lo < 1000 < hi <= 1100  # the bootstrap of 3 seeds each stays within the seeds' spread
    assert rows["Walker2d-v5"]["reading"] == "similar" and rows["Walker2d-v5"]["agrees"] is True
    assert -200 <= rows["Walker2d-v5"]["interval"][0] < 0 < rows["Walker2d-v5"]["interval"][1] <= 200  # ±margin
    assert rows["Walker2d-v5"]["margin"] == pytest.approx(200.0) and rows["Reacher-v5"]["margin"] == 0.0
    assert rows["Reacher-v5"]["reading"] == "worse" and rows["Reacher-v5"]["agrees"] is False
    assert rows["Ant-v5"]["reading"] == "undecided" and rows["Ant-v5"]["agrees"] is None  # no verdict from one seed
    assert rows["InvertedPendulum-v5"]["paper"] is None and rows["InvertedPendulum-v5"]["agrees"] is None
    assert rows["Hopper-v5"]["steps"] == 20_000 and rows["Hopper-v5"]["budget_fraction"] == 20_000 / REFERENCE_BUDGET
    assert rows["Hopper-v5"]["seeds"] == {"rkl": [0, 1, 2], "js": [0, 1, 2]}
    v = mujoco_verdict(results)
    assert v["verdict"] == "partly"
    assert v["holds_on"] == ["Hopper-v5", "Walker2d-v5"] and v["differs_on"] == ["Reacher-v5"]
    assert v["undecided_on"] == ["Ant-v5"] and v["missing"] == ["HalfCheetah", "Humanoid"]
    assert v["paper_budget"] is None and v["budget"] == 20_000
    assert "Reacher-v5 (20,000 steps, 3 seeds): RKL - JS -30.0" in v["measured"]
    assert "worse (paper: similar)" in v["measured"]
    assert compare_final_returns(results) == compare_final_returns(results)  # seeded bootstrap: same intervals
    assert set(PAPER_MUJOCO) == {"Ant", "Hopper", "HalfCheetah", "Humanoid", "Reacher", "Walker2d"}


def test_verdict_holds_only_on_all_six_and_undecided_from_one_seed(tmp_path: Path) -> None:
    root = tmp_path / "six"
    for task, paper in PAPER_MUJOCO.items():
        rkl, js = ([10, 11, 12], [0, 1, 2]) if paper == "better" else ([5, 7, 6], [6, 5, 7])
        for div, xs in (("rkl", rkl), ("js", js)):
            for s, f in enumerate(xs):
                write_run(root / task / f"{div}-seed{s}", f"{task}-v5", div, s, curve(float(f)))
        write_expert(root, task, 100.0, 0.0)  # margin 5: the similar tasks' intervals lie within it
    assert mujoco_verdict(root)["verdict"] == "holds" and mujoco_verdict(root)["welch"]["verdict"] == "holds"
    one = tmp_path / "one"
    for div in ("rkl", "js"):
        write_run(one / f"Hopper-{div}", "Hopper-v5", div, 0, curve(1.0))
    assert mujoco_verdict(one)["verdict"] == "undecided"
    assert mujoco_verdict(tmp_path / "six" / "Hopper")["verdict"] == "partly"  # one task of six, agreeing


def test_verdict_refuses_mixed_settings(results: Path) -> None:
    write_run(results / "Hopper-v5" / "rkl-seed9", "Hopper-v5", "rkl", 9, curve(1.0), alpha=0.0)
    with pytest.raises(FdivError, match="mix alpha"):
        compare_final_returns(results)
    with pytest.raises(FdivError, match="not a directory"):
        compare_final_returns(results / "nope")


def test_alpha_ablation_on_synthetic_logs(tmp_path: Path) -> None:
    base, abl = tmp_path / "main", tmp_path / "alpha0"
    finals = {  # (task, divergence): (alpha = 0.2 seeds, alpha = 0 seeds)
        ("Hopper-v5", "rkl"): ([3000, 3100, 3050], [500, 600, 550]),   # stuck without the true reward
        ("Hopper-v5", "js"): ([2000, 2100], [2050, 1950]),             # similar
        ("Reacher-v5", "rkl"): ([-20, -21], [-8, -9]),                 # higher without it
        ("Reacher-v5", "js"): ([-9, -10], [-9]),                       # one seed: undecided
    }
    for (task, div), (hi, lo) in finals.items():
        for root, xs, alpha in ((base, hi, 0.2), (abl, lo, 0.0)):
            for s, f in enumerate(xs):
                write_run(root / task / f"{div}-seed{s}", task, div, s, curve(float(f)), alpha=alpha)
    write_run(base / "Ant-v5" / "rkl-seed0", "Ant-v5", "rkl", 0, curve(1.0))  # not in the ablation: left out
    (abl / "Hopper-v5" / "expert").mkdir()
    (abl / "Hopper-v5" / "expert" / "expert.json").write_text(json.dumps({"expert_return": 3200.0,
                                                                         "random_return": 200.0}))
    v = alpha_ablation(abl, base)
    rows = {(r["task"], r["divergence"]): r for r in v["rows"]}
    assert list(rows) == [("Hopper-v5", "js"), ("Hopper-v5", "rkl"), ("Reacher-v5", "js"), ("Reacher-v5", "rkl")]
    r = rows[("Hopper-v5", "rkl")]
    assert r["reading"] == "stuck" and r["difference"] == pytest.approx(2500.0)
    assert 2400 <= r["interval"][0] < 2500 < r["interval"][1] <= 2600
    assert r["score"] == pytest.approx({"ablation": 350.0 / 3000.0, "baseline": 2850.0 / 3000.0})
    assert r["alpha"] == {"ablation": 0.0, "baseline": 0.2} and r["seeds"]["baseline"] == [0, 1, 2]
    assert rows[("Hopper-v5", "js")]["reading"] == "similar"
    assert rows[("Reacher-v5", "rkl")]["reading"] == "higher" and rows[("Reacher-v5", "rkl")]["score"] is None
    assert rows[("Reacher-v5", "js")]["reading"] == "undecided"  # no verdict from one seed
    assert v["verdict"] == "partly" and v["stuck_on"] == ["Hopper-v5 rkl"]
    assert "Hopper-v5 rkl (20,000 steps, 3 seeds): alpha 0.2 - alpha 0 +2.5e+03" in v["measured"]
    assert alpha_ablation(abl / "Hopper-v5" / "rkl-seed0", base)["verdict"] == "undecided"  # one run: one seed
    walker = write_run(tmp_path / "w" / "js-seed0", "Walker2d-v5", "js", 0, curve(1.0), alpha=0.0)
    with pytest.raises(FdivError, match="share no"):  # one side missing: refused, not "not run"
        alpha_ablation([walker], base)
    assert alpha_ablation([abl / "Hopper-v5" / f"rkl-seed{s}" for s in range(3)], base)["verdict"] == "holds"
    with pytest.raises(FdivError, match="must be below the baseline"):
        alpha_ablation(base, abl)
    write_run(abl / "Hopper-v5" / "rkl-seed7", "Hopper-v5", "rkl", 7, curve(1.0), alpha=0.0, imitation_scale="raw")
    with pytest.raises(FdivError, match="ablation: the runs of Hopper-v5 mix imitation_scale"):
        alpha_ablation(abl, base)
    shutil.rmtree(abl / "Hopper-v5" / "rkl-seed7")
    nul = tmp_path / "nul"
    write_run(nul / "Hopper-v5" / "rkl-seed0", "Hopper-v5", "rkl", 0, curve(1.0), alpha=None)
    with pytest.raises(FdivError, match=r"config.json: alpha: must be a number in \[0, 1\] \(got null\)"):
        alpha_ablation(nul, base)
    other = tmp_path / "raw"
    write_run(other / "Hopper-v5" / "rkl-seed0", "Hopper-v5", "rkl", 0, curve(1.0), alpha=0.0, imitation_scale="raw")
    with pytest.raises(FdivError, match="differ in imitation_scale"):
        alpha_ablation(other, base)
    res = runner.invoke(app, ["mujoco", "ablation", "--results", str(abl), "--baseline", str(base), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["verdict"] == "partly" and doc["rows"][2]["interval"] == [None, None]
    table = runner.invoke(app, ["mujoco", "ablation", "--results", str(abl), "--baseline", str(base)],
                          env={"COLUMNS": "200"})
    assert table.exit_code == 0 and "verdict partly" in table.stdout and "0.12 / 0.95" in table.stdout
    assert "| stuck" in table.stdout.replace("│", "|")
    res = runner.invoke(app, ["mujoco", "ablation", "--results", str(abl), "--baseline", str(tmp_path / "nope")])
    assert res.exit_code == 2 and res.stderr.startswith("error: baseline:") and not res.stdout


def test_mujoco_tables_and_ablation_claim_from_logs(tmp_path: Path) -> None:
    from tabular_fdiv.paper.mujoco import mujoco_markdown, run_speeds
    from tabular_fdiv.paper.reproduce import _mujoco_ablation_claim

    root = tmp_path / "mujoco"
    assert _mujoco_ablation_claim(root / "main")["verdict"] == "not run"
    for div, (hi, lo) in {"rkl": ([100, 110], [10, 12]), "js": ([90, 95], [91, 94])}.items():
        for s in range(2):
            write_run(root / "main" / "Hopper-v5" / f"{div}-seed{s}", "Hopper-v5", div, s, curve(float(hi[s])))
            write_run(root / "alpha0" / "Hopper-v5" / f"{div}-seed{s}", "Hopper-v5", div, s, curve(float(lo[s])),
                      alpha=0.0)
    (root / "main" / "Hopper-v5" / "expert").mkdir()
    (root / "main" / "Hopper-v5" / "expert" / "expert.json").write_text(json.dumps(
        {"env": "Hopper-v5", "timesteps": 1000, "expert_return": 110.0, "expert_return_std": 1.0,
         "random_return": 10.0, "demo_pairs": 5, "learn_s": 90.0}))
    c = _mujoco_ablation_claim(root / "main")
    assert c["verdict"] == "partly" and c["where_holds"] == "Hopper-v5 rkl"
    assert c["readings"] == {"total": 2, "holds": 1, "decided": 2, "ties": 0}
    md = mujoco_markdown(root)
    # the expert against random and the public reference (tianshou's SAC, 3542.2 on Hopper); minutes
    assert "| Hopper-v5 | PPO | 1,000 | 110.00 ± 1.00 | 10.00 | 3542.2 | 0.03 (short) | 5 | 2 |" in md
    assert "**raw** (raw imitation scale, the paper's formula as printed, alpha = 0.2): not run." in md
    row = next(line for line in md.splitlines()
               if line.startswith("| Hopper-v5 | rkl | 20,000 | 2/2 | 11 | 105 | +94 |"))
    assert row.endswith("| 0.01 / 0.95 |") and row.count("]: stuck") == 2  # bootstrap and Welch both
    assert "| Hopper-v5 | 20,000 | 2/2 | 2/2 | 105 (100 / 110) | 92.5 (90 / 95) |" in md  # converged 2/2
    assert md == mujoco_markdown(root)  # seeded bootstraps
    assert run_speeds(root / "main")[0]["steps_per_s"] is None  # these logs have no elapsed_s


def test_welch_interval_against_a_hand_computation_and_the_bootstrap(tmp_path: Path) -> None:
    from scipy.stats import ttest_ind

    from tabular_fdiv.mujoco.runlogs import welch_interval

    a, b = np.array([1442.0, 1348.0, 1618.0]), np.array([1530.0, 1620.0, 1688.0])
    for x, y, level in ((a, b, 0.95), (a, b[:2], 0.9), (np.array([-8.3, -8.5]), np.array([-7.9, -7.7, -9.1]), 0.99)):
        ref = ttest_ind(x, y, equal_var=False).confidence_interval(level)  # scipy's Welch test
        assert welch_interval(x, y, level) == pytest.approx((ref.low, ref.high), rel=1e-12)
    assert welch_interval(np.array([2.0, 2.0]), np.array([1.0, 1.0]), 0.95) == (1.0, 1.0)  # no spread: the point
    assert welch_interval([1, 2], [3, 4], 0.95) == pytest.approx(tuple(ttest_ind([1, 2], [3, 4], equal_var=False)
                                                                       .confidence_interval(0.95)))
    for args, match in ((([1.0], [1.0, 2.0], 0.95), "a: needs two"), (([1.0, 2.0], [1.0, math.nan], 0.95), "b: needs"),
                        (([1.0, 2.0], [1.0, 2.0], 1.0), "level")):
        with pytest.raises(FdivError, match=match):
            welch_interval(*args)
    # three seeds a side: the bootstrap excludes 0 where Welch's interval does not (its resampled means of
    # {10, 11, 30} never go below 10)
    root = tmp_path / "r"
    for div, xs in (("rkl", np.array([10.0, 11.0, 30.0])), ("js", np.array([0.0, 1.0, 2.0]))):
        for s, f in enumerate(xs):
            write_run(root / "Hopper-v5" / f"{div}-seed{s}", "Hopper-v5", div, s, curve(float(f)))
    row = compare_final_returns(root)[0]
    assert row["reading"] == "better" and row["welch_reading"] == CROSSES_MARGIN  # no references: no tie shown
    assert row["welch_interval"][0] < 0 < row["interval"][0] < row["interval"][1] < row["welch_interval"][1]
    v = mujoco_verdict(root)
    assert v["verdict"] == "partly" and v["holds_on"] == ["Hopper-v5"]  # better, as the paper says
    assert v["welch"] == {"verdict": "undecided", "holds_on": [], "differs_on": []}  # across the margin
    assert "Welch t [" in v["measured"] and f"{CROSSES_MARGIN} (paper: better)" in v["measured"]
    # a row's interval does not depend on the other rows (one generator per row)
    for div in ("rkl", "js"):
        write_run(root / "Ant-v5" / f"{div}-seed0", "Ant-v5", div, 0, curve(1.0))
    assert compare_final_returns(root)[1]["interval"] == row["interval"]


def test_interval_curves_mean_and_t_band(tmp_path: Path) -> None:
    runs = [write_run(tmp_path / f"r{s}", "Hopper-v5", "rkl", s, [math.nan, 1.0 + s, 2.0 + s]) for s in range(3)]
    runs.append(write_run(tmp_path / "one", "Hopper-v5", "js", 0, [math.nan, 5.0, 6.0]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy warning on the all-nan first point
        c = interval_curves(runs)
    steps, mean, half = c["Hopper-v5"]["rkl"]
    assert list(steps) == [1000, 2000, 3000]
    assert math.isnan(mean[0]) and mean[1:] == pytest.approx([2.0, 3.0])
    from scipy.stats import t

    assert half[1:] == pytest.approx([t.ppf(0.975, 2) * 1.0 / math.sqrt(3)] * 2)  # sd 1 over 3 seeds
    _, mean1, half1 = c["Hopper-v5"]["js"]
    assert mean1[1:] == pytest.approx([5.0, 6.0]) and np.isnan(half1).all()  # one seed: no band


def test_compare_and_plot_commands(results: Path, tmp_path: Path) -> None:
    res = runner.invoke(app, ["mujoco", "compare", "--results", str(results), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["verdict"] == "partly" and {r["task"]: r["reading"] for r in doc["tasks"]}["Ant-v5"] == "undecided"
    assert next(r for r in doc["tasks"] if r["task"] == "Ant-v5")["interval"] == [None, None]
    table = runner.invoke(app, ["mujoco", "compare", "--results", str(results)])
    assert table.exit_code == 0 and "partly" in table.stdout
    fig = tmp_path / "fig.png"
    res = runner.invoke(app, ["mujoco", "plot", "--results", str(results), "--out", str(fig), "--json"])
    assert res.exit_code == 0, res.output
    assert len(json.loads(res.stdout)["runs"]) == 24 and fig.stat().st_size > 1000
    res = runner.invoke(app, ["mujoco", "plot", "--results", str(tmp_path / "empty"), "--out", str(fig)])
    assert res.exit_code == 2 and "not a directory" in res.stderr


# ------------------------------------------------------------------ the plan and run states (no Ray)
def test_plan_layout_and_bad_input(tmp_path: Path) -> None:
    plan = plan_sweep(["Hopper-v5", "Ant-v5"], ["rkl", "js"], [0, 1, 2], 1000, tmp_path)
    assert len(plan.runs) == 12 and [e.task for e in plan.experts] == ["Hopper-v5", "Ant-v5"]
    r = plan.runs[0]
    assert Path(r.out) == tmp_path / "Hopper-v5" / "rkl-seed0"
    assert Path(r.demos).parent == tmp_path / "Hopper-v5" / "expert"
    assert plan.experts[0].timesteps == 1000 and r.imitation_scale == "running" and r.alpha == 0.2
    for args, match in ((([], ["rkl"], [0], 10), "tasks: name at least one"),
                        ((["A-v1"], ["rkl", "rkl"], [0], 10), "divergences: given twice"),
                        ((["A-v1"], ["nope"], [0], 10), "nope"),
                        ((["A-v1"], ["rkl"], [-1], 10), "seeds: must be an integer >= 0"),
                        ((["A-v1"], ["rkl"], [0], 0), "timesteps: must be an integer >= 1"),
                        ((["../x"], ["rkl"], [0], 10), "tasks: not a task id")):
        with pytest.raises(FdivError, match=match):
            plan_sweep(*args, tmp_path)
    with pytest.raises(FdivError, match="imitation_scale"):
        plan_sweep(["A-v1"], ["rkl"], [0], 10, tmp_path, imitation_scale="std")
    with pytest.raises(FdivError, match="alpha"):
        plan_sweep(["A-v1"], ["rkl"], [0], 10, tmp_path, alpha=1.5)


def test_run_states(tmp_path: Path) -> None:
    plan = plan_sweep(["Hopper-v5"], ["rkl"], [0], 3000, tmp_path)
    spec = plan.runs[0]
    assert run_state(spec) == ("new", 0)
    write_run(Path(spec.out), "Hopper-v5", "rkl", 0, [1.0, 2.0])  # 2,000 of 3,000 steps, no checkpoint
    with pytest.raises(FdivError, match="without a checkpoint"):  # a committed log is never started over
        run_state(spec)
    (Path(spec.out) / "checkpoint.zip").write_bytes(b"x")
    (Path(spec.out) / "discriminator.pt").write_bytes(b"x")
    assert run_state(spec) == ("resume", 2000)
    done = plan_sweep(["Hopper-v5"], ["rkl"], [0], 2000, tmp_path).runs[0]
    assert run_state(done) == ("done", 2000)
    other = plan_sweep(["Hopper-v5"], ["rkl"], [0], 2000, tmp_path, alpha=0.0).runs[0]
    with pytest.raises(FdivError, match="started with alpha=0.2, not 0.0"):
        run_state(other)
    with pytest.raises(FdivError, match="started with alpha=0.2"):
        run_sweep(plan_sweep(["Hopper-v5"], ["rkl"], [0], 2000, tmp_path, alpha=0.0))


def test_expert_states(tmp_path: Path) -> None:
    expert = plan_sweep(["Hopper-v5"], ["rkl"], [0], 3000, tmp_path, expert_timesteps=4096).experts[0]
    out = Path(expert.out)
    assert expert_state(expert) == ("new", 0)
    out.mkdir(parents=True)
    (out / "expert-config.json").write_text(json.dumps({"env": "Hopper-v5", "seed": 0, "n_steps": 2048}))
    (out / "expert-progress.csv").write_text("steps,mean_true_return,elapsed_s\n2048,10.0,3.0\n")
    assert expert_state(expert) == ("new", 0)  # no checkpoint yet
    (out / "expert-checkpoint.zip").write_bytes(b"x")
    assert expert_state(expert) == ("resume", 2048)
    (out / "expert-config.json").write_text(json.dumps({"env": "Hopper-v5", "seed": 3, "n_steps": 2048}))
    with pytest.raises(FdivError, match="started with seed=3, not 0"):
        expert_state(expert)
    with pytest.raises(FdivError, match="started with seed=3"):  # refused before any work
        run_sweep(plan_sweep(["Hopper-v5"], ["rkl"], [0], 3000, tmp_path))
    (out / "expert.json").write_text("{}")
    (out / "demos.npz").write_bytes(b"x")
    assert expert_state(expert) == ("done", 4096)


def test_sweep_command_bad_input(tmp_path: Path) -> None:
    pytest.importorskip("gymnasium")
    base = ["mujoco", "sweep", "--timesteps", "10", "--out", str(tmp_path / "s")]
    for extra, match in ((["--tasks", "Nope-v0"], "Nope-v0"),
                         (["--tasks", "Hopper-v5,"], "tasks: must be a comma-separated list"),
                         (["--tasks", "Hopper-v5", "--seeds", "0,x"], "seeds: must be an integer"),
                         (["--tasks", "Hopper-v5", "--imitation-scale", "std"], "imitation_scale"),
                         (["--tasks", "Hopper-v5", "--address", "h:1", "--num-cpus", "2"], "num_cpus")):
        res = runner.invoke(app, base + extra)
        assert res.exit_code == 2 and match in res.stderr, (extra, res.output)
    assert not (tmp_path / "s").exists()


# ------------------------------------------------------------------ the sweep on a local Ray
@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    pytest.importorskip("torch")
    pytest.importorskip("gymnasium")
    pytest.importorskip("stable_baselines3")
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
             configure_logging=True, logging_level="warning")
    yield ray
    ray.shutdown()


def test_sweep_runs_skips_and_resumes_on_local_ray(local_ray, tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    plan = plan_sweep(["InvertedPendulum-v5"], ["rkl", "js"], [0, 1], 2048, out, expert_timesteps=2048,
                      expert_episodes=2)
    assert local_ray.cluster_resources()["CPU"] == 2
    events: list[dict] = []
    s1 = run_sweep(plan, on_event=events.append)
    assert s1["counts"]["done"] == 4 and s1["counts"]["failed"] == 0, s1
    assert s1["experts"][0]["state"] == "done" and s1["experts"][0]["expert_return"] is not None
    chunks = [e for e in events if e["event"] == "chunk"]
    # one 2,048-step chunk each, the expert's too
    assert sorted(e["run"] for e in chunks) == sorted([r.name for r in plan.runs] + ["InvertedPendulum-v5/expert"])
    assert [int(row["steps"]) for row in csv.DictReader(open(out / "InvertedPendulum-v5" / "expert"
                                                             / "expert-progress.csv"))] == [2048]
    assert all(e["steps"] == 2048 and e["timesteps"] == 2048 for e in chunks)
    # the expert ran before any run started
    order = [(e["run"], e["state"]) for e in events if e["event"] == "state"]
    assert order.index(("InvertedPendulum-v5/expert", "done")) < min(
        i for i, (run, st) in enumerate(order) if st == "running" and not run.endswith("expert"))
    # never more runs at once than CPUs (a worker blocked in ray.get lends its CPU to another task)
    start = {e["run"]: e["time"] for e in events if e["event"] == "state" and e["state"] == "running"}
    end = {e["run"]: e["time"] for e in events if e["event"] == "end"}
    assert set(start) == set(end) == {r.name for r in plan.runs} | {"InvertedPendulum-v5/expert"}
    assert max(sum(start[r] <= start[q] < end[r] for r in start) for q in start) <= 2
    for r in plan.runs:
        d = Path(r.out)
        assert {"config.json", "progress.csv", "checkpoint.zip", "discriminator.pt"} <= {p.name for p in d.iterdir()}
        assert json.loads((d / "config.json").read_text())["imitation_scale"] == "running"
    stamps = {r.name: (Path(r.out) / "progress.csv").stat().st_mtime_ns for r in plan.runs}

    # the same sweep again: everything skipped, nothing written (the command line, as JSON)
    res = runner.invoke(app, ["mujoco", "sweep", "--tasks", "InvertedPendulum-v5", "--divergences", "rkl,js",
                              "--seeds", "0,1", "--timesteps", "2048", "--expert-timesteps", "2048",
                              "--expert-episodes", "2", "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["counts"]["skipped"] == 4 and doc["experts"][0]["state"] == "skipped"
    assert {r["run"]: (Path(r["out"]) / "progress.csv").stat().st_mtime_ns for r in doc["runs"]} == stamps

    # one run deleted: only that one is redone
    gone = plan.runs[3]
    shutil.rmtree(gone.out)
    s3 = run_sweep(plan)
    states = {r["run"]: r["state"] for r in s3["runs"]}
    assert states == {r.name: ("done" if r is gone else "skipped") for r in plan.runs}
    assert s3["experts"][0]["state"] == "skipped"
    assert all((Path(r.out) / "progress.csv").stat().st_mtime_ns == stamps[r.name] for r in plan.runs if r is not gone)
    assert [int(row["steps"]) for row in csv.DictReader(open(Path(gone.out) / "progress.csv"))] == [2048]
    # a run that fails in its worker: failed in the summary (never overwritten by its late events), with its end
    bad = tmp_path / "bad"
    (bad / "InvertedPendulum-v5" / "expert").mkdir(parents=True)
    (bad / "InvertedPendulum-v5" / "expert" / "expert.json").write_text("{}")
    (bad / "InvertedPendulum-v5" / "expert" / "demos.npz").write_bytes(b"not a zip file")
    events = []
    s4 = run_sweep(plan_sweep(["InvertedPendulum-v5"], ["rkl"], [0], 2048, bad, expert_timesteps=2048,
                              expert_episodes=2), on_event=events.append)
    assert s4["counts"]["failed"] == 1 and s4["runs"][0]["state"] == "failed" and s4["runs"][0]["error"]
    assert [e["event"] for e in events if e["run"] == "InvertedPendulum-v5/rkl-seed0"].count("end") == 1
    v = mujoco_verdict(out)
    assert v["verdict"] == "not run"  # InvertedPendulum is none of the paper's tasks
    row = compare_final_returns(out)[0]  # 2 seeds each: decided at the budget, unless a run still moves
    assert row["reading_at_budget"] in ("better", "similar", "worse")
    assert row["reading"] in (row["reading_at_budget"], "undecided (not converged)")


def test_sweep_until_converged_continues_runs_in_place(local_ray, tmp_path: Path) -> None:
    from tabular_fdiv.mujoco.ray_sweep import CONVERGENCE_LOG, run_until_converged

    plan = plan_sweep(["InvertedPendulum-v5"], ["rkl"], [0], 1024, tmp_path, expert_timesteps=2048,
                      expert_episodes=1)
    rounds = []
    s = run_until_converged(plan, max_timesteps=3072, grow=1024, on_round=rounds.append)
    c = json.loads((Path(plan.runs[0].out) / CONVERGENCE_LOG).read_text())
    assert c["stopped"] in ("converged", "cap") and c["max_timesteps"] == 3072
    e = json.loads((Path(plan.experts[0].out) / "expert.json").read_text())  # the references it used, recorded
    assert (c["expert_return"], c["random_return"]) == (e["expert_return"], e["random_return"])
    assert c["span"] == abs(e["expert_return"] - e["random_return"]) and c["reference_source"].endswith("expert.json")
    assert s["rounds"] == len(rounds) >= 1 and s["convergence"][plan.runs[0].name]["stopped"] == c["stopped"]
    if c["stopped"] == "cap":  # continued in place from its checkpoint, one log
        assert c["steps"] >= 3072 and len(rounds) == 3
    with pytest.raises(FdivError, match="max_timesteps: must be at least"):
        run_until_converged(plan, max_timesteps=10)


def test_sweep_resumes_an_interrupted_expert(local_ray, tmp_path: Path) -> None:
    from tabular_fdiv.mujoco import training as deep

    class Stop(Exception):
        pass

    def stop_at_second(row: dict) -> None:
        if row["steps"] == 4096:
            raise Stop  # the second rollout is logged, not trained on: the checkpoint is at 2,048

    plan = plan_sweep(["InvertedPendulum-v5"], ["rkl"], [0], 2048, tmp_path, expert_timesteps=4096,
                      expert_episodes=1)
    with pytest.raises(Stop):
        deep.train_expert("InvertedPendulum-v5", timesteps=4096, out=plan.experts[0].out, episodes=1,
                          checkpoint_every_s=0, on_chunk=stop_at_second)
    assert expert_state(plan.experts[0]) == ("resume", 4096)  # the log runs ahead of the checkpoint
    s = run_sweep(plan)
    assert s["experts"][0]["state"] == "done" and s["counts"]["done"] == 1, s
    assert s["experts"][0]["resumed_from"] == 2048  # the worker's word, not the log's guess
    assert json.loads((Path(plan.experts[0].out) / "expert.json").read_text())["resumed_from"] == 2048


# ------------------------------------------------------------------ the boundary: logs, tasks, run directories
def _cli(*args: str):
    return runner.invoke(app, ["mujoco", *args])


def _one_error_line(res, field: str) -> None:
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith(f"error: {field}") and res.stderr.count("\n") == 1, res.stderr
    assert "Traceback" not in res.stderr and not res.stdout


def _seed_zero(path: Path) -> Path:
    run = write_run(path, "Hopper-v5", "rkl", 0, [1.0])
    cfg = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps(dict(cfg, seed="zero")))
    return run


def test_logs_are_validated_on_load(tmp_path: Path) -> None:
    from tabular_fdiv.mujoco.runlogs import load_config, load_curves

    down = write_run(tmp_path / "down", "Hopper-v5", "rkl", 0, [1.0, 2.0, 3.0])
    (down / "progress.csv").write_text("steps,mean_true_return,discriminator_objective,divergence_estimate\n"
                                       "2000,1,0,0\n1000,2,0,0\n")
    with pytest.raises(FdivError, match="steps must increase"):
        load_curves(down)
    neg = write_run(tmp_path / "neg", "Hopper-v5", "rkl", 0, [1.0])
    (neg / "progress.csv").write_text("steps,mean_true_return,discriminator_objective,divergence_estimate\n-5,1,0,0\n")
    with pytest.raises(FdivError, match="finite and positive"):
        load_curves(neg)
    inf = write_run(tmp_path / "inf", "Hopper-v5", "rkl", 0, [math.inf, math.inf])
    with pytest.raises(FdivError, match="mean_true_return must be finite"):
        load_curves(inf)
    gap = write_run(tmp_path / "gap", "Hopper-v5", "rkl", 0, [1.0, math.nan, 2.0])
    with pytest.raises(FdivError, match="nan after a finished episode"):
        load_curves(gap)
    assert len(load_curves(write_run(tmp_path / "lead", "Hopper-v5", "rkl", 0, [math.nan, 1.0]))["steps"]) == 2
    zero = _seed_zero(tmp_path / "zero")
    with pytest.raises(FdivError, match=r'seed: must be an integer in \[0, 4294967295\] \(got "zero"\)'):
        load_config(zero)
    lake = write_run(tmp_path / "lake", "FrozenLake-v1", "rkl", 0, [1.0])
    with pytest.raises(FdivError, match="not a supported MuJoCo task"):
        load_config(lake)


def test_compare_ablation_plot_refuse_bad_folders(tmp_path: Path, results: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    _one_error_line(_cli("compare", "--results", str(empty)), "runs: no logged runs")
    _one_error_line(_cli("ablation", "--results", str(empty), "--baseline", str(results)), "ablation: no logged runs")
    _one_error_line(_cli("plot", "--results", str(empty), "--out", str(tmp_path / "f.png")), "results: no logged")
    only = tmp_path / "only"
    for s in range(2):
        write_run(only / "Hopper-v5" / f"rkl-seed{s}", "Hopper-v5", "rkl", s, curve(1.0))
    res = _cli("compare", "--results", str(only))
    _one_error_line(res, "runs: Hopper-v5 has runs of rkl only")
    lake = tmp_path / "lake"
    write_run(lake / "r", "FrozenLake-v1", "rkl", 0, curve(1.0))
    _one_error_line(_cli("compare", "--results", str(lake)), "runs: ")
    assert "not a supported MuJoCo task" in _cli("compare", "--results", str(lake)).stderr
    bad = tmp_path / "bad"
    for div in ("rkl", "js"):
        write_run(bad / "Hopper-v5" / f"{div}-seed0", "Hopper-v5", div, 0, [1.0, math.inf])
    res = _cli("compare", "--results", str(bad))
    _one_error_line(res, "runs: ")
    assert "progress.csv: mean_true_return must be finite" in res.stderr  # names the file
    _one_error_line(_cli("plot", "--results", str(bad), "--out", str(tmp_path / "g.png")), "runs: ")


def test_plot_never_overwrites_without_force(tmp_path: Path, results: Path) -> None:
    fig = tmp_path / "fig.png"
    fig.write_bytes(b"mine")
    res = _cli("plot", "--results", str(results / "Hopper-v5"), "--out", str(fig))
    _one_error_line(res, "out: the figure exists")
    assert fig.read_bytes() == b"mine"
    res = _cli("plot", "--results", str(results / "Hopper-v5"), "--out", str(fig), "--force")
    assert res.exit_code == 0, res.output
    assert fig.read_bytes()[:4] == b"\x89PNG" and not list(tmp_path.glob(".fig-*"))


def test_run_dir_state_never_loses_a_run(tmp_path: Path) -> None:
    from tabular_fdiv.mujoco.runlogs import RESUME_KEYS, run_dir_state

    cfg = {"env": "Hopper-v5", "divergence": "rkl", "alpha": 0.2, "seed": 0, "shift": True,
           "imitation_scale": "running", "n_envs": 1, "reward_timing": "rollout"}
    assert set(cfg) == set(RESUME_KEYS)
    assert run_dir_state(tmp_path / "fresh", cfg, timesteps=10) == ("new", 0)
    js = write_run(tmp_path / "js", "Hopper-v5", "js", 0, [1.0, 2.0, 3.0])  # a finished run, no checkpoint
    before = (js / "progress.csv").read_text()
    with pytest.raises(FdivError, match="started with divergence='js', not 'rkl'"):
        run_dir_state(js, cfg, timesteps=64)
    assert (js / "progress.csv").read_text() == before
    same = dict(cfg, divergence="js")
    assert run_dir_state(js, same, timesteps=3000) == ("done", 3000)  # finished: reported, not retrained
    with pytest.raises(FdivError, match="without a checkpoint"):
        run_dir_state(js, same, timesteps=5000)
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(FdivError, match="an existing file"):
        run_dir_state(f, cfg, timesteps=10)
    assert f.read_text() == "x"
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("keep")
    with pytest.raises(FdivError, match="non-empty directory"):
        run_dir_state(other, cfg, timesteps=10)
    zero = _seed_zero(tmp_path / "zero")
    with pytest.raises(FdivError, match='got "zero"'):
        run_dir_state(zero, cfg, timesteps=10)
    assert run_dir_state(js, cfg, timesteps=64, force=True) == ("new", 0)  # --force replaces the run's files
    assert not (js / "progress.csv").exists() and not (js / "config.json").exists()
    assert run_dir_state(f, cfg, timesteps=10, force=True) == ("new", 0) and not f.exists()
    assert run_dir_state(other, cfg, timesteps=10, force=True) == ("new", 0) and (other / "notes.txt").exists()


def test_train_and_expert_refuse_before_any_work(tmp_path: Path) -> None:
    pytest.importorskip("gymnasium")
    demos = tmp_path / "demos.npz"
    np.savez(demos, observations=np.zeros((4, 11), np.float32), actions=np.zeros((4, 3), np.float32))
    js = write_run(tmp_path / "hopper-js", "Hopper-v5", "js", 0, [1.0, 2.0, 3.0])
    before = {p.name: p.read_bytes() for p in js.iterdir()}
    base = ["train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos", str(demos), "--timesteps", "64"]
    _one_error_line(_cli(*base, "--out", str(js)), "out: ")  # the lost run
    assert {p.name: p.read_bytes() for p in js.iterdir()} == before
    f = tmp_path / "a-file"
    f.write_text("x")
    _one_error_line(_cli(*base, "--out", str(f)), "out: an existing file")
    _one_error_line(_cli("expert", "--env", "Hopper-v5", "--timesteps", "64", "--out", str(f)), "out: an existing file")
    _one_error_line(_cli("expert", "--env", "FrozenLake-v1", "--timesteps", "64", "--out", str(tmp_path / "e")),
                    "env: not a supported MuJoCo task")
    _one_error_line(_cli("train", "--env", "FrozenLake-v1", "--divergence", "rkl", "--demos", str(demos),
                         "--timesteps", "64", "--out", str(tmp_path / "t")), "env: not a supported MuJoCo task")
    _one_error_line(_cli("expert", "--env", "Hopper-v5", "--timesteps", "64", "--algo", "td3", "--out",
                         str(tmp_path / "e")), "algo: must be one of ppo, sac")
    _one_error_line(_cli("sweep", "--tasks", "Hopper-v5,FrozenLake-v1", "--timesteps", "64", "--out",
                         str(tmp_path / "s")), "tasks: not a supported MuJoCo task")
    _one_error_line(_cli("sweep", "--tasks", "Hopper-v5", "--timesteps", "64", "--out", str(tmp_path / "s"),
                         "--until-converged"), "max_timesteps: ")
    assert not (tmp_path / "e").exists() and not (tmp_path / "t").exists() and not (tmp_path / "s").exists()


def test_convergence_rule_on_synthetic_curves(tmp_path: Path) -> None:
    from tabular_fdiv.mujoco.runlogs import CONVERGENCE_SLOPE_FRACTION, convergence, steps_to_gain

    flat = write_run(tmp_path / "flat", "Hopper-v5", "rkl", 0, curve(100.0))
    c = convergence(flat)
    assert c["converged"] is True and c["reason"] == "slope interval contains 0" and c["slope_per_100k"] == 0.0
    rising = write_run(tmp_path / "rise", "Hopper-v5", "rkl", 0, list(20.0 * np.arange(1, 51)), every=10_000)
    c = convergence(rising)  # +20 per 10k steps = +200 per 100k, exactly linear
    assert c["converged"] is False and c["reason"] == "still rising" and c["slope_per_100k"] == pytest.approx(200.0)
    assert c["points"] == 11  # steps >= 400k of 500k
    # the same slope within the stated fraction of a wide expert - random range: converged
    wide = 200.0 / CONVERGENCE_SLOPE_FRACTION * 1.01
    c = convergence(rising, expert_return=wide, random_return=0.0)
    assert c["converged"] is True and "within 5%" in c["reason"]
    assert convergence(rising, expert_return=100.0, random_return=0.0)["converged"] is False
    g = steps_to_gain(write_run(tmp_path / "g", "Hopper-v5", "rkl", 0, [0, 50, 95, 100, 100, 100, 100, 100, 100, 100]))
    assert g["start"] == 0 and g["final"] == 100 and g["steps"] == 3000  # 95 >= 90 first at the third point
    assert steps_to_gain(write_run(tmp_path / "down", "Hopper-v5", "rkl", 0, [5, 4, 3]))["steps"] is None


def test_compare_says_undecided_where_runs_have_not_converged(tmp_path: Path) -> None:
    root = tmp_path / "r"
    for div, top in (("rkl", 3000.0), ("js", 2000.0)):
        for s in range(3):
            ys = curve(top + 50 * s) if div == "js" else list(np.linspace(0, top + 50 * s, 20))  # rkl still rising
            write_run(root / "Hopper-v5" / f"{div}-seed{s}", "Hopper-v5", div, s, ys)
    row = compare_final_returns(root)[0]
    assert row["reading"] == "undecided (not converged)" and row["reading_at_budget"] == "better"
    assert row["agrees"] is None and sorted(Path(x).name for x in row["unconverged"]) == [
        "rkl-seed0", "rkl-seed1", "rkl-seed2"]
    m, lo, hi = row["steps_to_gain"]["js"]["mean_interval"]
    assert row["steps_to_gain"]["js"]["per_seed"] == [14_000] * 3 and m == 14_000  # 90% first at point 14
    v = mujoco_verdict(root)
    assert v["verdict"] == "undecided" and v["unconverged_on"] == ["Hopper-v5"]
    res = runner.invoke(app, ["mujoco", "compare", "--results", str(root)], env={"COLUMNS": "250"})
    assert res.exit_code == 0, res.output
    assert "Hopper-v5: undecided (not converged): rkl-seed0, rkl-seed1, rkl-seed2" in res.stdout
    assert "still rising" in res.stdout


def _write_weights(run: Path, expert: float, learner: float, offset: float, n: int = 10) -> None:
    from tabular_fdiv.mujoco.runlogs import WEIGHT_COLUMNS, WEIGHTS

    with open(run / WEIGHTS, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(WEIGHT_COLUMNS)
        for k in range(n):
            row = {c: 0.0 for c in WEIGHT_COLUMNS}
            row.update(steps=1000 * (k + 1), update=k, batch=0, loss=0.1, offset=offset,
                       expert_reward_mean=expert, learner_reward_mean=learner)
            w.writerow([row[c] for c in WEIGHT_COLUMNS])


def test_weights_comparison_on_synthetic_logs(tmp_path: Path) -> None:
    from tabular_fdiv.paper.mujoco import weighting_comparison

    root = tmp_path / "w"
    for div, (e, l_, off) in {"rkl": (9.0, 1.0, -1.0), "js": (2.0, 1.0, 0.0)}.items():
        for s in range(3):
            run = write_run(root / "Hopper-v5" / f"{div}-seed{s}", "Hopper-v5", div, s, curve(1.0, n=10))
            _write_weights(run, e + 0.1 * s, l_, off)  # rkl ratio (10 + .1s) / 2 = 5.x; js 2 + .1s
    doc = weighting_comparison(root, phases=2)
    r = doc["rows"][0]
    assert r["rkl"]["mean"] == pytest.approx(5.05) and r["js"]["mean"] == pytest.approx(2.1)
    assert r["reading"] == "higher" and r["difference_interval"][0] > 0
    res = runner.invoke(app, ["mujoco", "weights", "--results", str(root), "--json"])
    assert res.exit_code == 0 and json.loads(res.stdout)["rows"][1]["reading"] == "higher"
    old = tmp_path / "old"
    write_run(old / "Hopper-v5" / "rkl-seed0", "Hopper-v5", "rkl", 0, curve(1.0))
    _one_error_line(runner.invoke(app, ["mujoco", "weights", "--results", str(old)]), "runs: none of the 1 runs")


def test_vanilla_ablation_states_its_settings_and_time_to_threshold(tmp_path: Path) -> None:
    base, van = tmp_path / "main", tmp_path / "vanilla"
    for s in range(2):
        write_run(base / "Hopper-v5" / f"rkl-seed{s}", "Hopper-v5", "rkl", s, curve(3000.0 + s))
        write_run(van / "Hopper-v5" / f"rkl-seed{s}", "Hopper-v5", "rkl", s, curve(500.0 + s), alpha=0.0,
                  shift=False, imitation_scale="raw")
    (base / "Hopper-v5" / "expert").mkdir()
    (base / "Hopper-v5" / "expert" / "expert.json").write_text(json.dumps({"expert_return": 3200.0,
                                                                          "random_return": 200.0}))
    with pytest.raises(FdivError, match="differ in"):  # without --vanilla: an ablation changes alpha only
        alpha_ablation(van, base)
    row = alpha_ablation(van, base, vary=("shift", "imitation_scale"))["rows"][0]
    assert row["settings"] == {"shift": {"ablation": False, "baseline": True},
                               "imitation_scale": {"ablation": "raw", "baseline": "running"}}
    assert row["reading"] == "stuck" and row["threshold"]["return"] == 1700.0
    assert row["threshold"]["ablation"]["reached"] == 0 and row["threshold"]["baseline"]["reached"] == 2
    with pytest.raises(FdivError, match="vary: only shift, imitation_scale"):
        alpha_ablation(van, base, vary=("alpha",))
    res = runner.invoke(app, ["mujoco", "ablation", "--results", str(van), "--baseline", str(base), "--vanilla",
                              "--json"])
    assert res.exit_code == 0 and json.loads(res.stdout)["rows"][0]["threshold"]["baseline"]["steps"][0] > 0


def test_mujoco_outputs_are_checked_by_the_one_writer_before_any_work(tmp_path: Path) -> None:
    """expert, train, sweep and plot refuse an --out that cannot be written (under /proc, an over-long
    name, an empty path) in one line, before any training or drawing: it ended in tracebacks."""
    pytest.importorskip("gymnasium")
    demos = tmp_path / "demos.npz"
    np.savez(demos, observations=np.zeros((4, 11), np.float32), actions=np.zeros((4, 3), np.float32))
    long = str(tmp_path / ("x" * 300))
    runs = write_run(tmp_path / "res" / "hopper-rkl", "Hopper-v5", "rkl", 0, [1.0, 2.0, 3.0]).parent
    train = ["train", "--env", "Hopper-v5", "--divergence", "rkl", "--demos", str(demos), "--timesteps", "64"]
    for out in ("/proc/fdiv-out", long, ""):
        _one_error_line(_cli("expert", "--env", "Hopper-v5", "--timesteps", "64", "--out", out), "out: ")
        _one_error_line(_cli(*train, "--out", out), "out: ")
        _one_error_line(_cli("sweep", "--tasks", "Hopper-v5", "--timesteps", "64", "--out", out), "out: ")
    for out in ("/proc/fdiv-fig.png", long + ".png"):
        _one_error_line(_cli("plot", "--results", str(runs), "--out", out), "out: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demos.npz", "res"]


def test_ablation_says_undecided_where_runs_have_not_converged(tmp_path: Path) -> None:
    """The ablation's reading waits for convergence as compare's does: an alpha = 0 side still falling (or a
    baseline still rising) decides nothing, whatever its interval at the budget."""
    base, abl = tmp_path / "main", tmp_path / "alpha0"
    for s in range(3):
        write_run(base / "Hopper-v5" / f"rkl-seed{s}", "Hopper-v5", "rkl", s, curve(3000.0 + 50 * s))
        falling = list(np.linspace(900.0 - 20 * s, 100.0, 20))  # ends far lower, still falling
        write_run(abl / "Hopper-v5" / f"rkl-seed{s}", "Hopper-v5", "rkl", s, falling, alpha=0.0)
        write_run(base / "Hopper-v5" / f"js-seed{s}", "Hopper-v5", "js", s, curve(2000.0 + 50 * s))
        write_run(abl / "Hopper-v5" / f"js-seed{s}", "Hopper-v5", "js", s, curve(500.0 + 50 * s), alpha=0.0)
    v = alpha_ablation(abl, base)
    rows = {r["divergence"]: r for r in v["rows"]}
    assert rows["rkl"]["reading_at_budget"] == "stuck" and rows["rkl"]["reading"] == "undecided (not converged)"
    assert sorted(Path(x).name for x in rows["rkl"]["unconverged"]) == ["rkl-seed0", "rkl-seed1", "rkl-seed2"]
    assert rows["js"]["reading"] == "stuck" and rows["js"]["unconverged"] == []  # both sides flat: decided
    assert v["verdict"] == "holds" and v["stuck_on"] == ["Hopper-v5 js"]  # the unconverged row decides nothing
    for s in range(3):  # the js side's alpha = 0 runs still moving too: nothing is decided
        shutil.rmtree(abl / "Hopper-v5" / f"js-seed{s}")
        write_run(abl / "Hopper-v5" / f"js-seed{s}", "Hopper-v5", "js", s, list(np.linspace(0.0, 500.0, 20)),
                  alpha=0.0)
    assert alpha_ablation(abl, base)["verdict"] == "undecided"
