"""MuJoCo runs of VIM: torch training (:mod:`.training`), sweeps on Ray (:mod:`.ray_sweep`) and the logged
runs (:mod:`.runlogs`).

Importing this package imports nothing heavy: torch, gymnasium and MuJoCo load with
:mod:`tabular_fdiv.mujoco.training` (the ``mujoco`` extra), Ray inside :func:`.ray_sweep.run_sweep`.
The paper's verdicts on these runs live in :mod:`tabular_fdiv.paper.mujoco`.
"""

__all__ = ["training", "ray_sweep", "runlogs"]
