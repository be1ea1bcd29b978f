"""MuJoCo runs of VIM: torch training (:mod:`.training`, the one to import; its parts :mod:`.reward`,
:mod:`.expert`, :mod:`.vim`, :mod:`.rundir` and the extra's imports :mod:`.deps`), sweeps on Ray
(:mod:`.ray_sweep`) and the logged runs (:mod:`.runlogs`).

Importing this package imports nothing heavy: torch, gymnasium and MuJoCo load with
:mod:`tabular_fdiv.mujoco.training` (the ``mujoco`` extra), Ray inside :func:`.ray_sweep.run_sweep`.
The paper's verdicts on these runs live in :mod:`tabular_fdiv.paper.mujoco`.
"""

__all__ = ["training", "reward", "expert", "vim", "rundir", "deps", "ray_sweep", "runlogs"]
