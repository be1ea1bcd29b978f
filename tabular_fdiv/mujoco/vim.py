"""f-VIM with PPO as the generator (:func:`train_vim`): the callback that updates the discriminator after each
rollout and logs it, the run's checkpoint, and the run from start or resume to its summary."""

from __future__ import annotations

from tabular_fdiv import inputs
import math
import os
import time
from pathlib import Path
from typing import Any, Callable, cast

import numpy as np

from tabular_fdiv.divergences import get_divergence
from tabular_fdiv.errors import FdivError
from tabular_fdiv.mujoco.deps import PPO, gym, torch
from tabular_fdiv.mujoco.reward import (Discriminator, VIMRewardVecEnv, check_scale, imitation_reward, make_vec_env,
                                        variational_objective)
from tabular_fdiv.mujoco.rundir import (RolloutCallback, append_rows, check_count, check_device, check_run,
                                        finite_or_none, load_demos, load_ppo, start_log, truncate_progress,
                                        truncate_weights, write_json)
from tabular_fdiv.mujoco.runlogs import (COLUMNS, DEFAULT_IMITATION_SCALE, DEFAULT_REWARD_TIMING, EXTRA_COLUMNS,
                                         PROGRESS, REWARD_TIMINGS, WEIGHT_COLUMNS, WEIGHTS, check_task, load_curves,
                                         run_dir_state)

__all__ = ["train_vim", "VIMCallback", "save_checkpoint"]


