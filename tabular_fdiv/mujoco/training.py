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
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
import zipfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

from tabular_fdiv.divergences import Divergence, get_divergence, variational_bound_samples
from tabular_fdiv.errors import FdivError
from tabular_fdiv.mujoco.runlogs import (COLUMNS, DEFAULT_IMITATION_SCALE, DEFAULT_REWARD_TIMING, EXPERT_CHECKPOINT, EXPERT_COLUMNS,
                      EXPERT_CONFIG, EXPERT_PROGRESS, EXTRA_COLUMNS, IMITATION_SCALES,
                      PROGRESS, REWARD_TIMINGS, WEIGHT_COLUMNS, WEIGHTS, check_task, load_curves,
                      run_dir_state, EXPERT_ALGOS, EXPERT_EVAL, EXPERT_EVAL_COLUMNS, EXPERT_REFERENCES,
                      EXPERT_STOP_FRACTION, REFERENCE_SOURCE, expert_stop)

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

__all__ = ["Discriminator", "variational_objective", "imitation_reward", "reward_offset", "mixed_reward",
           "VIMRewardVecEnv", "make_vec_env", "IMITATION_SCALES", "DEFAULT_IMITATION_SCALE", "REWARD_TIMINGS",
           "DEFAULT_REWARD_TIMING",
           "train_expert", "train_vim", "load_curves", "check_device"]

#: Added to the running variance before the square root (as stable-baselines3's VecNormalize does).
SCALE_EPS = 1e-8


