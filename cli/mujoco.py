"""``fdiv mujoco``: experts, RKL-VIM / JS-VIM training and the learning-curve figure (optional extra).

Like every other command, each prints a rich table by default and one JSON
document on stdout with ``--json``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from tabular_fdiv.errors import FdivError

mujoco_app = typer.Typer(no_args_is_help=True, help="The MuJoCo comparison (needs the extra 'mujoco').")

JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON document instead of a table.")]

#: The figure formats ``fdiv mujoco plot --out`` writes.
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def _deep() -> Any:
    try:
        from tabular_fdiv import deep
    except ImportError as e:
        raise FdivError(f"mujoco: {e}") from None
    return deep


def _check_env_id(env: str) -> None:
    """A registered gymnasium id, checked before torch is imported (seconds) or anything is written."""
    try:
        import gymnasium
    except ImportError as e:
        raise FdivError(f"mujoco: {e} (install the extra: pip install '.[mujoco]')") from None
    try:
        gymnasium.spec(env)
    except Exception as e:  # gymnasium raises several error types for unknown ids
        raise FdivError(f"env: unknown gymnasium id {env!r}: {e}") from None


def _show(doc: dict[str, Any], as_json: bool, title: str) -> None:
    """A flat summary as a table, or as JSON; a value that is not a number (``nan``: no episode
    finished yet) is ``null``, never ``NaN``."""
    import math

    from rich.console import Console

    from . import render

    doc = {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in doc.items()}
    if as_json:
        render.emit_json(doc)
    else:
        render.render_summary(doc, Console(), title)


@mujoco_app.command("expert")
def expert_cmd(
    env: Annotated[str, typer.Option("--env", help="A gymnasium MuJoCo id, e.g. Hopper-v5.")],
    timesteps: Annotated[int, typer.Option("--timesteps", min=1, help="PPO training steps.")],
    out: Annotated[Path, typer.Option("--out", help="Directory for expert.zip and demos.npz.")],
    seed: Annotated[Optional[int], typer.Option("--seed", min=0, help="Seed (>= 0).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Train a PPO expert and save it with a demonstration file; print its return and a random policy's."""
    kw = {} if seed is None else {"seed": seed}
    _check_env_id(env)
    doc = _deep().train_expert(env, timesteps=timesteps, out=out, **kw)
    _show(doc, as_json, f"PPO expert on {env}")


@mujoco_app.command("train")
def train_cmd(
    env: Annotated[str, typer.Option("--env", help="A gymnasium MuJoCo id.")],
    divergence: Annotated[str, typer.Option("--divergence", help="rkl (RKL-VIM), js (GAIL) or any registry row.")],
    demos: Annotated[Path, typer.Option("--demos", help="demos.npz from 'fdiv mujoco expert'.")],
    timesteps: Annotated[int, typer.Option("--timesteps", min=1, help="Environment steps in total (resumes).")],
    out: Annotated[Path, typer.Option("--out", help="Run directory (progress.csv, checkpoints).")],
    alpha: Annotated[Optional[float], typer.Option("--alpha", min=0.0, max=1.0,
                                                   help="Share of the true reward in [0, 1] (paper: 0.2).")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", min=0, help="Seed (>= 0).")] = None,
    device: Annotated[Optional[str], typer.Option("--device", help="cpu or cuda.")] = None,
    no_shift: Annotated[bool, typer.Option("--no-shift", help="Do not shift the imitation reward to be nonnegative.")] = False,
    as_json: JsonOpt = False,
) -> None:
    """f-VIM with PPO; logs a CSV learning curve; resumes from the run directory's checkpoint."""
    kw = {k: v for k, v in {"alpha": alpha, "seed": seed, "device": device}.items() if v is not None}
    kw["shift"] = not no_shift
    # what can be checked without torch is checked first: importing it takes seconds
    from tabular_fdiv.divergences import get_divergence

    get_divergence(divergence)
    if device is not None and device not in ("cpu", "cuda"):
        raise FdivError(f"device: must be cpu or cuda, got {device!r}")
    if not demos.is_file():
        raise FdivError(f"demos: no file {str(demos)!r} (write one with 'fdiv mujoco expert')")
    _check_env_id(env)
    doc = _deep().train_vim(env, divergence=divergence, demos=demos, timesteps=timesteps, out=out, **kw)
    _show(doc, as_json, f"{divergence}-VIM on {env}")


@mujoco_app.command("plot")
def plot_cmd(
    runs: Annotated[Optional[list[Path]], typer.Option(
        "--runs", help="Run directories: several after one --runs (--runs A B C), or --runs repeated.")] = None,
    more_runs: Annotated[Optional[list[Path]], typer.Argument(
        metavar="RUN", help="More run directories (those after the first one following --runs).",
        show_default=False)] = None,
    out: Annotated[Path, typer.Option("--out", help="Figure file (png, pdf or svg).")] = Path("figures/mujoco.png"),
    as_json: JsonOpt = False,
) -> None:
    """The paper's MuJoCo figure: mean true return against steps, spread over seeds."""
    if not runs:
        raise FdivError("runs: name the run directories after --runs, e.g. --runs runs/hopper-rkl runs/hopper-js"
                        + (f" (got {' '.join(map(str, more_runs))} without --runs)" if more_runs else ""))
    every = list(runs) + list(more_runs or [])
    if out.suffix.lower() not in FIGURE_SUFFIXES:
        raise FdivError(f"out: the figure must end in {', '.join(FIGURE_SUFFIXES)}, got {str(out)!r}")
    if out.exists() and not out.is_file():
        raise FdivError(f"out: {str(out)!r} exists and is not a file")
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise FdivError(f"out: {str(parent)!r} is not a directory, so {str(out)!r} cannot be written")
            break
    from tabular_fdiv.paper.figures import plot_runs

    fig = plot_runs(every)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    _show({"figure": str(out), "runs": [str(r) for r in every]}, as_json, "MuJoCo learning curves")
