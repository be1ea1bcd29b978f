"""Logged MuJoCo runs (``progress.csv`` + ``config.json`` per run): reading and grouping, no torch needed."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from .errors import FdivError

__all__ = ["PROGRESS", "COLUMNS", "load_curves", "load_config", "find_runs", "group_curves"]

PROGRESS = "progress.csv"
COLUMNS = ("steps", "mean_true_return", "discriminator_objective", "divergence_estimate")


def load_curves(run: str | Path) -> dict[str, np.ndarray]:
    """One run's ``progress.csv`` as arrays by column."""
    path = Path(run) / PROGRESS
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as e:
        raise FdivError(f"runs: cannot read {path}: {e.strerror}") from None
    except (UnicodeDecodeError, csv.Error) as e:
        raise FdivError(f"runs: malformed {path}: {type(e).__name__}") from None
    if not rows:
        raise FdivError(f"runs: {path} has no logged rows")
    try:
        return {c: np.array([float(r[c]) for r in rows]) for c in COLUMNS}
    except (KeyError, ValueError, TypeError) as e:
        raise FdivError(f"runs: malformed {path}: {e}") from None


def load_config(run: str | Path) -> dict:
    """One run's ``config.json`` (env, divergence, alpha, seed, timesteps)."""
    path = Path(run) / "config.json"
    try:
        cfg = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError, RecursionError) as e:
        raise FdivError(f"runs: cannot read {path}: {type(e).__name__}") from None
    if not isinstance(cfg, dict) or not isinstance(cfg.get("env"), str) or not isinstance(cfg.get("divergence"), str):
        raise FdivError(f"runs: {path} must be an object with string keys env and divergence")
    return cfg


def find_runs(root: str | Path) -> list[Path]:
    """Every run directory below ``root`` (those holding both files)."""
    root = Path(root)
    return sorted(p.parent for p in root.rglob("config.json") if (p.parent / PROGRESS).exists())


def group_curves(runs: list[str | Path]) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """``{task: {divergence: (steps, mean return over seeds, std over seeds)}}`` on the first run's steps."""
    groups: dict[str, dict[str, list[dict[str, np.ndarray]]]] = {}
    for run in runs:
        cfg = load_config(run)
        groups.setdefault(cfg["env"], {}).setdefault(cfg["divergence"], []).append(load_curves(run))
    out = {}
    for task, by_div in groups.items():
        out[task] = {}
        for key, cs in by_div.items():
            grid = cs[0]["steps"]
            ys = np.stack([np.interp(grid, c["steps"], c["mean_true_return"]) for c in cs])
            out[task][key] = (grid, np.nanmean(ys, axis=0), np.nanstd(ys, axis=0))
    return out
