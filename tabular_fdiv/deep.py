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

The generator is stable-baselines3's PPO; the learned reward reaches it through
a gymnasium reward wrapper, the discriminator is updated by a callback after
every rollout on the rollout's state-action pairs and a batch of expert pairs.
"""

from __future__ import annotations

import csv
import json
import math
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .divergences import Divergence, get_divergence, variational_bound_samples
from .errors import FdivError
from .runlogs import COLUMNS, PROGRESS, load_curves

try:  # the optional extra
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor
    import torch
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError("tabular_fdiv.deep needs the optional extra: pip install 'tabular-fdiv[mujoco]'") from exc

__all__ = ["Discriminator", "variational_objective", "imitation_reward", "reward_offset", "mixed_reward",
           "RewardWrapper",
           "train_expert", "train_vim", "load_curves"]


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


def variational_objective(div: str | Divergence, v_expert: torch.Tensor, v_learner: torch.Tensor) -> torch.Tensor:
    """``mean g_f(V_expert) - mean f*(g_f(V_learner))``: a lower bound on ``D_f(expert, learner)``.

    The registry's sample-mean bound (:func:`~tabular_fdiv.divergences.variational_bound_samples`),
    with its boundary rule; ``g_f`` maps into ``dom f*``, so on a discriminator's output it is finite.
    """
    d = get_divergence(div)
    return variational_bound_samples(d, d.g_f(v_expert), d.g_f(v_learner))


def imitation_reward(div: str | Divergence, v: torch.Tensor, *, offset: float = 0.0) -> torch.Tensor:
    """The generator's reward from the discriminator: ``f*(g_f(V)) - offset`` (Algorithm 1's negated cost)."""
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


def mixed_reward(div: str | Divergence, v: torch.Tensor, true_reward: torch.Tensor | float,
                 alpha: float, *, offset: float = 0.0) -> torch.Tensor:
    """``(1 - alpha) (f*(g_f(V)) - offset) + alpha r``: the mixed generator reward (see the module note)."""
    if not 0.0 <= float(alpha) <= 1.0:
        raise FdivError(f"alpha: must lie in [0, 1], got {alpha!r}")
    return (1.0 - alpha) * imitation_reward(div, v, offset=offset) + alpha * true_reward


class RewardWrapper(gym.Wrapper):
    """Replaces the environment's reward by the mixed reward; the true one goes to ``info["true_reward"]``.

    Wrap it around a :class:`~stable_baselines3.common.monitor.Monitor` so that
    the logged episode returns are the true ones.
    """

    def __init__(self, env: gym.Env, disc: Discriminator, div: str, alpha: float, *, shift: bool = False) -> None:
        super().__init__(env)
        self.disc, self.div, self.alpha = disc, get_divergence(div), float(alpha)
        self.offset = reward_offset(self.div, disc.clip) if shift else 0.0
        self._obs: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        with torch.no_grad():
            o = torch.as_tensor(self._obs, dtype=torch.float32)[None]
            a = torch.as_tensor(np.asarray(action, dtype=np.float32))[None]
            v = self.disc(o, a)
            mixed = float(mixed_reward(self.div, v, float(reward), self.alpha, offset=self.offset)[0])
        info["true_reward"] = float(reward)
        self._obs = obs
        return obs, mixed, terminated, truncated, info


class _VIMCallback(BaseCallback):
    """Updates the discriminator after each rollout, logs the curve, checkpoints."""

    def __init__(self, disc: Discriminator, opt: torch.optim.Optimizer, div: Divergence, demos: dict[str, np.ndarray],
                 out: Path, disc_steps: int, batch: int, seed: int, total: int) -> None:
        super().__init__()
        self.disc, self.opt, self.div, self.out = disc, opt, div, out
        self.exp_obs = torch.as_tensor(demos["observations"], dtype=torch.float32)
        self.exp_act = torch.as_tensor(demos["actions"], dtype=torch.float32)
        self.disc_steps, self.batch, self.total = disc_steps, batch, total
        self.rng = np.random.default_rng(seed)
        self.returns: list[float] = []
        self.last = (math.nan, math.nan)
        self.bar: Any = None

    def _on_training_start(self) -> None:
        from rich.console import Console
        from rich.progress import Progress

        self.bar = Progress(console=Console(stderr=True), transient=True)
        self.task = self.bar.add_task(f"{self.div.key}-VIM", total=self.total)
        self.bar.start()

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            if "episode" in info:
                self.returns.append(float(info["episode"]["r"]))
        if self.bar is not None:
            self.bar.update(self.task, completed=self.num_timesteps)
        return True

    def _on_rollout_end(self) -> None:
        buf = self.model.rollout_buffer
        obs = torch.as_tensor(buf.observations.reshape(-1, buf.observations.shape[-1]), dtype=torch.float32)
        act = torch.as_tensor(buf.actions.reshape(-1, buf.actions.shape[-1]), dtype=torch.float32)
        objective = torch.tensor(math.nan)
        for _ in range(self.disc_steps):
            i = torch.as_tensor(self.rng.integers(len(self.exp_obs), size=self.batch))
            j = torch.as_tensor(self.rng.integers(len(obs), size=self.batch))
            objective = variational_objective(self.div, self.disc(self.exp_obs[i], self.exp_act[i]),
                                              self.disc(obs[j], act[j]))
            self.opt.zero_grad()
            (-objective).backward()
            self.opt.step()
        with torch.no_grad():  # the bound on the whole rollout against as many expert pairs
            i = torch.as_tensor(self.rng.integers(len(self.exp_obs), size=len(obs)))
            estimate = float(variational_objective(self.div, self.disc(self.exp_obs[i], self.exp_act[i]),
                                                   self.disc(obs, act)))
        mean_return = float(np.mean(self.returns[-10:])) if self.returns else math.nan
        self.last = (float(objective.detach()), estimate)
        with open(self.out / PROGRESS, "a", newline="") as fh:
            csv.writer(fh).writerow([self.num_timesteps, mean_return, float(objective.detach()), estimate])
        self.model.save(self.out / "checkpoint.zip")
        torch.save({"disc": self.disc.state_dict(), "opt": self.opt.state_dict()}, self.out / "discriminator.pt")

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.stop()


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
                 n_steps: int = 2048, threads: int = 1) -> dict[str, Any]:
    """Train a PPO expert, save it and a demonstration file; report expert and random returns.

    Writes ``expert.zip`` and ``demos.npz`` (``observations``, ``actions``,
    ``episode_returns``) under ``out``.
    """
    _check_run(timesteps, seed)
    out = Path(out)
    env = _make_env(env_id, seed)
    out.mkdir(parents=True, exist_ok=True)  # only once the inputs are known good: nothing left behind on error
    torch.manual_seed(seed)
    torch.set_num_threads(int(threads))
    model = PPO("MlpPolicy", env, n_steps=min(int(n_steps), int(timesteps)), seed=seed, device="cpu", verbose=0)
    model.learn(int(timesteps))
    model.save(out / "expert.zip")
    obs, act, rets = _episodes(env, lambda o: model.predict(o, deterministic=True)[0], episodes, seed + 1000)
    np.savez(out / "demos.npz", observations=obs, actions=act, episode_returns=rets)
    _, _, random_rets = _episodes(env, lambda o: env.action_space.sample(), 10, seed + 2000)
    summary = {"env": env_id, "timesteps": int(timesteps), "seed": seed, "expert_return": float(rets.mean()),
               "expert_return_std": float(rets.std()), "random_return": float(random_rets.mean()),
               "demo_pairs": int(len(obs))}
    (out / "expert.json").write_text(json.dumps(summary, indent=2))
    return summary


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
    return demos


def train_vim(env_id: str, *, divergence: str, demos: str | Path, timesteps: int, out: str | Path,
              alpha: float = 0.2, seed: int = 0, device: str = "cpu", n_steps: int = 2048,
              disc_steps: int = 10, batch: int = 256, lr: float = 3e-4, threads: int = 1,
              shift: bool = True) -> dict[str, Any]:
    """f-VIM with PPO as the generator; resumes from ``out`` if a checkpoint is there.

    Logs ``progress.csv`` (environment steps, mean true episodic return of the
    last ten episodes, discriminator objective, divergence estimate) under ``out``.
    """
    d = get_divergence(divergence)
    _check_run(timesteps, seed)
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not 0.0 <= float(alpha) <= 1.0:
        raise FdivError(f"alpha: must be a number in [0, 1], got {alpha!r}")
    if device not in ("cpu", "cuda"):
        raise FdivError(f"device: must be cpu or cuda, got {device!r}")
    demo = _load_demos(demos)
    out = Path(out)
    base = Monitor(_make_env(env_id, seed))
    obs_dim, act_dim = base.observation_space.shape[0], base.action_space.shape[0]
    if demo["observations"].shape[1] != obs_dim or demo["actions"].shape[1] != act_dim:
        raise FdivError(f"demos: shapes {demo['observations'].shape[1]}, {demo['actions'].shape[1]} do not match "
                        f"{env_id}'s observation and action sizes {obs_dim}, {act_dim}")
    out.mkdir(parents=True, exist_ok=True)  # only once the inputs are known good
    torch.manual_seed(seed)
    torch.set_num_threads(int(threads))
    disc = Discriminator(obs_dim, act_dim)
    opt = torch.optim.Adam(disc.parameters(), lr=lr)
    env = RewardWrapper(base, disc, d.key, alpha, shift=shift)
    ckpt, done = out / "checkpoint.zip", 0
    if ckpt.exists() and (out / "discriminator.pt").exists():
        model = PPO.load(ckpt, env=env, device=device)
        state = torch.load(out / "discriminator.pt")
        disc.load_state_dict(state["disc"])
        opt.load_state_dict(state["opt"])
        done = int(model.num_timesteps)
    else:
        model = PPO("MlpPolicy", env, n_steps=min(int(n_steps), int(timesteps)), seed=seed, device=device, verbose=0)
        with open(out / PROGRESS, "w", newline="") as fh:
            csv.writer(fh).writerow(COLUMNS)
        (out / "config.json").write_text(json.dumps({"env": env_id, "divergence": d.key, "alpha": alpha,
                                                     "seed": seed, "timesteps": int(timesteps), "shift": shift,
                                                     "clip": disc.clip}, indent=2))
    remaining = int(timesteps) - done
    cb = _VIMCallback(disc, opt, d, demo, out, int(disc_steps), int(batch), seed, int(timesteps))
    if remaining > 0:
        model.learn(remaining, callback=cb, reset_num_timesteps=False)
    curve = load_curves(out)
    return {"env": env_id, "divergence": d.key, "steps": int(model.num_timesteps),
            "final_mean_true_return": _finite_or_none(curve["mean_true_return"][-1]) if len(curve["steps"]) else None,
            "resumed_from": done}
