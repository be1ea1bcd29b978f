"""The MuJoCo readings' declared margin and where their references come from (issue 25's verdict defects).

compare's better / worse and the ablation's stuck / higher hold only where the difference's interval clears
RESULT_MARGIN_SHARE of the task's |expert - random| (a difference inside reads similar: a tie); the references
are found in the run's own results folder, else another one given (the ablation's baseline), else the runs'
convergence.json.  Synthetic logs, and the committed alpha0-vanilla logs; no torch."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from tabular_fdiv import FdivError
from tabular_fdiv.mujoco.references import NO_REFERENCE, task_references
from tabular_fdiv.mujoco.runlogs import (CONVERGENCE_SLOPE_FRACTION, CROSSES_MARGIN, RESULT_MARGIN_SHARE, is_decided,
                                         reading_of)
from tabular_fdiv.margins import Margin
from tabular_fdiv.paper.mujoco import alpha_ablation, compare_final_returns
from tabular_fdiv_cli.app import app
from test_mujoco_reports import runner, write_run

ROOT = Path(__file__).resolve().parents[1]
SPREAD = (0.0, 0.1, -0.1)  # three seeds around each side's level: intervals about +-0.15 wide


def _side(root: Path, task: str, div: str, level: float, **cfg: object) -> None:
    for s, d in enumerate(SPREAD):
        write_run(root / task / f"{div}-seed{s}", task, div, s, [level + d] * 10, **cfg)  # flat: converged


def _expert(root: Path, task: str, expert: float = 100.0, random: float = 0.0) -> None:
    (root / task / "expert").mkdir(parents=True, exist_ok=True)
    (root / task / "expert" / "expert.json").write_text(json.dumps({"expert_return": expert,
                                                                     "random_return": random}))


def _compare(tmp_path: Path, gap: float, *, expert: bool = True) -> dict:
    root = tmp_path / f"c{gap:g}{'e' if expert else 'n'}"
    _side(root, "Hopper-v5", "rkl", 50.0 + gap)
    _side(root, "Hopper-v5", "js", 50.0)
    if expert:
        _expert(root, "Hopper-v5")  # |expert - random| = 100: margin 5
    return compare_final_returns(root)[0]


def test_the_margin_is_the_convergence_rules_five_percent() -> None:
    assert RESULT_MARGIN_SHARE == CONVERGENCE_SLOPE_FRACTION == 0.05


def test_reading_of_clears_the_margin_on_each_side() -> None:
    m = Margin(0.0, 5.0, "5")
    assert reading_of(5.01, 6.0, "up", "down", "tie", m) == "up"
    assert reading_of(-6.0, -5.01, "up", "down", "tie", m) == "down"
    # a tie only where the whole interval lies within the margin (two one-sided tests) ...
    assert reading_of(-4.99, 4.99, "up", "down", "tie", m) == "tie"
    assert reading_of(-5.0, 5.0, "up", "down", "tie", m) == "tie"
    # ... an interval across an edge of the margin is neither a difference nor a tie
    assert reading_of(4.99, 6.0, "up", "down", "tie", m) == CROSSES_MARGIN
    assert reading_of(-6.0, -4.99, "up", "down", "tie", m) == CROSSES_MARGIN
    assert reading_of(-5.01, 0.0, "up", "down", "tie", m) == CROSSES_MARGIN
    assert not is_decided(CROSSES_MARGIN) and is_decided("tie") and is_decided("up")
    assert reading_of(0.01, 0.02, "up", "down", "tie") == "up"  # no margin: against 0, as before
    assert reading_of(-0.01, 0.02, "up", "down", "tie") == CROSSES_MARGIN  # and no tie can be shown


@pytest.mark.parametrize(("gap", "reading"), [(4.0, "similar"), (6.0, "better"), (-4.0, "similar"),
                                              (-6.0, "worse")])
def test_compare_reads_a_gap_inside_the_margin_as_similar(tmp_path: Path, gap: float, reading: str) -> None:
    row = _compare(tmp_path, gap)
    assert row["converged"] is True and row["margin"] == pytest.approx(5.0)
    assert "5% of |expert - random| = 100" in row["margin_why"]
    assert row["reading"] == row["welch_reading"] == reading
    lo, hi = row["interval"]
    assert (lo > 0 or hi < 0) and abs(row["difference"] - gap) < 1e-9  # margin 0 would have read it decided


def test_compare_without_references_has_margin_zero_and_says_so(tmp_path: Path) -> None:
    row = _compare(tmp_path, 4.0, expert=False)
    assert row["margin"] == 0.0 and row["margin_why"] == NO_REFERENCE == "no expert reference: margin 0"
    assert row["references"] is None and row["reading"] == row["welch_reading"] == "better"


@pytest.mark.parametrize(("gap", "reading"), [(4.0, "similar"), (6.0, "stuck"), (-6.0, "higher")])
def test_ablation_reads_stuck_only_beyond_the_margin(tmp_path: Path, gap: float, reading: str) -> None:
    abl, base = tmp_path / "alpha0", tmp_path / "main"
    _side(abl, "Hopper-v5", "rkl", 50.0, alpha=0.0)
    _side(base, "Hopper-v5", "rkl", 50.0 + gap)
    _expert(base, "Hopper-v5")  # only the baseline has the expert: found there
    v = alpha_ablation(abl, base)
    row = v["rows"][0]
    assert row["margin"] == pytest.approx(5.0) and str(base / "Hopper-v5" / "expert") in row["margin_why"]
    assert row["reading"] == row["welch_reading"] == reading
    assert v["stuck_on"] == (["Hopper-v5 rkl"] if reading == "stuck" else [])


def test_ablation_without_references_has_margin_zero(tmp_path: Path) -> None:
    abl, base = tmp_path / "alpha0", tmp_path / "main"
    _side(abl, "Hopper-v5", "rkl", 50.0, alpha=0.0)
    _side(base, "Hopper-v5", "rkl", 54.0)
    row = alpha_ablation(abl, base)["rows"][0]
    assert row["margin"] == 0.0 and row["margin_why"] == NO_REFERENCE and row["reading"] == "stuck"
    assert row["score"] is None


def _rising(root: Path, div: str, seed: int) -> Path:
    """A run still rising by 4 per 100k steps (interval above 0): converged only within 5% of a range >= 80."""
    ys = [50.0 + 0.4 * k + (0.3 if k % 2 else -0.3) for k in range(50)]  # 11 points in the last 20%
    return write_run(root / "Hopper-v5" / f"{div}-seed{seed}", "Hopper-v5", div, seed, ys, every=10_000)


@pytest.mark.parametrize("recorded", ["tolerance", "returns"])
def test_compare_reads_references_from_convergence_json(tmp_path: Path, recorded: str) -> None:
    root = tmp_path / "r"
    for div in ("rkl", "js"):
        for s in range(2):
            run = _rising(root, div, s)
            doc = ({"tolerance_per_100k": 5.0, "fraction": 0.05} if recorded == "tolerance" else
                   {"tolerance_per_100k": 5.0, "fraction": 0.05, "expert_return": 90.0, "random_return": -10.0})
            (run / "convergence.json").write_text(json.dumps({"converged": True, **doc}))
    refs = task_references(sorted(root.glob("*/*-seed*")))
    assert refs["Hopper-v5"].span == pytest.approx(100.0)
    assert refs["Hopper-v5"].source.endswith("convergence.json")
    row = compare_final_returns(root)[0]
    assert all(c["converged"] is True and c["tolerance_per_100k"] == pytest.approx(5.0)
               for k in ("rkl", "js") for c in row["convergence"][k])
    assert row["margin"] == pytest.approx(5.0) and "convergence.json" in row["margin_why"]
    # without the recorded references the same runs are still rising: nothing converged
    for run in root.glob("*/*-seed*"):
        (run / "convergence.json").unlink()
    bare = compare_final_returns(root)[0]
    assert bare["reading"] == "undecided (not converged)" and bare["margin"] == 0.0


def test_the_runs_own_expert_comes_before_convergence_json(tmp_path: Path) -> None:
    root = tmp_path / "r"
    run = _rising(root, "rkl", 0)
    (run / "convergence.json").write_text(json.dumps({"tolerance_per_100k": 5.0, "fraction": 0.05}))
    _expert(root, "Hopper-v5", 1000.0, 0.0)
    assert task_references([run])["Hopper-v5"].span == 1000.0


def test_a_fifo_convergence_json_is_refused_not_skipped(tmp_path: Path) -> None:
    run = _rising(tmp_path / "r", "rkl", 0)
    os.mkfifo(run / "convergence.json")
    with pytest.raises(FdivError, match="FIFO"):
        task_references([run])


def test_compare_on_the_committed_vanilla_ablation_counts_what_the_sweep_counted() -> None:
    """``results/mujoco/alpha0-vanilla`` has no expert.json: its references come from the runs' convergence.json,
    so compare's convergence agrees with the sweep's, run by run (6 of 6 on Reacher-v5)."""
    runs = sorted((ROOT / "results" / "mujoco" / "alpha0-vanilla" / "Reacher-v5").glob("*-seed*"))
    assert len(runs) == 6 and not (runs[0].parent / "expert").exists()
    row = compare_final_returns(runs)[0]
    got = {Path(c["run"]).name: c["converged"] for k in ("rkl", "js") for c in row["convergence"][k]}
    sweep = {r.name: json.loads((r / "convergence.json").read_text())["converged"] for r in runs}
    assert got == sweep and sum(v is True for v in got.values()) == 6
    assert row["converged"] is True and row["margin"] == pytest.approx(0.05 * (-7.737541938728727 + 43.633119048101705))


def test_the_committed_vanilla_reacher_rkl_gap_crosses_the_margin() -> None:
    """The 2.08-point gap (scores 0.91 against 0.97): its intervals reach across the margin's edge (5% of the
    35.9-point range, 1.79), so three seeds show neither "stuck" nor a tie; JS's lies within it: a tie."""
    mj = ROOT / "results" / "mujoco"
    v = alpha_ablation(sorted((mj / "alpha0-vanilla" / "Reacher-v5").glob("*-seed*")), mj / "main",
                       vary=("shift", "imitation_scale"))
    rows = {r["divergence"]: r for r in v["rows"]}
    row = rows["rkl"]
    assert row["difference"] == pytest.approx(2.08, abs=0.01) and row["margin"] == pytest.approx(1.795, abs=1e-3)
    assert 0 < row["interval"][0] < row["margin"] < row["interval"][1]
    assert row["reading"] == row["welch_reading"] == CROSSES_MARGIN
    js = rows["js"]
    assert -js["margin"] <= js["interval"][0] and js["interval"][1] <= js["margin"] and js["reading"] == "similar"
    assert v["verdict"] == "does not hold" and v["stuck_on"] == []  # the one decided pair is a tie


