"""The expert: a stable-baselines3 PPO or SAC policy trained on the true reward until it is good enough, and
the demonstrations it gives (:func:`train_expert`)."""

from __future__ import annotations

from tabular_fdiv import inputs
import math
import os
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from tabular_fdiv.errors import FdivError
from tabular_fdiv.mujoco.deps import PPO, SAC, gym, torch
from tabular_fdiv.mujoco.reward import make_env
from tabular_fdiv.mujoco.rundir import (RolloutCallback, append_rows, check_count, check_run, load_ppo, start_log,
                                        truncate_evals, truncate_progress, write_json)
from tabular_fdiv.mujoco.runlogs import (EXPERT_ALGOS, EXPERT_CHECKPOINT, EXPERT_COLUMNS, EXPERT_CONFIG, EXPERT_EVAL,
                                         EXPERT_EVAL_COLUMNS, EXPERT_PROGRESS, EXPERT_REFERENCES, EXPERT_STOP_FRACTION,
                                         REFERENCE_SOURCE, check_task, expert_stop, run_dir_state)

__all__ = ["train_expert", "run_episodes", "ExpertCallback"]


def run_episodes(env: gym.Env, act: Any, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` episodes of ``act(obs)`` from resets seeded ``seed``, ``seed + 1``, ...: the observations and actions
    (float32, every step) and each episode's return."""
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


class ExpertCallback(RolloutCallback):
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
        row = [steps, self.mean_return(), self.elapsed()]
        append_rows(self.log, [row])
        if self.on_chunk is not None:
            self.on_chunk(dict(zip(EXPERT_COLUMNS, row), timesteps=self.total))


def _check_expert(timesteps: Any, seed: Any, algo: Any, stop_fraction: Any, eval_every: Any, episodes: Any,
                  eval_episodes: Any, n_steps: Any, threads: Any, checkpoint_every_s: Any) -> tuple[float, int]:
    """:func:`train_expert`'s arguments checked in one line each; the stop fraction and evaluation period."""
    check_run(timesteps, seed)
    if algo not in EXPERT_ALGOS:
        raise FdivError(f"algo: must be one of {', '.join(EXPERT_ALGOS)} (got {algo!r})")
    fraction = EXPERT_STOP_FRACTION if stop_fraction is None else stop_fraction
    if isinstance(fraction, bool) or not isinstance(fraction, (int, float)) or not 0.0 < float(fraction) <= 1.0:
        raise FdivError(f"stop_fraction: must be a number in (0, 1] (got {stop_fraction!r})")
    every = int(timesteps) if eval_every is None else eval_every
    for name, v in (("episodes", episodes), ("n_steps", n_steps), ("threads", threads), ("eval_every", every),
                    ("eval_episodes", eval_episodes)):
        check_count(name, v, 1, "(got {v!r})")
    if isinstance(checkpoint_every_s, bool) or not isinstance(checkpoint_every_s, (int, float)) \
            or not checkpoint_every_s >= 0:
        raise FdivError(f"checkpoint_every_s: must be a number >= 0, got {checkpoint_every_s!r}")
    return float(fraction), every


def _expert_model(algo: str, env: gym.Env, out: Path, resuming: bool, seed: int,
                  n_steps: int) -> tuple[Any, int, float, list[float]]:
    """The model, from the checkpoint with the logs cut back to its step, or new with fresh logs; the step
    it starts from, the logged elapsed time there and the evaluations so far."""
    log, evlog = out / EXPERT_PROGRESS, out / EXPERT_EVAL
    if resuming:
        model = load_ppo(out / EXPERT_CHECKPOINT, env, "cpu", SAC if algo == "sac" else PPO)
        done = int(model.num_timesteps)
        return model, done, truncate_progress(log, done, EXPERT_COLUMNS, EXPERT_COLUMNS), truncate_evals(evlog, done)
    if algo == "sac":
        model = SAC("MlpPolicy", env, seed=seed, device="cpu", verbose=0)
    else:
        model = PPO("MlpPolicy", env, n_steps=n_steps, seed=seed, device="cpu", verbose=0)
    start_log(log, EXPERT_COLUMNS)
    start_log(evlog, EXPERT_EVAL_COLUMNS)
    return model, 0, 0.0, []


def _share(x: float, random_return: float, reference: float | None) -> float | None:
    """``x`` as a share of the way from the random return to the reference; ``None`` without one."""
    return (x - random_return) / (reference - random_return) if reference not in (None, random_return) else None


def _evaluate_until_stop(model: Any, env: gym.Env, cb: ExpertCallback, evals: list[float], evlog: Path, *,
                         timesteps: int, every: int, eval_episodes: int, seed: int, random_return: float,
                         reference: float | None, fraction: float, elapsed0: float) -> tuple[str, float]:
    """Train in chunks of ``every`` steps, each followed by an evaluation logged to ``evlog`` (appended to
    ``evals``), until :func:`expert_stop` says stop or the budget is spent; why it stopped, and the training
    seconds (the evaluations are off the clock, the log's too)."""
    learn_s = 0.0
    stopped = expert_stop(evals, random_return, reference, fraction=fraction)  # a resumed expert's
    while stopped is None and int(model.num_timesteps) < timesteps:
        chunk = min(every, timesteps - int(model.num_timesteps))
        t0 = time.perf_counter()
        model.learn(chunk, callback=cb, reset_num_timesteps=False)
        learn_s += time.perf_counter() - t0
        t1 = time.perf_counter()
        _, _, rets = run_episodes(env, lambda o: model.predict(o, deterministic=True)[0], eval_episodes,
                              seed + 3000 + len(evals))
        evals.append(float(rets.mean()))
        score = _share(evals[-1], random_return, reference)
        append_rows(evlog, [[int(model.num_timesteps), evals[-1], float(rets.std()),
                             math.nan if score is None else score, elapsed0 + learn_s]])
        stopped = expert_stop(evals, random_return, reference, fraction=fraction)
        cb.t0 += time.perf_counter() - t1  # the log's clock counts training only
    return stopped or "budget", learn_s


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
    fraction, every = _check_expert(timesteps, seed, algo, stop_fraction, eval_every, episodes, eval_episodes,
                                    n_steps, threads, checkpoint_every_s)
    out = Path(out)
    config: dict[str, Any] = {"env": env_id, "seed": int(seed), "algo": algo,
                              "n_steps": min(int(n_steps), int(timesteps))}
    state, _ = run_dir_state(out, config, timesteps=int(timesteps), force=force, expert=True)  # before any work
    if state == "done":
        return inputs.json_text((out / "expert.json").read_text(), f"out: {out / 'expert.json'}")
    env = make_env(env_id, seed)
    ckpt = out / EXPERT_CHECKPOINT
    resuming = state == "resume"
    if resuming:
        old = inputs.json_text((out / EXPERT_CONFIG).read_text(), f"out: {out / EXPERT_CONFIG}")
        config["n_steps"] = int(old.get("n_steps", config["n_steps"]))  # the checkpoint's (PPO.load restores it)
    out.mkdir(parents=True, exist_ok=True)  # only once the inputs are known good: nothing left behind on error
    torch.manual_seed(seed)
    torch.set_num_threads(int(threads))
    _, _, random_rets = run_episodes(env, lambda o: env.action_space.sample(), 10, seed + 2000)
    random_return = float(random_rets.mean())
    reference = EXPERT_REFERENCES.get(env_id.rpartition("-")[0])
    model, done, elapsed0, evals = _expert_model(algo, env, out, resuming, seed, int(config["n_steps"]))
    write_json(out / EXPERT_CONFIG, {**config, "timesteps": int(timesteps), "eval_every": int(every),
                                     "stop_fraction": fraction})
    cb = ExpertCallback(out / EXPERT_PROGRESS, ckpt, int(timesteps), elapsed0, float(checkpoint_every_s), on_chunk,
                        1000 if algo == "sac" else 1)
    stopped, learn_s = _evaluate_until_stop(model, env, cb, evals, out / EXPERT_EVAL, timesteps=int(timesteps),
                                            every=int(every), eval_episodes=int(eval_episodes), seed=seed,
                                            random_return=random_return, reference=reference, fraction=fraction,
                                            elapsed0=elapsed0)
    model.save(out / "expert.zip")
    obs, act, rets = run_episodes(env, lambda o: model.predict(o, deterministic=True)[0], int(episodes), seed + 1000)
    np.savez_compressed(out / "demos.npz", observations=obs, actions=act, episode_returns=rets)
    expert_return = float(rets.mean())
    summary = {"env": env_id, "algo": algo, "timesteps": int(model.num_timesteps), "budget": int(timesteps),
               "seed": seed, "expert_return": expert_return, "expert_return_std": float(rets.std()),
               "random_return": random_return, "reference_return": reference,
               "reference_source": REFERENCE_SOURCE if reference is not None else "no reference",
               "reference_fraction": _share(expert_return, random_return, reference),
               "stop_fraction": fraction, "stopped": stopped, "evaluations": len(evals),
               "demo_pairs": int(len(obs)), "learn_s": learn_s, "elapsed_s": elapsed0 + learn_s,
               "resumed_from": done}
    write_json(out / "expert.json", summary)
    ckpt.unlink(missing_ok=True)  # expert.zip is the finished model
    return summary
