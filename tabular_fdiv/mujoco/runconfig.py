"""A logged MuJoCo run's ``config.json``, read through the one input layer: the supported task ids and every
field's type and range, each refused in one line naming the file and the field.  No torch, no gymnasium."""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

from tabular_fdiv import inputs
from tabular_fdiv.errors import FdivError

__all__ = ["MUJOCO_TASKS", "MUJOCO_VERSIONS", "TASK_SIZES", "CONFIG_MAX_BYTES", "IMITATION_SCALES",
           "REWARD_TIMINGS", "INT_FIELDS", "NUMBER_FIELDS", "check_task", "load_config", "check_config",
           "check_folders"]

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


#: Each supported task's observation and action sizes (gymnasium's default ``gym.make(id)``, which the runs use):
#: demonstrations of another task's sizes are refused before torch and gymnasium load.  Checked against
#: gymnasium's spaces by tests/test_mujoco_battery2.py.
TASK_SIZES: dict[str, tuple[int, int]] = {
    "Ant-v4": (27, 8), "Ant-v5": (105, 8), "HalfCheetah-v4": (17, 6), "HalfCheetah-v5": (17, 6),
    "Hopper-v4": (11, 3), "Hopper-v5": (11, 3), "Humanoid-v4": (376, 17), "Humanoid-v5": (348, 17),
    "HumanoidStandup-v4": (376, 17), "HumanoidStandup-v5": (348, 17), "InvertedDoublePendulum-v4": (11, 1),
    "InvertedDoublePendulum-v5": (9, 1), "InvertedPendulum-v4": (4, 1), "InvertedPendulum-v5": (4, 1),
    "Pusher-v4": (23, 7), "Pusher-v5": (23, 7), "Reacher-v4": (11, 2), "Reacher-v5": (10, 2),
    "Swimmer-v4": (8, 2), "Swimmer-v5": (8, 2), "Walker2d-v4": (17, 6), "Walker2d-v5": (17, 6)}

#: The most bytes a run's ``config.json`` may hold (a config is a few hundred bytes).
CONFIG_MAX_BYTES = 2 ** 20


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


#: A folder named like a gymnasium id (``Hopper-v5``, ``Bogus-v0``): a sweep's task folder.
_TASK_FOLDER = re.compile(r"[A-Za-z][A-Za-z0-9]*-v\d+")
#: A sweep's run folder, ``<divergence>-seed<k>``.
_RUN_FOLDER = re.compile(r"(.+)-seed(\d+)")


def check_folders(run: str | Path, cfg: dict[str, Any]) -> None:
    """A run's ``config.json`` against the names of its folders, in a sweep's layout
    ``OUT/<task>/<divergence>-seed<k>/``: a parent folder named like a task id must be a supported task
    (:func:`check_task`) and the config's ``env``; a folder named ``<divergence>-seed<k>`` must hold that seed
    (and, where the name is a registry divergence, that divergence).  Folders named otherwise (``--runs
    my-run``) are not read.  Refused in one line naming the file and the field."""
    run = Path(run)
    where = f"runs: {run / 'config.json'}"
    here = Path(os.path.abspath(run))
    task = here.parent.name
    if _TASK_FOLDER.fullmatch(task):
        check_task(task, f"runs: {run}: task folder")
        if cfg["env"] != task:
            raise inputs.fail(f"{where}: env", f"disagrees with the run's task folder {task}", cfg["env"])
    m = _RUN_FOLDER.fullmatch(here.name)
    if m is None:
        return
    seed = cfg.get("seed", 0)
    if seed != int(m.group(2)):
        raise inputs.fail(f"{where}: seed", f"disagrees with the run's folder name {here.name}", seed)
    from tabular_fdiv.divergences import get_divergence

    keys = []
    for name in (m.group(1), cfg["divergence"]):
        try:
            keys.append(get_divergence(name).key)
        except FdivError:  # a folder name (or an old config's name) that is not a registry row: not compared
            return
    if keys[0] != keys[1]:
        raise inputs.fail(f"{where}: divergence", f"disagrees with the run's folder name {here.name}",
                          cfg["divergence"])


def load_config(run: str | Path) -> dict:
    """One run's ``config.json``, validated (:func:`check_config`); an unreadable file, malformed JSON (an
    integer of more than 4,300 digits included) or a key given twice is refused naming the file."""
    path = Path(run) / "config.json"
    try:  # a regular file of at most CONFIG_MAX_BYTES: a FIFO or /dev/zero behind a link is refused unopened
        cfg = inputs.json_text(inputs.read_input(f"runs: {path}", path, max_bytes=CONFIG_MAX_BYTES).decode("utf-8"),
                               f"runs: {path}")
    except (OSError, ValueError, UnicodeDecodeError, RecursionError) as e:  # JSONDecodeError is a ValueError
        if isinstance(e, FdivError):
            raise
        raise FdivError(f"runs: cannot read {path}: {type(e).__name__}") from None
    return check_config(cfg, f"runs: {path}")
