"""``fdiv mujoco``: experts, RKL-VIM / JS-VIM training and the learning-curve figure (optional extra)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from tabular_fdiv.errors import FdivError

mujoco_app = typer.Typer(no_args_is_help=True, help="The MuJoCo comparison (needs the extra 'mujoco').")


def _deep() -> Any:
    try:
        from tabular_fdiv import deep
    except ImportError as e:
        raise FdivError(f"mujoco: {e}") from None
    return deep


def _print(doc: dict[str, Any]) -> None:
    from .render import emit_json

    emit_json(doc)


@mujoco_app.command("expert")
def expert_cmd(
    env: Annotated[str, typer.Option("--env", help="A gymnasium MuJoCo id, e.g. Hopper-v5.")],
    timesteps: Annotated[int, typer.Option("--timesteps", help="PPO training steps.")],
    out: Annotated[Path, typer.Option("--out", help="Directory for expert.zip and demos.npz.")],
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed.")] = None,
) -> None:
    """Train a PPO expert and save it with a demonstration file; print its return and a random policy's."""
    kw = {} if seed is None else {"seed": seed}
    _print(_deep().train_expert(env, timesteps=timesteps, out=out, **kw))


@mujoco_app.command("train")
def train_cmd(
    env: Annotated[str, typer.Option("--env", help="A gymnasium MuJoCo id.")],
    divergence: Annotated[str, typer.Option("--divergence", help="rkl (RKL-VIM), js (GAIL) or any registry row.")],
    demos: Annotated[Path, typer.Option("--demos", help="demos.npz from 'fdiv mujoco expert'.")],
    timesteps: Annotated[int, typer.Option("--timesteps", help="Environment steps in total (resumes).")],
    out: Annotated[Path, typer.Option("--out", help="Run directory (progress.csv, checkpoints).")],
    alpha: Annotated[Optional[float], typer.Option("--alpha", help="Share of the true reward (paper: 0.2).")] = None,
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed.")] = None,
    device: Annotated[Optional[str], typer.Option("--device", help="cpu or cuda.")] = None,
    no_shift: Annotated[bool, typer.Option("--no-shift", help="Do not shift the imitation reward to be nonnegative.")] = False,
) -> None:
    """f-VIM with PPO; logs a CSV learning curve; resumes from the run directory's checkpoint."""
    kw = {k: v for k, v in {"alpha": alpha, "seed": seed, "device": device}.items() if v is not None}
    kw["shift"] = not no_shift
    _print(_deep().train_vim(env, divergence=divergence, demos=demos, timesteps=timesteps, out=out, **kw))


@mujoco_app.command("plot")
def plot_cmd(
    runs: Annotated[list[Path], typer.Option("--runs", help="Run directories (repeatable).")],
    out: Annotated[Path, typer.Option("--out", help="Figure file (png or pdf).")] = Path("figures/mujoco.png"),
) -> None:
    """The paper's MuJoCo figure: mean true return against steps, spread over seeds."""
    from tabular_fdiv.paper.figures import plot_runs

    fig = plot_runs(list(runs))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    _print({"figure": str(out)})
