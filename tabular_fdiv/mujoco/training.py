"""The thin torch module for the MuJoCo comparison, RKL-VIM against GAIL (JS-VIM), section 6.2.

Optional: install the extra ``mujoco`` (torch, gymnasium with MuJoCo,
stable-baselines3).  ``import tabular_fdiv`` never imports this module.

This module holds only the discriminator ``V_w(s, a)``, its update, the reward
mixing and the loop.  The formulas come from the registry, whose ``g_f`` and
``f_star`` work on torch tensors as on numpy arrays:

* discriminator objective ``E_expert[g_f(V_w)] - E_learner[f*(g_f(V_w))]`` (maximised);
* generator reward ``(1 - alpha) f*(g_f(V_w(s, a))) + alpha r(s, a)``, alpha = 0.2.

A sign the paper gets wrong: section 6.2 writes the mixed term as
``(1 - alpha)(-f*(g_f(V_w))) + alpha r`` and calls it the generator *loss*.
The learner minimises ``E_p[g_f(V)] - E_q[f*(g_f(V))]`` over q, that is it
maximises ``E_q[f*(g_f(V))]``: Algorithm 1's ``Q = -sum f*(g_f(V))`` is a
*cost* descended by policy gradient.  As a reward to maximise (with the true
reward added, as the paper does) the imitation term is ``+f*(g_f(V))``: for JS
it is GAIL's ``-log(1 - D)`` (up to a constant), for RKL ``-1 - V``, with
``V* = log(q/p)``, so maximising it minimises KL(q || p).  With the paper's
sign the learner is rewarded for moving away from the expert (we ran it: on
Reacher-v5 it ended below a random policy).

One choice the paper leaves open matters in tasks that end early (Hopper
falls): a negative per-step reward teaches the agent to end the episode.
``shift=True`` (the default) subtracts the imitation reward's minimum over the
discriminator's clipped range (:func:`reward_offset`), so it is never negative; for
JS this is exactly GAIL's ``-log(1 - D)``.  The shift is a constant: it changes
nothing but the incentive to survive.

A second choice the paper leaves open: the scale of the imitation term.  The
divergences' rewards have different ranges (RKL's shifted ``-1 - V`` spans
``[0, 2 clip]``, GAIL's ``-log(1 - D)`` about ``[0, clip]``), so one ``alpha``
weighs the true reward differently for each.  ``imitation_scale="running"``
(the default) divides the imitation term by its running standard deviation
(stable-baselines3's :class:`RunningMeanStd`, updated after every
discriminator update with the new discriminator's rewards on the rollout just
collected): every divergence's
term then has unit scale and ``alpha`` means the same for all.  Dividing
keeps the sign, so the shift's nonnegativity stays.  ``"raw"`` is the
paper's formula as printed.

The generator is stable-baselines3's PPO on a ``DummyVecEnv`` of ``n_envs``
environments (each inside a :class:`Monitor`, so the logged returns are the
true ones).  The discriminator is updated by a callback after every rollout
(between the rollout and PPO's update, never inside an environment step) on
the rollout's state-action pairs, as the environments saw them, and a batch
of expert pairs.  :class:`VIMRewardVecEnv` then rewards the whole rollout in
one batched call of the updated discriminator, every environment and step at
once (``reward_timing="rollout"``, the default), or each step in one call over
the environments (``"step"``, by the discriminator of the rollout before).

Where each piece lives: the discriminator, the formulas and the reward wrapper in
:mod:`~tabular_fdiv.mujoco.reward`, the expert in :mod:`~tabular_fdiv.mujoco.expert`, f-VIM's loop in
:mod:`~tabular_fdiv.mujoco.vim`, a run directory's logs and checkpoints in :mod:`~tabular_fdiv.mujoco.rundir`,
and the extra's imports in :mod:`~tabular_fdiv.mujoco.deps`.  This module is the one to import.
"""

from __future__ import annotations

from tabular_fdiv.mujoco.deps import PPO, gym, torch  # first: it keeps the legacy gym notice off stderr
from tabular_fdiv.mujoco.expert import train_expert
from tabular_fdiv.mujoco.reward import (SCALE_EPS, Discriminator, VIMRewardVecEnv, imitation_reward, make_vec_env,
                                        mixed_reward, reward_offset, variational_objective)
from tabular_fdiv.mujoco.rundir import check_device
from tabular_fdiv.mujoco.runlogs import (DEFAULT_IMITATION_SCALE, DEFAULT_REWARD_TIMING, IMITATION_SCALES,
                                         REWARD_TIMINGS, load_curves)
from tabular_fdiv.mujoco.vim import save_checkpoint, train_vim

__all__ = ["Discriminator", "variational_objective", "imitation_reward", "reward_offset", "mixed_reward",
           "VIMRewardVecEnv", "make_vec_env", "IMITATION_SCALES", "DEFAULT_IMITATION_SCALE", "REWARD_TIMINGS",
           "DEFAULT_REWARD_TIMING",
           "train_expert", "train_vim", "load_curves", "check_device",
           "SCALE_EPS", "save_checkpoint", "PPO", "gym", "torch"]