def test_a_fifo_expert_config_is_refused_not_taken_for_new(tmp_path: Path) -> None:
    from tabular_fdiv.mujoco.ray_sweep import expert_state, plan_sweep

    expert = plan_sweep(["Hopper-v5"], ["rkl"], [0], 3000, tmp_path, expert_timesteps=4096).experts[0]
    out = Path(expert.out)
    out.mkdir(parents=True)
    os.mkfifo(out / "expert-config.json")
    with pytest.raises(FdivError, match="expert-config.json: is a FIFO"):
        expert_state(expert)


def test_compare_command_takes_references_from_another_folder(tmp_path: Path) -> None:
    root, other = tmp_path / "raw", tmp_path / "main"
    _side(root, "Hopper-v5", "rkl", 54.0)
    _side(root, "Hopper-v5", "js", 50.0)
    _expert(other, "Hopper-v5")
    bare = runner.invoke(app, ["mujoco", "compare", "--results", str(root), "--json"])
    assert bare.exit_code == 0, bare.output
    assert json.loads(bare.stdout)["tasks"][0]["reading"] == "better"  # margin 0: no expert reference
    res = runner.invoke(app, ["mujoco", "compare", "--results", str(root), "--references", str(other), "--json"])
    assert res.exit_code == 0, res.output
    row = json.loads(res.stdout)["tasks"][0]
    assert row["reading"] == "similar" and row["margin"] == pytest.approx(5.0)
    table = runner.invoke(app, ["mujoco", "compare", "--results", str(root), "--references", str(other)],
                          env={"COLUMNS": "80"})
    assert table.exit_code == 0 and "Hopper ±5" in table.stdout
    bad = runner.invoke(app, ["mujoco", "compare", "--results", str(root), "--references", str(tmp_path / "no")])
    assert bad.exit_code == 2 and "references: not a directory" in bad.output
