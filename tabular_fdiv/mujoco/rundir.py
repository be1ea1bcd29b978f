"""A run directory's files while it trains: its logs cut back to a checkpoint's step on resume, the checkpoint
loads, the demonstration file, the checks of a run's settings and the rollout callback that checkpoints.

Which files a run directory holds, and when it may be resumed, is :mod:`tabular_fdiv.mujoco.runlogs`'s; this
module is the torch side of it (the extra ``mujoco``).
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from tabular_fdiv.errors import FdivError
from tabular_fdiv.mujoco.demos import load_demos
from tabular_fdiv.mujoco.deps import PPO, BaseCallback, torch
from tabular_fdiv.mujoco.runlogs import COLUMNS, EXPERT_EVAL_COLUMNS, EXTRA_COLUMNS, WEIGHT_COLUMNS

__all__ = ["start_log", "append_rows", "truncate_evals", "truncate_weights", "truncate_progress", "check_run",
           "check_count", "write_json", "finite_or_none", "load_demos", "check_device", "load_ppo", "RolloutCallback"]


def start_log(path: Path, columns: Sequence[str]) -> None:
    """A new CSV log at ``path`` holding the header ``columns`` only."""
    with open(path, "w", newline="") as fh:
        csv.writer(fh).writerow(columns)


def append_rows(path: Path, rows: Iterable[Sequence[Any]]) -> None:
    """Add ``rows`` to the end of the CSV log ``path``."""
    with open(path, "a", newline="") as fh:
        csv.writer(fh).writerows(rows)


def _read_rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


def _rewrite(path: Path, columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    """``path`` replaced by ``columns`` and ``rows``: written whole, then renamed (a kill here leaves the old log)."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        w.writerows(rows)
    os.replace(tmp, path)


def _truncate_log(path: Path, steps: int, columns: Sequence[str]) -> list[list[str]]:
    """Keep the rows of the log ``path`` up to the checkpoint's step (first column), rewritten under ``columns``;
    a missing log, or one with another header, comes back empty.  The rows kept."""
    rows = _read_rows(path) if path.is_file() else []
    kept = [r for r in rows[1:] if r and float(r[0]) <= steps] if rows and rows[0] == list(columns) else []
    _rewrite(path, columns, kept)
    return kept


def truncate_evals(path: Path, steps: int) -> list[float]:
    """Keep the evaluations up to the checkpoint's step; their returns."""
    return [float(r[1]) for r in _truncate_log(path, steps, EXPERT_EVAL_COLUMNS)]


def truncate_weights(path: Path, steps: int) -> int:
    """Keep the rows of ``weights.csv`` up to the checkpoint's step (later ones are redone); the next update's
    index.  A run from before the log gets a fresh one (its earlier updates are not logged)."""
    kept = _truncate_log(path, steps, WEIGHT_COLUMNS)
    return int(float(kept[-1][1])) + 1 if kept else 0


def truncate_progress(path: Path, steps: int, required: tuple[str, ...] = COLUMNS,
                      columns: tuple[str, ...] = COLUMNS + EXTRA_COLUMNS) -> float:
    """Keep the rows of the log ``path`` up to the checkpoint's step (later ones are redone), rewritten with
    ``columns`` (a column an older log lacks reads nan); the elapsed time there.  The log's header must
    start with ``required``."""
    rows = _read_rows(path)
    header = rows[0] if rows else []
    if header[:len(required)] != list(required):
        raise FdivError(f"out: {path} is not a progress log")
    kept = [r for r in rows[1:] if r and float(r[0]) <= steps]
    _rewrite(path, columns, [(r + ["nan"] * len(columns))[:len(columns)] for r in kept])
    if kept and "elapsed_s" in header:
        last = float(kept[-1][header.index("elapsed_s")])
        return last if math.isfinite(last) else 0.0
    return 0.0


def write_json(path: Path, doc: Any) -> None:
    """``doc`` as indented JSON at ``path``: written whole beside it, then renamed."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2))
    os.replace(tmp, path)


def check_count(name: str, v: Any, lo: int, got: str = "got {v!r}") -> None:
    """``v`` is an integer (not a bool) of at least ``lo``, else ``name: must be an integer >= lo, got v``;
    ``got`` spells the last part (the expert's messages put it in parentheses)."""
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) < lo:
        raise FdivError(f"{name}: must be an integer >= {lo}, " + got.format(v=v))


def check_run(timesteps: Any, seed: Any) -> None:
    """``timesteps`` at least 1 and ``seed`` at least 0, both integers."""
    for name, v, lo in (("timesteps", timesteps, 1), ("seed", seed, 0)):
        check_count(name, v, lo)


def finite_or_none(x: float) -> float | None:
    """A logged mean return, or ``None`` where no episode has finished yet (the log holds nan)."""
    return float(x) if math.isfinite(float(x)) else None


def check_device(device: Any) -> str:
    """``cpu``, or ``cuda`` where torch sees a CUDA device; anything else is refused in one line."""
    if device not in ("cpu", "cuda"):
        raise FdivError(f"device: must be cpu or cuda (got {device!r})")
    if device == "cuda" and not torch.cuda.is_available():
        raise FdivError("device: cuda is not available on this machine (torch sees no CUDA device) (got 'cuda')")
    return str(device)


def load_ppo(path: Path, env: Any, device: str, algo: Any = None) -> Any:
    """A stable-baselines3 checkpoint, or a one-line error naming the file (a corrupt zip included)."""
    try:
        return (algo or PPO).load(path, env=env, device=device)
    except Exception as e:  # stable-baselines3 raises several types for a file that is not its zip
        raise FdivError(f"checkpoint: cannot load {path}: {type(e).__name__}; --force starts over") from None


class RolloutCallback(BaseCallback):
    """A checkpoint at the first rollout boundary after every ``checkpoint_every_s`` seconds (:meth:`save`),
    and the wall seconds of training so far, from ``elapsed0`` (a resumed run's)."""

    def __init__(self, elapsed0: float, checkpoint_every_s: float) -> None:
        super().__init__()
        self.elapsed0, self.every = elapsed0, checkpoint_every_s
        self.t0 = self.saved_at = time.perf_counter()
        self.saved_steps = 0

    def save(self) -> None:
        raise NotImplementedError

    def elapsed(self) -> float:
        return self.elapsed0 + time.perf_counter() - self.t0

    def mean_return(self) -> float:
        """The mean true return of the last ten episodes (Monitor's), nan before the first ends."""
        episodes = list(self.model.ep_info_buffer or [])[-10:]
        return float(np.mean([e["r"] for e in episodes])) if episodes else math.nan

    def _on_training_start(self) -> None:
        self.t0 = self.saved_at = time.perf_counter()
        self.saved_steps = int(self.model.num_timesteps)

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        # PPO has trained on every rollout so far: a checkpoint here loses nothing on resume
        steps = int(self.model.num_timesteps)
        if steps > self.saved_steps and time.perf_counter() - self.saved_at >= self.every:
            self.save()
            self.saved_at, self.saved_steps = time.perf_counter(), steps
