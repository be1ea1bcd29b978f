"""The discriminator ``V_w(s, a)``, the f-VIM formulas on it and the VecEnv wrapper that mixes its reward in.

The formulas come from the divergence registry (``g_f`` and ``f_star`` work on torch tensors as on numpy
arrays); the sign, shift and scale choices are explained in :mod:`tabular_fdiv.mujoco.training`.
"""

from __future__ import annotations

from typing import Any, Callable, cast

import numpy as np

from tabular_fdiv.divergences import Divergence, get_divergence, variational_bound_samples
from tabular_fdiv.errors import FdivError
from tabular_fdiv.mujoco.deps import DummyVecEnv, Monitor, RunningMeanStd, VecEnv, VecEnvWrapper, gym, torch
from tabular_fdiv.mujoco.runlogs import DEFAULT_REWARD_TIMING, IMITATION_SCALES, REWARD_TIMINGS

__all__ = ["SCALE_EPS", "Discriminator", "variational_objective", "imitation_reward", "reward_offset", "mixed_reward",
           "check_scale", "VIMRewardVecEnv", "make_vec_env", "make_env"]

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
    return variational_bound_samples(d, d.g_f(cast(Any, v_expert)), d.g_f(cast(Any, v_learner)))  # tensors too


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


def check_scale(imitation_scale: Any) -> str:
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
        self.imitation_scale = check_scale(imitation_scale)
        self.offset = reward_offset(self.div, disc.clip) if shift else 0.0
        self.rms = RunningMeanStd(shape=())
        self.scale = 1.0
        self._coef = 1.0 - self.alpha  # (1 - alpha) / scale
        self._v = disc.snapshot()
        self._obs_dim = int(np.prod(cast(tuple[int, ...], venv.observation_space.shape)))
        act_dim = int(np.prod(cast(tuple[int, ...], venv.action_space.shape)))
        self._x = np.zeros((self.num_envs, self._obs_dim + act_dim), np.float32)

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
        obs = cast(np.ndarray, self.venv.reset())  # Box observations
        self._x[:, :self._obs_dim] = obs.reshape(self.num_envs, -1)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        if self.timing == "step":
            self._x[:, self._obs_dim:] = actions.reshape(self.num_envs, -1)
        self.venv.step_async(actions)

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        obs = cast(np.ndarray, obs)  # Box observations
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
    make_env(env_id, 0).close()  # an unknown id fails here, in one line
    return DummyVecEnv([lambda: Monitor(gym.make(env_id)) for _ in range(int(n_envs))])


def make_env(env_id: str, seed: int) -> gym.Env:
    """``gym.make(env_id)``, reset and its action space seeded with ``seed``; an unknown id in one line."""
    try:
        env = gym.make(env_id)
    except Exception as e:  # gymnasium raises several types for unknown ids
        raise FdivError(f"env: cannot make {env_id!r}: {e}") from None
    env.reset(seed=seed)
    env.action_space.seed(seed)
    return env