class Discriminator(torch.nn.Module):
    """``V_w(s, a)``: an MLP on the concatenated observation and action, one output, clipped to ``[-clip, clip]``.

    The clip keeps ``g_f`` and ``f*`` finite where the learner leaves the
    expert's support (there the rkl objective is unbounded: the true divergence
    is infinite).
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden: int = 64, clip: float = 10.0) -> None:
        super().__init__()
        self.clip = float(clip)
        self.net = torch.nn.Sequential(torch.nn.Linear(obs_dim + act_dim, hidden), torch.nn.Tanh(),
                                       torch.nn.Linear(hidden, hidden), torch.nn.Tanh(), torch.nn.Linear(hidden, 1))

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return torch.clamp(self.net(torch.cat([obs, act], dim=-1)).squeeze(-1), -self.clip, self.clip)

    def snapshot(self) -> Callable[[np.ndarray], np.ndarray]:
        """The network as a numpy function of concatenated ``(n, obs + act)`` float32 pairs, weights frozen now.

        A tiny MLP on a handful of rows costs microseconds in numpy and tens of
        microseconds through torch's dispatcher: the reward of every step uses this.
        """
        layers = [(m.weight.detach().cpu().numpy().T.copy(), m.bias.detach().cpu().numpy().copy())
                  for m in self.net if isinstance(m, torch.nn.Linear)]
        (w1, b1), (w2, b2), (w3, b3) = layers
        lo, hi = -self.clip, self.clip

        def v(x: np.ndarray) -> np.ndarray:
            h = x @ w1
            h += b1
            np.tanh(h, out=h)
            h = h @ w2
            h += b2
            np.tanh(h, out=h)
            out = (h @ w3)[:, 0]
            out += b3
            np.maximum(out, lo, out=out)
            return np.minimum(out, hi, out=out)

        return v


def variational_objective(div: str | Divergence, v_expert: torch.Tensor, v_learner: torch.Tensor) -> torch.Tensor:
    """``mean g_f(V_expert) - mean f*(g_f(V_learner))``: a lower bound on ``D_f(expert, learner)``.

    The registry's sample-mean bound (:func:`~tabular_fdiv.divergences.variational_bound_samples`),
    with its boundary rule; ``g_f`` maps into ``dom f*``, so on a discriminator's output it is finite.
    """
    d = get_divergence(div)
    return variational_bound_samples(d, d.g_f(v_expert), d.g_f(v_learner))


def imitation_reward(div: str | Divergence, v: Any, *, offset: float = 0.0) -> Any:
    """The generator's reward from the discriminator: ``f*(g_f(V)) - offset`` (Algorithm 1's negated cost).

    On torch tensors or numpy arrays alike (the registry's formulas are array-API).
    """
    d = get_divergence(div)
    return d.f_star(d.g_f(v)) - offset


def reward_offset(div: str | Divergence, clip: float) -> float:
    """The least imitation reward a discriminator clipped to ``[-clip, clip]`` gives.

    ``f*`` increases on its domain and ``g_f`` is monotone (decreasing for rkl's
    ``-exp(v)``), so the minimum of ``f*(g_f(V))`` sits at one end of the range.
    """
    d = get_divergence(div)
    ends = d.f_star(d.g_f(np.array([-float(clip), float(clip)])))
    return float(np.min(ends))


def mixed_reward(div: str | Divergence, v: Any, true_reward: Any, alpha: float, *, offset: float = 0.0,
                 scale: float = 1.0) -> Any:
    """``(1 - alpha) (f*(g_f(V)) - offset) / scale + alpha r``: the mixed generator reward (see the module note)."""
    if not 0.0 <= float(alpha) <= 1.0:
        raise FdivError(f"alpha: must lie in [0, 1], got {alpha!r}")
    if not float(scale) > 0.0:
        raise FdivError(f"scale: must be positive, got {scale!r}")
    return (1.0 - alpha) * imitation_reward(div, v, offset=offset) / scale + alpha * true_reward


def _check_scale(imitation_scale: Any) -> str:
    if imitation_scale not in IMITATION_SCALES:
        raise FdivError(f"imitation_scale: must be one of {', '.join(IMITATION_SCALES)}, got {imitation_scale!r}")
    return str(imitation_scale)


class VIMRewardVecEnv(VecEnvWrapper):
    """The mixed reward for every environment of a VecEnv, computed in one batched call.

    ``timing="rollout"`` (the default): a step returns ``alpha r`` only, and
    :meth:`relabel` adds ``(1 - alpha) (f*(g_f(V)) - offset) / scale`` to a whole
    rollout at its end, every environment and step in one call of the
    discriminator just updated on that rollout; the rollout's advantages are
    then recomputed.  ``timing="step"``: each step scores the environments'
    pairs in one call of a numpy snapshot of the discriminator
    (:meth:`Discriminator.snapshot`, refreshed by :meth:`sync` after each
    update), so a rollout is rewarded by the discriminator of the rollout before.
    Measured on Hopper-v5 with one environment (``benchmarks/vim_overhead.py``,
    10,240 steps): about +17% of plain PPO's CPU time with the per-step call,
    about +2.5% with the rollout-end call (the update included).

    The true rewards go to ``info["true_reward"]``; wrap environments that each
    sit in a :class:`Monitor` so that the logged episode returns are the true
    ones.  ``imitation_scale="running"`` divides the imitation term by
    ``scale``, the running standard deviation kept in ``rms`` and updated by
    :meth:`update_scale`; the discriminator's update and the statistics happen
    between rollouts, never inside a step.
    """

    def __init__(self, venv: VecEnv, disc: Discriminator, div: str | Divergence, alpha: float, *,
                 shift: bool = True, imitation_scale: str = "raw", timing: str = DEFAULT_REWARD_TIMING) -> None:
        super().__init__(venv)
        if not 0.0 <= float(alpha) <= 1.0:
            raise FdivError(f"alpha: must lie in [0, 1], got {alpha!r}")
        if timing not in REWARD_TIMINGS:
            raise FdivError(f"timing: must be one of {', '.join(REWARD_TIMINGS)}, got {timing!r}")
        self.disc, self.div, self.alpha, self.timing = disc, get_divergence(div), float(alpha), str(timing)
        self.imitation_scale = _check_scale(imitation_scale)
        self.offset = reward_offset(self.div, disc.clip) if shift else 0.0
        self.rms = RunningMeanStd(shape=())
        self.scale = 1.0
        self._coef = 1.0 - self.alpha  # (1 - alpha) / scale
        self._v = disc.snapshot()
        self._obs_dim = int(np.prod(venv.observation_space.shape))
        self._x = np.zeros((self.num_envs, self._obs_dim + int(np.prod(venv.action_space.shape))), np.float32)

    def sync(self) -> None:
        """Take the discriminator's current weights (call after each update)."""
        self._v = self.disc.snapshot()

    def imitation(self, pairs: np.ndarray) -> np.ndarray:
        """The unscaled, shifted imitation reward ``f*(g_f(V)) - offset`` of concatenated pairs, now."""
        return imitation_reward(self.div, self._v(np.asarray(pairs, dtype=np.float32)).astype(np.float64),
                                offset=self.offset)

    def update_scale(self, imitation: np.ndarray) -> None:
        """Feed imitation rewards to the running statistics; ``scale`` becomes their running std."""
        if self.imitation_scale == "running" and len(imitation):
            self.rms.update(np.asarray(imitation, dtype=np.float64).reshape(-1))
            self.set_scale(float(np.sqrt(self.rms.var + SCALE_EPS)))

    def set_scale(self, scale: float) -> None:
        self.scale = float(scale)
        self._coef = (1.0 - self.alpha) / self.scale

    def relabel(self, rewards: np.ndarray, imitation: np.ndarray) -> None:
        """Add the scaled imitation term to a rollout's ``(n_steps, n_envs)`` rewards, in place."""
        rewards += (self._coef * np.asarray(imitation, dtype=np.float64).reshape(rewards.shape)).astype(rewards.dtype)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self._x[:, :self._obs_dim] = obs.reshape(self.num_envs, -1)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        if self.timing == "step":
            self._x[:, self._obs_dim:] = actions.reshape(self.num_envs, -1)
        self.venv.step_async(actions)

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        for info, r in zip(infos, rewards.tolist()):
            info["true_reward"] = r
        if self.timing == "rollout":
            return obs, (self.alpha * rewards).astype(np.float32), dones, infos
        # one call for every environment: the pairs (obs before the step, action) are in self._x
        mixed = self._coef * imitation_reward(self.div, self._v(self._x), offset=self.offset) + self.alpha * rewards
        self._x[:, :self._obs_dim] = obs.reshape(self.num_envs, -1)  # after a done: the next episode's first
        return obs, mixed.astype(np.float32), dones, infos


def make_vec_env(env_id: str, n_envs: int = 1) -> DummyVecEnv:
    """``n_envs`` copies of ``env_id``, each inside a :class:`Monitor`, in one ``DummyVecEnv``.

    Seeded by the algorithm (stable-baselines3 seeds environment ``i`` with ``seed + i``).
    """
    if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or int(n_envs) < 1:
        raise FdivError(f"n_envs: must be an integer >= 1, got {n_envs!r}")
    _make_env(env_id, 0).close()  # an unknown id fails here, in one line
    return DummyVecEnv([lambda: Monitor(gym.make(env_id)) for _ in range(int(n_envs))])


class _RolloutCallback(BaseCallback):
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


class _VIMCallback(_RolloutCallback):
    """Updates the discriminator after each rollout, logs the curve, checkpoints now and then."""

    def __init__(self, wrapper: VIMRewardVecEnv, opt: torch.optim.Optimizer, demos: dict[str, np.ndarray],
                 out: Path, disc_steps: int, batch: int, rng: np.random.Generator, total: int,
                 elapsed0: float, checkpoint_every_s: float,
                 on_chunk: Callable[[dict[str, Any]], None] | None) -> None:
        super().__init__(elapsed0, checkpoint_every_s)
        self.wrapper, self.disc, self.div, self.opt, self.out = wrapper, wrapper.disc, wrapper.div, opt, out
        self.exp_obs = torch.as_tensor(demos["observations"], dtype=torch.float32)
        self.exp_act = torch.as_tensor(demos["actions"], dtype=torch.float32)
        self.disc_steps, self.batch, self.total = disc_steps, batch, total
        self.rng, self.on_chunk = rng, on_chunk
        self.last = (math.nan, math.nan)
        self.updates = 0

    def save(self) -> None:
        save_checkpoint(self.model, self.wrapper, self.opt, self.rng, self.out)

    def _weights_row(self, batch: int, objective: float, v_e: torch.Tensor, v_l: torch.Tensor) -> list[float]:
        """One row of ``weights.csv`` (:data:`WEIGHT_COLUMNS`): the batch's loss and, on expert and on
        learner pairs, the mean and 10/50/90% quantiles of ``g_f(V)`` and of ``f*(g_f(V))`` (unshifted)."""
        qs = torch.tensor([0.1, 0.5, 0.9], dtype=torch.float64)
        row = [int(self.num_timesteps), self.updates, batch, -objective, self.wrapper.offset]
        for v in (v_e, v_l):
            g = self.div.g_f(v.double())
            for x in (g, self.div.f_star(g)):
                row.append(float(x.mean()))
                row.extend(float(q) for q in torch.quantile(x, qs))
        return row

    def _on_rollout_end(self) -> None:
        buf = self.model.rollout_buffer  # (n_steps, n_envs, .): the observations the actions were taken in
        space = self.model.action_space
        obs = torch.as_tensor(buf.observations.reshape(-1, buf.observations.shape[-1]), dtype=torch.float32)
        act = torch.as_tensor(np.clip(buf.actions.reshape(-1, buf.actions.shape[-1]), space.low, space.high),
                              dtype=torch.float32)  # clipped as PPO clips them before stepping
        objective = torch.tensor(math.nan)
        rows = []
        for k in range(self.disc_steps):
            i = torch.as_tensor(self.rng.integers(len(self.exp_obs), size=self.batch))
            j = torch.as_tensor(self.rng.integers(len(obs), size=self.batch))
            v_e, v_l = self.disc(self.exp_obs[i], self.exp_act[i]), self.disc(obs[j], act[j])
            objective = variational_objective(self.div, v_e, v_l)
            rows.append(self._weights_row(k, float(objective.detach()), v_e.detach(), v_l.detach()))
            self.opt.zero_grad()
            (-objective).backward()
            self.opt.step()
        with open(self.out / WEIGHTS, "a", newline="") as fh:
            csv.writer(fh).writerows(rows)
        self.updates += 1
        with torch.no_grad():  # the bound on the whole rollout against as many expert pairs
            i = torch.as_tensor(self.rng.integers(len(self.exp_obs), size=len(obs)))
            v_learner = self.disc(obs, act)
            estimate = float(variational_objective(self.div, self.disc(self.exp_obs[i], self.exp_act[i]), v_learner))
            imitation = imitation_reward(self.div, v_learner.double(), offset=self.wrapper.offset).numpy()
        self.wrapper.sync()
        self.wrapper.update_scale(imitation)  # the new discriminator's rewards on the learner's latest pairs
        if self.wrapper.timing == "rollout":  # reward this rollout now, then redo its advantages
            self.wrapper.relabel(buf.rewards, imitation)
            buf.compute_returns_and_advantage(last_values=self.locals["values"], dones=self.locals["dones"])
        episodes = list(self.model.ep_info_buffer)[-10:]  # Monitor's episodes: true returns
        mean_return = float(np.mean([e["r"] for e in episodes])) if episodes else math.nan
        self.last = (float(objective.detach()), estimate)
        row = [self.num_timesteps, mean_return, float(objective.detach()), estimate, self.wrapper.scale,
               self.elapsed()]
        with open(self.out / PROGRESS, "a", newline="") as fh:
            csv.writer(fh).writerow(row)
        if self.on_chunk is not None:
            self.on_chunk(dict(zip(COLUMNS + EXTRA_COLUMNS, row), timesteps=self.total))


def save_checkpoint(model: Any, wrapper: VIMRewardVecEnv, opt: torch.optim.Optimizer, rng: np.random.Generator,
                    out: Path) -> None:
    """``checkpoint.zip`` (PPO) and ``discriminator.pt`` (network, optimiser, running scale, sampler), each
    written whole and then renamed, the discriminator's last: a run is resumable at the step both name."""
    out = Path(out)
    model.save(out / "checkpoint.tmp.zip")
    state = {"disc": wrapper.disc.state_dict(), "opt": opt.state_dict(), "steps": int(model.num_timesteps),
             "rms": [float(wrapper.rms.mean), float(wrapper.rms.var), float(wrapper.rms.count)],
             "scale": float(wrapper.scale), "rng": rng.bit_generator.state}
    torch.save(state, out / "discriminator.tmp.pt")
    os.replace(out / "checkpoint.tmp.zip", out / "checkpoint.zip")
    os.replace(out / "discriminator.tmp.pt", out / "discriminator.pt")


def _make_env(env_id: str, seed: int) -> gym.Env:
    try:
        env = gym.make(env_id)
    except Exception as e:  # gymnasium raises several types for unknown ids
        raise FdivError(f"env: cannot make {env_id!r}: {e}") from None
    env.reset(seed=seed)
    env.action_space.seed(seed)
    return env


def _episodes(env: gym.Env, act: Any, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    obs_l, act_l, rets = [], [], []
    for k in range(n):
        obs, _ = env.reset(seed=seed + k)
        done, ret = False, 0.0
        while not done:
            a = act(obs)
            obs_l.append(obs)
            act_l.append(a)
            obs, r, term, trunc, _ = env.step(a)
            ret += float(r)
            done = term or trunc
        rets.append(ret)
    return np.asarray(obs_l, dtype=np.float32), np.asarray(act_l, dtype=np.float32), np.asarray(rets)


def train_expert(env_id: str, *, timesteps: int, out: str | Path, seed: int = 0, episodes: int = 20,
                 algo: str = "ppo", stop_fraction: float | None = None, eval_every: int | None = None,
                 eval_episodes: int = 5, n_steps: int = 2048, threads: int = 1, checkpoint_every_s: float = 60.0,
                 on_chunk: Callable[[dict[str, Any]], None] | None = None, force: bool = False) -> dict[str, Any]:
    """Train a stable-baselines3 expert (``algo``: ``ppo`` or ``sac``), save it and a demonstration file;
    report expert, random and reference returns and why it stopped.

    Writes ``expert.zip``, ``demos.npz`` (``observations``, ``actions``,
    ``episode_returns``; compressed: Ant's contact forces are mostly zeros) and
    ``expert.json`` (the summary, written last: its presence marks a finished
    expert) under ``out``.  While it trains it logs ``expert-progress.csv``
    (:data:`EXPERT_COLUMNS`, one row per PPO rollout of ``n_steps`` steps or per
    1,000 SAC steps; ``on_chunk`` gets each row as a dict with ``timesteps``, the
    budget) and checkpoints ``expert-checkpoint.zip`` at the first rollout boundary
    after every ``checkpoint_every_s`` seconds (0: every rollout; SAC's replay
    buffer is not saved: a resumed SAC expert refills it).

    The stopping rule: with ``eval_every`` (default: ``timesteps``, one evaluation at
    the end) the expert is evaluated every ``eval_every`` steps on ``eval_episodes``
    deterministic episodes (``expert-eval.csv``, :data:`EXPERT_EVAL_COLUMNS`) and
    stops at the first of: the evaluation reaching ``stop_fraction`` (default
    :data:`EXPERT_STOP_FRACTION`) of the way from a random policy to the task's public
    reference (:data:`EXPERT_REFERENCES`, source :data:`REFERENCE_SOURCE`), a plateau
    (:func:`expert_stop`), or the ``timesteps`` budget; ``stopped`` in the summary
    says which.  An interrupted expert resumes from its checkpoint if it was
    started with the same env, seed and algorithm (``expert-config.json``);
    ``timesteps`` may grow; a finished expert of the same settings is reported,
    not retrained; a directory holding other settings, or a file at ``out``, is
    refused before any work unless ``force``
    (:func:`~tabular_fdiv.mujoco.runlogs.run_dir_state`).  The checkpoint is removed
    once ``expert.json`` is written.  ``learn_s`` is this call's training time,
    ``elapsed_s`` all calls'.
    """
    check_task(env_id)
    _check_run(timesteps, seed)
    if algo not in EXPERT_ALGOS:
        raise FdivError(f"algo: must be one of {', '.join(EXPERT_ALGOS)} (got {algo!r})")
    fraction = EXPERT_STOP_FRACTION if stop_fraction is None else stop_fraction
    if isinstance(fraction, bool) or not isinstance(fraction, (int, float)) or not 0.0 < float(fraction) <= 1.0:
        raise FdivError(f"stop_fraction: must be a number in (0, 1] (got {stop_fraction!r})")
    every = int(timesteps) if eval_every is None else eval_every
    for name, v in (("episodes", episodes), ("n_steps", n_steps), ("threads", threads), ("eval_every", every),
                    ("eval_episodes", eval_episodes)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) < 1:
            raise FdivError(f"{name}: must be an integer >= 1 (got {v!r})")
    if isinstance(checkpoint_every_s, bool) or not isinstance(checkpoint_every_s, (int, float)) \
            or not checkpoint_every_s >= 0:
        raise FdivError(f"checkpoint_every_s: must be a number >= 0, got {checkpoint_every_s!r}")
    out = Path(out)
    config = {"env": env_id, "seed": int(seed), "algo": algo, "n_steps": min(int(n_steps), int(timesteps))}
    state, _ = run_dir_state(out, config, timesteps=int(timesteps), force=force, expert=True)  # before any work
    if state == "done":
        return json.loads((out / "expert.json").read_text())
    Algo = SAC if algo == "sac" else PPO
    env = _make_env(env_id, seed)
    ckpt, log, cfg, evlog = out / EXPERT_CHECKPOINT, out / EXPERT_PROGRESS, out / EXPERT_CONFIG, out / EXPERT_EVAL
    resuming = state == "resume"
    if resuming:
        old = json.loads(cfg.read_text())
        config["n_steps"] = int(old.get("n_steps", config["n_steps"]))  # the checkpoint's (PPO.load restores it)
    out.mkdir(parents=True, exist_ok=True)  # only once the inputs are known good: nothing left behind on error
    torch.manual_seed(seed)
    torch.set_num_threads(int(threads))
    _, _, random_rets = _episodes(env, lambda o: env.action_space.sample(), 10, seed + 2000)
    random_return = float(random_rets.mean())
    reference = EXPERT_REFERENCES.get(env_id.rpartition("-")[0])
    done, elapsed0 = 0, 0.0
    evals: list[float] = []
    if resuming:
        model = _load_ppo(ckpt, env, "cpu", Algo)
        done = int(model.num_timesteps)
        elapsed0 = _truncate_progress(log, done, EXPERT_COLUMNS, EXPERT_COLUMNS)
        evals = _truncate_evals(evlog, done)
    else:
        if algo == "sac":
            model = SAC("MlpPolicy", env, seed=seed, device="cpu", verbose=0)
        else:
            model = PPO("MlpPolicy", env, n_steps=config["n_steps"], seed=seed, device="cpu", verbose=0)
        with open(log, "w", newline="") as fh:
            csv.writer(fh).writerow(EXPERT_COLUMNS)
        with open(evlog, "w", newline="") as fh:
            csv.writer(fh).writerow(EXPERT_EVAL_COLUMNS)
    tmp = out / "expert-config.json.tmp"
    tmp.write_text(json.dumps({**config, "timesteps": int(timesteps), "eval_every": int(every),
                               "stop_fraction": float(fraction)}, indent=2))
    os.replace(tmp, cfg)
    learn_s = 0.0  # training only: the evaluations are off the clock
    cb = _ExpertCallback(log, ckpt, int(timesteps), elapsed0, float(checkpoint_every_s), on_chunk,
                         1000 if algo == "sac" else 1)
    stopped = expert_stop(evals, random_return, reference, fraction=float(fraction))  # a resumed expert's
    while stopped is None and int(model.num_timesteps) < int(timesteps):
        chunk = min(int(every), int(timesteps) - int(model.num_timesteps))
        t0 = time.perf_counter()
        model.learn(chunk, callback=cb, reset_num_timesteps=False)
        learn_s += time.perf_counter() - t0
        t1 = time.perf_counter()
        _, _, rets = _episodes(env, lambda o: model.predict(o, deterministic=True)[0], int(eval_episodes),
                               seed + 3000 + len(evals))
        evals.append(float(rets.mean()))
        score = (evals[-1] - random_return) / (reference - random_return) if reference not in (None, random_return) \
            else math.nan
        with open(evlog, "a", newline="") as fh:
            csv.writer(fh).writerow([int(model.num_timesteps), evals[-1], float(rets.std()), score,
                                     elapsed0 + learn_s])
        stopped = expert_stop(evals, random_return, reference, fraction=float(fraction))
        cb.t0 += time.perf_counter() - t1  # the log's clock counts training only
    stopped = stopped or "budget"
    model.save(out / "expert.zip")
    obs, act, rets = _episodes(env, lambda o: model.predict(o, deterministic=True)[0], int(episodes), seed + 1000)
    np.savez_compressed(out / "demos.npz", observations=obs, actions=act, episode_returns=rets)
    expert_return = float(rets.mean())
    summary = {"env": env_id, "algo": algo, "timesteps": int(model.num_timesteps), "budget": int(timesteps),
               "seed": seed, "expert_return": expert_return, "expert_return_std": float(rets.std()),
               "random_return": random_return, "reference_return": reference,
               "reference_source": REFERENCE_SOURCE if reference is not None else "no reference",
               "reference_fraction": ((expert_return - random_return) / (reference - random_return)
                                      if reference not in (None, random_return) else None),
               "stop_fraction": float(fraction), "stopped": stopped, "evaluations": len(evals),
               "demo_pairs": int(len(obs)), "learn_s": learn_s, "elapsed_s": elapsed0 + learn_s,
               "resumed_from": done}
    tmp = out / "expert.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2))
    os.replace(tmp, out / "expert.json")
    ckpt.unlink(missing_ok=True)  # expert.zip is the finished model
    return summary


def _truncate_evals(path: Path, steps: int) -> list[float]:
    """Keep the evaluations up to the checkpoint's step; their returns."""
    rows: list[list[str]] = []
    if path.is_file():
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    kept = [r for r in rows[1:] if r and float(r[0]) <= steps] if rows and rows[0] == list(EXPERT_EVAL_COLUMNS) else []
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(EXPERT_EVAL_COLUMNS)
        w.writerows(kept)
    os.replace(tmp, path)
    return [float(r[1]) for r in kept]


class _ExpertCallback(_RolloutCallback):
    """Logs the expert's learning curve after each rollout (every ``log_every`` steps at most) and
    checkpoints it now and then."""

    def __init__(self, log: Path, ckpt: Path, total: int, elapsed0: float, checkpoint_every_s: float,
                 on_chunk: Callable[[dict[str, Any]], None] | None, log_every: int = 1) -> None:
        super().__init__(elapsed0, checkpoint_every_s)
        self.log, self.ckpt, self.total, self.on_chunk = log, ckpt, total, on_chunk
        self.log_every, self.logged = int(log_every), -1

    def _on_training_start(self) -> None:
        if self.logged < 0:  # the clock runs from the first chunk: later chunks continue it
            super()._on_training_start()
            self.logged = int(self.model.num_timesteps)

    def save(self) -> None:
        tmp = self.ckpt.with_name(self.ckpt.stem + ".tmp.zip")
        self.model.save(tmp)
        os.replace(tmp, self.ckpt)

    def _on_rollout_end(self) -> None:
        steps = int(self.model.num_timesteps)
        if steps - self.logged < self.log_every:
            return
        self.logged = steps
        episodes = list(self.model.ep_info_buffer)[-10:]  # Monitor's episodes
        mean_return = float(np.mean([e["r"] for e in episodes])) if episodes else math.nan
        row = [steps, mean_return, self.elapsed()]
        with open(self.log, "a", newline="") as fh:
            csv.writer(fh).writerow(row)
        if self.on_chunk is not None:
            self.on_chunk(dict(zip(EXPERT_COLUMNS, row), timesteps=self.total))


def _check_run(timesteps: Any, seed: Any) -> None:
    for name, v, lo in (("timesteps", timesteps, 1), ("seed", seed, 0)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) < lo:
            raise FdivError(f"{name}: must be an integer >= {lo}, got {v!r}")


def _finite_or_none(x: float) -> float | None:
    """A logged mean return, or ``None`` where no episode has finished yet (the log holds nan)."""
    return float(x) if math.isfinite(float(x)) else None


def _load_demos(path: str | Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path) as z:
            demos = {k: z[k] for k in ("observations", "actions")}
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise FdivError(f"demos: cannot read {path}: {e or type(e).__name__}") from None
    if demos["observations"].ndim != 2 or demos["actions"].ndim != 2 or len(demos["observations"]) != len(demos["actions"]):
        raise FdivError(f"demos: expected 2-D observations and actions of equal length in {path}")
    for k, x in demos.items():
        if not np.issubdtype(x.dtype, np.number) or not len(x):
            raise FdivError(f"demos: {k} in {path} must be a non-empty numeric array (got dtype {x.dtype}, "
                            f"{len(x)} rows)")
        bad = ~np.isfinite(x)
        if bad.any():
            row = int(np.flatnonzero(bad.any(axis=1))[0])
            raise FdivError(f"demos: {k} in {path} must be finite (got {float(x[row][bad[row]][0])!r} in row {row})")
    return demos


def check_device(device: Any) -> str:
    """``cpu``, or ``cuda`` where torch sees a CUDA device; anything else is refused in one line."""
    if device not in ("cpu", "cuda"):
        raise FdivError(f"device: must be cpu or cuda (got {device!r})")
    if device == "cuda" and not torch.cuda.is_available():
        raise FdivError("device: cuda is not available on this machine (torch sees no CUDA device) (got 'cuda')")
    return str(device)


def _load_ppo(path: Path, env: Any, device: str, algo: Any = None) -> Any:
    """A stable-baselines3 checkpoint, or a one-line error naming the file (a corrupt zip included)."""
    try:
        return (algo or PPO).load(path, env=env, device=device)
    except Exception as e:  # stable-baselines3 raises several types for a file that is not its zip
        raise FdivError(f"checkpoint: cannot load {path}: {type(e).__name__}; --force starts over") from None


def _truncate_weights(path: Path, steps: int) -> int:
    """Keep the rows of ``weights.csv`` up to the checkpoint's step (later ones are redone); the next update's
    index.  A run from before the log gets a fresh one (its earlier updates are not logged)."""
    rows: list[list[str]] = []
    if path.is_file():
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    kept = [r for r in rows[1:] if r and float(r[0]) <= steps] if rows and rows[0] == list(WEIGHT_COLUMNS) else []
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(WEIGHT_COLUMNS)
        w.writerows(kept)
    os.replace(tmp, path)
    return int(float(kept[-1][1])) + 1 if kept else 0


def _truncate_progress(path: Path, steps: int, required: tuple[str, ...] = COLUMNS,
                       columns: tuple[str, ...] = COLUMNS + EXTRA_COLUMNS) -> float:
    """Keep the rows of the log ``path`` up to the checkpoint's step (later ones are redone), rewritten with
    ``columns`` (a column an older log lacks reads nan); the elapsed time there.  The log's header must
    start with ``required``."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header = rows[0] if rows else []
    if header[:len(required)] != list(required):
        raise FdivError(f"out: {path} is not a progress log")
    kept = [r for r in rows[1:] if r and float(r[0]) <= steps]
    tmp = path.with_name(path.name + ".tmp")  # whole, then renamed: a kill here leaves the old log
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in kept:
            w.writerow((r + ["nan"] * len(columns))[:len(columns)])
    os.replace(tmp, path)
    if kept and "elapsed_s" in header:
        last = float(kept[-1][header.index("elapsed_s")])
        return last if math.isfinite(last) else 0.0
    return 0.0


def train_vim(env_id: str, *, divergence: str, demos: str | Path, timesteps: int, out: str | Path,
              alpha: float = 0.2, seed: int = 0, device: str = "cpu", n_steps: int = 2048,
              disc_steps: int = 10, batch: int = 256, lr: float = 3e-4, threads: int = 1,
              shift: bool = True, imitation_scale: str = DEFAULT_IMITATION_SCALE, n_envs: int = 1,
              reward_timing: str = DEFAULT_REWARD_TIMING, checkpoint_every_s: float = 60.0,
              on_chunk: Callable[[dict[str, Any]], None] | None = None, force: bool = False) -> dict[str, Any]:
    """f-VIM with PPO as the generator; resumes from ``out`` if a checkpoint is there.

    Logs ``progress.csv`` under ``out``, one row per rollout (``n_steps * n_envs``
    environment steps): steps, mean true episodic return of the last ten
    episodes, discriminator objective, divergence estimate, the imitation
    term's divisor, wall seconds of training so far.  ``on_chunk`` gets each row
    as a dict (with ``timesteps``, the target).  Checkpoints (``checkpoint.zip``,
    ``discriminator.pt``) are written at the first rollout boundary after every
    ``checkpoint_every_s`` seconds (0: every rollout) and at the end; a resumed
    run drops the logged rows past its checkpoint and redoes them.  A run
    directory is resumed only with the settings it was started with
    (:data:`~tabular_fdiv.mujoco.runlogs.RESUME_KEYS`); ``timesteps`` may grow; a finished
    run of the same settings is reported, not retrained; anything else in ``out`` is refused before
    any work unless ``force`` (:func:`~tabular_fdiv.mujoco.runlogs.run_dir_state`).  Every
    discriminator batch is logged to ``weights.csv`` (:data:`~tabular_fdiv.mujoco.runlogs.WEIGHT_COLUMNS`).  In
    the summary ``learn_s`` and ``learn_cpu_s`` are this call's, ``elapsed_s``
    all calls' (the log's clock).
    """
    d = get_divergence(divergence)
    check_task(env_id)
    _check_run(timesteps, seed)
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not 0.0 <= float(alpha) <= 1.0:
        raise FdivError(f"alpha: must be a number in [0, 1], got {alpha!r}")
    check_device(device)
    imitation_scale = _check_scale(imitation_scale)
    if reward_timing not in REWARD_TIMINGS:
        raise FdivError(f"reward_timing: must be one of {', '.join(REWARD_TIMINGS)}, got {reward_timing!r}")
    for name, v in (("n_steps", n_steps), ("disc_steps", disc_steps), ("batch", batch), ("threads", threads)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) < 1:
            raise FdivError(f"{name}: must be an integer >= 1, got {v!r}")
    demo = _load_demos(demos)
    out = Path(out)
    n_steps = min(int(n_steps), max(1, int(timesteps) // int(n_envs)))
    config = {"env": env_id, "divergence": d.key, "alpha": float(alpha), "seed": int(seed),
              "timesteps": int(timesteps), "shift": bool(shift), "imitation_scale": imitation_scale,
              "n_envs": int(n_envs), "reward_timing": reward_timing, "n_steps": n_steps, "disc_steps": int(disc_steps), "batch": int(batch),
              "lr": float(lr)}
    state, logged = run_dir_state(out, config, timesteps=int(timesteps), force=force)  # before any work
    if state == "done":  # a finished run of these settings (no checkpoint kept): nothing to train
        curve = load_curves(out)
        return {"env": env_id, "divergence": d.key, "steps": logged,
                "final_mean_true_return": _finite_or_none(curve["mean_true_return"][-1]),
                "resumed_from": logged, "imitation_scale": imitation_scale, "alpha": float(alpha),
                "learn_s": 0.0, "learn_cpu_s": 0.0,
                "elapsed_s": float(curve["elapsed_s"][-1]) if "elapsed_s" in curve else None}
    venv = make_vec_env(env_id, n_envs)
    obs_dim, act_dim = venv.observation_space.shape[0], venv.action_space.shape[0]
    if demo["observations"].shape[1] != obs_dim or demo["actions"].shape[1] != act_dim:
        raise FdivError(f"demos: shapes {demo['observations'].shape[1]}, {demo['actions'].shape[1]} do not match "
                        f"{env_id}'s observation and action sizes {obs_dim}, {act_dim}")
    ckpt, dpt = out / "checkpoint.zip", out / "discriminator.pt"
    resuming = state == "resume"
    if resuming:
        old = json.loads((out / "config.json").read_text())
        config["n_steps"] = int(old.get("n_steps", n_steps))  # the checkpoint's (PPO.load restores it)
    out.mkdir(parents=True, exist_ok=True)  # only once the inputs are known good
    torch.manual_seed(seed)
    torch.set_num_threads(int(threads))
    disc = Discriminator(obs_dim, act_dim)
    opt = torch.optim.Adam(disc.parameters(), lr=lr)
    rng = np.random.default_rng(seed)
    wrapper = VIMRewardVecEnv(venv, disc, d.key, float(alpha), shift=shift, imitation_scale=imitation_scale,
                              timing=reward_timing)
    done, elapsed0 = 0, 0.0
    if resuming:
        model = _load_ppo(ckpt, wrapper, device)
        try:
            state = torch.load(dpt)
            if not isinstance(state, dict) or not {"disc", "opt"} <= set(state):
                raise ValueError("not a discriminator checkpoint")
        except Exception as e:  # torch raises several types for a file that is not its checkpoint
            raise FdivError(f"checkpoint: cannot load {dpt}: {type(e).__name__}; --force starts the run over") from None
        if int(state.get("steps", model.num_timesteps)) != int(model.num_timesteps):
            raise FdivError(f"out: {str(out)!r}: the checkpoints disagree on the step "
                            f"({state.get('steps')} and {model.num_timesteps}); delete the run to redo it")
        disc.load_state_dict(state["disc"])
        opt.load_state_dict(state["opt"])
        wrapper.sync()
        if "rms" in state:
            wrapper.rms.mean, wrapper.rms.var, wrapper.rms.count = (np.float64(x) for x in state["rms"])
            wrapper.set_scale(float(state["scale"]))
        if "rng" in state:
            rng.bit_generator.state = state["rng"]
        done = int(model.num_timesteps)
        elapsed0 = _truncate_progress(out / PROGRESS, done)
        updates = _truncate_weights(out / WEIGHTS, done)
    else:
        model = PPO("MlpPolicy", wrapper, n_steps=n_steps, seed=seed, device=device, verbose=0)
        with open(out / PROGRESS, "w", newline="") as fh:
            csv.writer(fh).writerow(COLUMNS + EXTRA_COLUMNS)
        with open(out / WEIGHTS, "w", newline="") as fh:
            csv.writer(fh).writerow(WEIGHT_COLUMNS)
        updates = 0
        if imitation_scale == "running" and reward_timing == "step":
            # the first rollout's scale: the untrained discriminator on expert pairs
            k = rng.integers(len(demo["observations"]), size=min(len(demo["observations"]), n_steps * int(n_envs)))
            wrapper.update_scale(wrapper.imitation(np.concatenate([demo["observations"][k], demo["actions"][k]], 1)))
    tmp = out / "config.json.tmp"
    tmp.write_text(json.dumps({**config, "clip": disc.clip}, indent=2))
    os.replace(tmp, out / "config.json")
    remaining = int(timesteps) - done
    cb = _VIMCallback(wrapper, opt, demo, out, int(disc_steps), int(batch), rng, int(timesteps), elapsed0,
                      float(checkpoint_every_s), on_chunk)
    cb.updates = updates
    t0, c0 = time.perf_counter(), time.process_time()
    if remaining > 0:
        model.learn(remaining, callback=cb, reset_num_timesteps=False)
        save_checkpoint(model, wrapper, opt, rng, out)
    learn_s, learn_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    venv.close()
    curve = load_curves(out)
    return {"env": env_id, "divergence": d.key, "steps": int(model.num_timesteps),
            "final_mean_true_return": _finite_or_none(curve["mean_true_return"][-1]) if len(curve["steps"]) else None,
            "resumed_from": done, "imitation_scale": imitation_scale, "alpha": float(alpha),
            "learn_s": learn_s, "learn_cpu_s": learn_cpu_s, "elapsed_s": elapsed0 + learn_s}