class VIMCallback(RolloutCallback):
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
            g = cast(torch.Tensor, self.div.g_f(cast(Any, v.double())))  # the registry's formulas take tensors too
            for x in (g, cast(torch.Tensor, self.div.f_star(cast(Any, g)))):
                row.append(float(x.mean()))
                row.extend(float(q) for q in torch.quantile(x, qs))
        return row

    def _update(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """``disc_steps`` ascent steps of the bound on batches of expert and rollout pairs, each logged to
        ``weights.csv``; the last batch's objective."""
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
        append_rows(self.out / WEIGHTS, rows)
        self.updates += 1
        return objective

    def _on_rollout_end(self) -> None:
        buf = cast(PPO, self.model).rollout_buffer  # (n_steps, n_envs, .): the observations the actions were taken in
        space = cast(gym.spaces.Box, self.model.action_space)
        obs = torch.as_tensor(buf.observations.reshape(-1, buf.observations.shape[-1]), dtype=torch.float32)
        act = torch.as_tensor(np.clip(buf.actions.reshape(-1, buf.actions.shape[-1]), space.low, space.high),
                              dtype=torch.float32)  # clipped as PPO clips them before stepping
        objective = self._update(obs, act)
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
        self.last = (float(objective.detach()), estimate)
        row = [self.num_timesteps, self.mean_return(), float(objective.detach()), estimate, self.wrapper.scale,
               self.elapsed()]
        append_rows(self.out / PROGRESS, [row])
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


def _check_vim(timesteps: Any, seed: Any, alpha: Any, device: Any, imitation_scale: Any, reward_timing: Any,
               counts: dict[str, Any]) -> str:
    """:func:`train_vim`'s arguments checked in one line each; the imitation scale."""
    check_run(timesteps, seed)
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not 0.0 <= float(alpha) <= 1.0:
        raise FdivError(f"alpha: must be a number in [0, 1], got {alpha!r}")
    check_device(device)
    imitation_scale = check_scale(imitation_scale)
    if reward_timing not in REWARD_TIMINGS:
        raise FdivError(f"reward_timing: must be one of {', '.join(REWARD_TIMINGS)}, got {reward_timing!r}")
    for name, v in counts.items():
        check_count(name, v, 1)
    return str(imitation_scale)


def _resume(out: Path, model: Any, wrapper: VIMRewardVecEnv, opt: torch.optim.Optimizer,
            rng: np.random.Generator) -> tuple[int, float, int]:
    """The discriminator, optimiser, running scale and sampler from ``discriminator.pt`` beside PPO's
    checkpoint (``model``, loaded), the logs cut back to its step; the step, the logged elapsed time and the
    next update's index."""
    dpt = out / "discriminator.pt"
    try:
        state = torch.load(dpt)
        if not isinstance(state, dict) or not {"disc", "opt"} <= set(state):
            raise ValueError("not a discriminator checkpoint")
    except Exception as e:  # torch raises several types for a file that is not its checkpoint
        raise FdivError(f"checkpoint: cannot load {dpt}: {type(e).__name__}; --force starts the run over") from None
    if int(state.get("steps", model.num_timesteps)) != int(model.num_timesteps):
        raise FdivError(f"out: {str(out)!r}: the checkpoints disagree on the step "
                        f"({state.get('steps')} and {model.num_timesteps}); delete the run to redo it")
    wrapper.disc.load_state_dict(state["disc"])
    opt.load_state_dict(state["opt"])
    wrapper.sync()
    if "rms" in state:
        mean, var, count = (np.float64(x) for x in state["rms"])
        wrapper.rms.mean, wrapper.rms.var, wrapper.rms.count = cast(Any, mean), cast(Any, var), float(count)
        wrapper.set_scale(float(state["scale"]))
    if "rng" in state:
        rng.bit_generator.state = state["rng"]
    done = int(model.num_timesteps)
    return done, truncate_progress(out / PROGRESS, done), truncate_weights(out / WEIGHTS, done)


def _start(out: Path, wrapper: VIMRewardVecEnv, demo: dict[str, np.ndarray], rng: np.random.Generator,
           rollout: int) -> None:
    """A new run's logs; with the running scale and per-step rewards, the first rollout's scale (the untrained
    discriminator on up to ``rollout`` expert pairs)."""
    start_log(out / PROGRESS, COLUMNS + EXTRA_COLUMNS)
    start_log(out / WEIGHTS, WEIGHT_COLUMNS)
    if wrapper.imitation_scale == "running" and wrapper.timing == "step":
        k = rng.integers(len(demo["observations"]), size=min(len(demo["observations"]), rollout))
        wrapper.update_scale(wrapper.imitation(np.concatenate([demo["observations"][k], demo["actions"][k]], 1)))


def _summary(env_id: str, key: str, steps: int, final: float | None, resumed_from: int, imitation_scale: str,
             alpha: float, learn_s: float, learn_cpu_s: float, elapsed_s: float | None) -> dict[str, Any]:
    """What :func:`train_vim` returns."""
    return {"env": env_id, "divergence": key, "steps": steps, "final_mean_true_return": final,
            "resumed_from": resumed_from, "imitation_scale": imitation_scale, "alpha": float(alpha),
            "learn_s": learn_s, "learn_cpu_s": learn_cpu_s, "elapsed_s": elapsed_s}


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
    imitation_scale = _check_vim(timesteps, seed, alpha, device, imitation_scale, reward_timing,
                                 {"n_steps": n_steps, "disc_steps": disc_steps, "batch": batch, "threads": threads})
    demo = load_demos(demos)
    out = Path(out)
    n_steps = min(int(n_steps), max(1, int(timesteps) // int(n_envs)))
    config: dict[str, Any] = {"env": env_id, "divergence": d.key, "alpha": float(alpha), "seed": int(seed),
              "timesteps": int(timesteps), "shift": bool(shift), "imitation_scale": imitation_scale,
              "n_envs": int(n_envs), "reward_timing": reward_timing, "n_steps": n_steps,
              "disc_steps": int(disc_steps), "batch": int(batch), "lr": float(lr)}
    state, logged = run_dir_state(out, config, timesteps=int(timesteps), force=force)  # before any work
    if state == "done":  # a finished run of these settings (no checkpoint kept): nothing to train
        curve = load_curves(out)
        return _summary(env_id, d.key, logged, finite_or_none(curve["mean_true_return"][-1]), logged,
                        imitation_scale, alpha, 0.0, 0.0,
                        float(curve["elapsed_s"][-1]) if "elapsed_s" in curve else None)
    venv = make_vec_env(env_id, n_envs)
    obs_dim, act_dim = (cast(tuple[int, ...], s.shape)[0] for s in (venv.observation_space, venv.action_space))
    if demo["observations"].shape[1] != obs_dim or demo["actions"].shape[1] != act_dim:
        raise FdivError(f"demos: shapes {demo['observations'].shape[1]}, {demo['actions'].shape[1]} do not match "
                        f"{env_id}'s observation and action sizes {obs_dim}, {act_dim}")
    resuming = state == "resume"
    if resuming:
        old = inputs.json_text((out / "config.json").read_text(), f"out: {out / 'config.json'}")
        config["n_steps"] = int(old.get("n_steps", n_steps))  # the checkpoint's (PPO.load restores it)
    out.mkdir(parents=True, exist_ok=True)  # only once the inputs are known good
    torch.manual_seed(seed)
    torch.set_num_threads(int(threads))
    disc = Discriminator(obs_dim, act_dim)
    opt = torch.optim.Adam(disc.parameters(), lr=lr)
    rng = np.random.default_rng(seed)
    wrapper = VIMRewardVecEnv(venv, disc, d.key, float(alpha), shift=shift, imitation_scale=imitation_scale,
                              timing=reward_timing)
    if resuming:
        model = load_ppo(out / "checkpoint.zip", wrapper, device)
        done, elapsed0, updates = _resume(out, model, wrapper, opt, rng)
    else:
        model = PPO("MlpPolicy", wrapper, n_steps=n_steps, seed=seed, device=device, verbose=0)
        done, elapsed0, updates = 0, 0.0, 0
        _start(out, wrapper, demo, rng, n_steps * int(n_envs))
    write_json(out / "config.json", {**config, "clip": disc.clip})
    cb = VIMCallback(wrapper, opt, demo, out, int(disc_steps), int(batch), rng, int(timesteps), elapsed0,
                     float(checkpoint_every_s), on_chunk)
    cb.updates = updates
    t0, c0 = time.perf_counter(), time.process_time()
    if int(timesteps) - done > 0:
        model.learn(int(timesteps) - done, callback=cb, reset_num_timesteps=False)
        save_checkpoint(model, wrapper, opt, rng, out)
    learn_s, learn_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    venv.close()
    curve = load_curves(out)
    final = finite_or_none(curve["mean_true_return"][-1]) if len(curve["steps"]) else None
    return _summary(env_id, d.key, int(model.num_timesteps), final, done, imitation_scale, alpha, learn_s,
                    learn_cpu_s, elapsed0 + learn_s)
