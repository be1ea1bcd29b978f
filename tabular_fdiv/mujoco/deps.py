"""The optional extra ``mujoco`` in one place: gymnasium, stable-baselines3 and torch, imported here only.

Every torch module of :mod:`tabular_fdiv.mujoco` takes them from here, so a missing extra gives one
message naming both install forms, and the legacy ``gym`` notice stays off stderr.
"""

from __future__ import annotations


def _quiet_legacy_gym() -> None:
    """Import the legacy ``gym`` package (where installed) with its import notice kept off stderr:
    stable-baselines3 probes for it on import, and its notice would precede every one-line error."""
    import contextlib
    import importlib.util
    import io
    import sys

    if "gym" not in sys.modules and importlib.util.find_spec("gym") is not None:
        with contextlib.redirect_stderr(io.StringIO()):
            try:
                import gym  # noqa: F401
            except Exception:  # pragma: no cover - a broken legacy install: stable-baselines3 copes
                pass


try:  # the optional extra
    _quiet_legacy_gym()
    import gymnasium as gym
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.running_mean_std import RunningMeanStd
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper
    import torch
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError("tabular_fdiv.mujoco.training needs the optional extra: pip install 'tabular-fdiv[mujoco]' "
                      "(in a checkout: pip install '.[mujoco]')") from exc

__all__ = ["gym", "PPO", "SAC", "BaseCallback", "Monitor", "RunningMeanStd", "DummyVecEnv", "VecEnv",
           "VecEnvWrapper", "torch"]
