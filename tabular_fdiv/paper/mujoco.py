"""The MuJoCo comparison (section 6.2) as the README's tables, read from the committed run logs.

``results/mujoco`` holds one results directory per setting (:data:`SETTINGS`): ``main`` (running
imitation scale, alpha = 0.2, the default), ``raw`` (the paper's formula as printed) and ``alpha0``
(the ablation without the true reward).  :func:`mujoco_markdown` prints, from the logs alone (no
torch): the experts against a random policy, every run's budget and measured speed, RKL-VIM against
JS-VIM per task in each setting (:func:`~tabular_fdiv.runlogs.mujoco_verdict`), and the ablation
against the main sweep (:func:`~tabular_fdiv.runlogs.alpha_ablation`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..runlogs import alpha_ablation, find_runs, load_config, load_curves, mujoco_verdict

__all__ = ["SETTINGS", "mujoco_markdown", "run_speeds"]

#: The results directories under the root, and what each one is.
SETTINGS = {
    "main": "running imitation scale, alpha = 0.2: the default",
    "raw": "raw imitation scale, the paper's formula as printed, alpha = 0.2",
    "alpha0": "the ablation: alpha = 0, no true reward, running scale",
}


def _fmt(x: Any, spec: str = "{:.4g}") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else spec.format(x)


def run_speeds(root: str | Path) -> list[dict[str, Any]]:
    """Per (task, divergence) of a results directory: the runs, their last logged step, and the median over
    seeds of steps per second (last step over the logged ``elapsed_s``; ``None`` for logs without it)."""
    groups: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for run in find_runs(root):
        cfg, c = load_config(run), load_curves(run)
        el = c.get("elapsed_s")
        rate = float(c["steps"][-1] / el[-1]) if el is not None and len(el) and el[-1] > 0 else math.nan
        groups.setdefault((cfg["env"], cfg["divergence"]), []).append((float(c["steps"][-1]), rate))
    out = []
    for (task, div), rows in sorted(groups.items()):
        rates = [r for _, r in rows if math.isfinite(r)]
        out.append({"task": task, "divergence": div, "runs": len(rows), "steps": int(min(s for s, _ in rows)),
                    "steps_per_s": float(np.median(rates)) if rates else None,
                    "hours": float(sum(s / r for s, r in rows if math.isfinite(r)) / 3600.0) if rates else None})
    return out


def _experts(root: Path) -> list[str]:
    lines = ["| task | expert PPO steps | expert return (± std over episodes) | random policy | demo pairs | "
             "PPO minutes |", "|---|---|---|---|---|---|"]
    for p in sorted(root.glob("*/expert/expert.json")):
        e = json.loads(p.read_text())
        seconds = e.get("elapsed_s", e.get("learn_s"))  # all calls' training time (older experts never resumed)
        lines.append(f"| {e.get('env', p.parts[-3])} | {e.get('timesteps', 0):,} | "
                     f"{_fmt(e.get('expert_return'), '{:.2f}')} ± {_fmt(e.get('expert_return_std'), '{:.2f}')} | "
                     f"{_fmt(e.get('random_return'), '{:.2f}')} | {e.get('demo_pairs', '-')} | "
                     f"{_fmt(None if seconds is None else seconds / 60.0, '{:.0f}')} |")
    return lines


def _compare(root: Path) -> list[str]:
    v = mujoco_verdict(root)
    lines = ["| task | steps | seeds RKL/JS | RKL final (per seed) | JS final (per seed) | RKL − JS | "
             "bootstrap 95% CI: reading | Welch t 95% CI: reading | paper |", "|---|---|---|---|---|---|---|---|---|"]
    for r in v["tasks"]:
        per = {k: " / ".join(_fmt(x, "{:.4g}") for x in r["final"][k]) or "no run" for k in ("rkl", "js")}
        lines.append(f"| {r['task']} | {r['steps']:,} | {len(r['seeds']['rkl'])}/{len(r['seeds']['js'])} | "
                     f"{_fmt(r['mean']['rkl'])} ({per['rkl']}) | {_fmt(r['mean']['js'])} ({per['js']}) | "
                     f"{_fmt(r['difference'], '{:+.3g}')} | {_ci(r['interval'], r['reading'])} | "
                     f"{_ci(r['welch_interval'], r['welch_reading'])} | {r['paper'] or '-'} |")
    missing = ", ".join(v["missing"]) or "none"
    w = v["welch"]
    lines += ["", f"Verdict against the paper (bootstrap, the claims row): **{v['verdict']}** (agrees on "
                  f"{', '.join(v['holds_on']) or 'none'}; differs on {', '.join(v['differs_on']) or 'none'}; not run: "
                  f"{missing}); from Welch's intervals: **{w['verdict']}** (agrees on {', '.join(w['holds_on']) or 'none'}; "
                  f"differs on {', '.join(w['differs_on']) or 'none'}); budget {v['budget']:,} steps = "
                  f"{v['budget_fraction']:.0%} of a {v['reference_budget']:,}-step reference (the paper states none)."]
    return lines


def _ci(interval: list[float], reading: str) -> str:
    if reading == "undecided":
        return "undecided"
    lo, hi = interval
    return f"[{_fmt(lo, '{:+.3g}')}, {_fmt(hi, '{:+.3g}')}]: {reading}"


def _ablation(root: Path, baseline: Path) -> list[str]:
    v = alpha_ablation(root, baseline)
    lines = ["| task | divergence | steps | seeds α=0/α=0.2 | α = 0 final | α = 0.2 final | α=0.2 − α=0 | "
             "bootstrap 95% CI: reading | Welch t 95% CI: reading | score α=0 / α=0.2 |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in v["rows"]:
        sc = r["score"]
        score = "-" if sc is None else f"{_fmt(sc['ablation'], '{:.2f}')} / {_fmt(sc['baseline'], '{:.2f}')}"
        lines.append(f"| {r['task']} | {r['divergence']} | {r['steps']:,} | {len(r['seeds']['ablation'])}/"
                     f"{len(r['seeds']['baseline'])} | {_fmt(r['mean']['ablation'])} | {_fmt(r['mean']['baseline'])} | "
                     f"{_fmt(r['difference'], '{:+.3g}')} | {_ci(r['interval'], r['reading'])} | "
                     f"{_ci(r['welch_interval'], r['welch_reading'])} | {score} |")
    w = v["welch"]
    lines += ["", f"Verdict on \"alpha = 0 gets stuck, alpha = 0.2 converges\": **{v['verdict']}** (bootstrap; stuck on "
                  f"{', '.join(v['stuck_on']) or 'none'}); from Welch's intervals: **{w['verdict']}** (stuck on "
                  f"{', '.join(w['stuck_on']) or 'none'}). Score: (R − random) / (expert − random)."]
    return lines


def mujoco_markdown(root: str | Path = "results/mujoco") -> str:
    """Every MuJoCo table of the README from the logs under ``root`` (one directory per :data:`SETTINGS`);
    settings with no logged runs are named as not run."""
    root = Path(root)
    out: list[str] = []
    main = root / "main"
    if main.is_dir():
        out += ["**Experts** (`OUT/<task>/expert/expert.json`; demonstrations: deterministic episodes of the expert):",
                ""]
        out += _experts(main) + [""]
    for name, what in SETTINGS.items():
        d = root / name
        runs = find_runs(d) if d.is_dir() else []
        if not runs:
            out += [f"**{name}** ({what}): not run.", ""]
            continue
        out += [f"**{name}** ({what}; `fdiv mujoco compare --results {d.as_posix()}`):", ""] + _compare(d) + [""]
        if name == "alpha0" and main.is_dir() and find_runs(main):
            out += [f"**The ablation against main** (`fdiv mujoco ablation --results {d.as_posix()} --baseline "
                    f"{main.as_posix()}`):", ""] + _ablation(d, main) + [""]
    speeds = [(name, s) for name in SETTINGS if (root / name).is_dir() for s in run_speeds(root / name)]
    if speeds:
        out += ["**Run time** (median over seeds of last logged step / `elapsed_s`, this machine's two cores; "
                "runs shared the cores with other runs and work):", "",
                "| setting | task | divergence | runs | steps | steps/s | run hours (sum) |", "|---|---|---|---|---|---|---|"]
        for name, s in speeds:
            out.append(f"| {name} | {s['task']} | {s['divergence']} | {s['runs']} | {s['steps']:,} | "
                       f"{_fmt(s['steps_per_s'], '{:.0f}')} | {_fmt(s['hours'], '{:.2f}')} |")
    return "\n".join(out).rstrip("\n") + "\n"
