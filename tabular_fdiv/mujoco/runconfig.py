"""A logged MuJoCo run's ``config.json``, read through the one input layer: the supported task ids and every
field's type and range, each refused in one line naming the file and the field.  No torch, no gymnasium."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tabular_fdiv import inputs
from tabular_fdiv.errors import FdivError

__all__ = ["MUJOCO_TASKS", "MUJOCO_VERSIONS", "IMITATION_SCALES", "REWARD_TIMINGS", "INT_FIELDS",
           "NUMBER_FIELDS", "check_task", "load_config", "check_config"]

#: The MuJoCo tasks the module trains and reads (gymnasium's MuJoCo families; ids ``<name>-v4`` or ``-v5``).
MUJOCO_TASKS = ("Ant", "HalfCheetah", "Hopper", "Humanoid", "HumanoidStandup", "InvertedDoublePendulum",
                "InvertedPendulum", "Pusher", "Reacher", "Swimmer", "Walker2d")
MUJOCO_VERSIONS = ("v4", "v5")
#: How the imitation term is scaled before mixing (see :mod:`tabular_fdiv.mujoco.training`): ``raw`` is the
#: paper's formula; ``running`` divides it by its running standard deviation, so one alpha means the same for
#: every divergence.
IMITATION_SCALES = ("raw", "running")
#: When the imitation term is computed: once per rollout over every environment and step (by the
#: discriminator just updated on it), or at each step over the environments (by the one before).
REWARD_TIMINGS = ("rollout", "step")
#: The integer fields of a run's config and their ranges: a seed numpy and stable-baselines3 take (below
#: 2**32), a budget of at most 10**12 steps (a million hours of this machine), sizes a run can allocate.
INT_FIELDS: dict[str, tuple[int, int]] = {"seed": (0, 2 ** 32 - 1), "timesteps": (1, 10 ** 12),
                                          "n_envs": (1, 4096), "n_steps": (1, 10 ** 9), "disc_steps": (1, 10 ** 6),
                                          "batch": (1, 10 ** 9)}
#: The real-valued fields: (lower bound, upper bound, lower bound open), all finite.
NUMBER_FIELDS: dict[str, tuple[float, float | None, bool]] = {"alpha": (0.0, 1.0, False), "lr": (0.0, 1.0, True),
                                                             "clip": (0.0, None, True)}


def check_task(env_id: Any, name: str = "env") -> str:
    """A supported MuJoCo task id (:data:`MUJOCO_TASKS` with a version of :data:`MUJOCO_VERSIONS`), or a
    one-line :class:`FdivError` naming the supported ones; no gymnasium needed."""
    family, _, version = str(env_id).rpartition("-") if isinstance(env_id, str) else ("", "", "")
    if not isinstance(env_id, str) or family not in MUJOCO_TASKS or version not in MUJOCO_VERSIONS:
        raise inputs.fail(name, f"not a supported MuJoCo task (supported: {', '.join(MUJOCO_TASKS)}, each "
                                f"-{' or -'.join(MUJOCO_VERSIONS)})", env_id)
    return env_id


def check_config(cfg: Any, where: str) -> dict[str, Any]:
    """``cfg`` (a parsed ``config.json``) with every known field checked: ``env`` a supported task,
    ``divergence`` a string, :data:`INT_FIELDS` integers and :data:`NUMBER_FIELDS` finite numbers in their
    ranges, ``shift`` a boolean, ``imitation_scale`` / ``reward_timing`` known names.  Errors read
    ``WHERE: FIELD: what is wrong (got VALUE)``."""
    if not isinstance(cfg, dict) or not isinstance(cfg.get("env"), str) or not isinstance(cfg.get("divergence"), str):
        got = {k: cfg.get(k) for k in ("env", "divergence")} if isinstance(cfg, dict) else cfg
        raise inputs.fail(where, "must be an object with string keys env and divergence", got)
    check_task(cfg["env"], f"{where}: env")
    for key, (lo, hi) in INT_FIELDS.items():
        if key in cfg:
            inputs.integer(f"{where}: {key}", cfg[key], lo, hi)
    for key, (flo, fhi, lo_open) in NUMBER_FIELDS.items():
        if key in cfg:
            inputs.number(f"{where}: {key}", cfg[key], lo=flo, hi=fhi, lo_open=lo_open)
    if "shift" in cfg and not isinstance(cfg["shift"], bool):
        raise inputs.fail(f"{where}: shift", "must be true or false", cfg["shift"])
    for key, names in (("imitation_scale", IMITATION_SCALES), ("reward_timing", REWARD_TIMINGS)):
        if key in cfg and cfg[key] not in names:
            raise inputs.fail(f"{where}: {key}", f"must be one of {', '.join(names)}", cfg[key])
    return cfg


def load_config(run: str | Path) -> dict:
    """One run's ``config.json``, validated (:func:`check_config`); an unreadable file, malformed JSON (an
    integer of more than 4,300 digits included) or a key given twice is refused naming the file."""
    path = Path(run) / "config.json"
    try:
        cfg = inputs.json_text(path.read_text(encoding="utf-8"), f"runs: {path}")
    except (OSError, ValueError, UnicodeDecodeError, RecursionError) as e:  # JSONDecodeError is a ValueError
        if isinstance(e, FdivError):
            raise
        raise FdivError(f"runs: cannot read {path}: {type(e).__name__}") from None
    return check_config(cfg, f"runs: {path}")
