"""Benchmark: environment steps per second of RKL-VIM training against plain PPO, same task, same run.

Needs the extra 'mujoco'.  Both train PPO with the same seed, the same number
of environments (``--n-envs``, one ``DummyVecEnv`` of Monitor-wrapped copies)
and the same rollout length; RKL-VIM adds the batched reward wrapper
(``VIMRewardVecEnv``), the discriminator update after each rollout, the
progress log and the final checkpoint.  Goal: RKL-VIM within 10% of PPO.
``--repeats`` alternates the two (PPO, VIM, PPO, VIM, ...) and reports each
one's median, so that a busy machine slows both alike.  Only the training is
timed (``learn``), not building the models.
Run: ``python benchmarks/vim_overhead.py [--env Hopper-v5] [--steps 20480] [--n-envs 1] [--repeats 2]
[--reward-timing rollout|step] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time

from stable_baselines3 import PPO
import torch

from tabular_fdiv.mujoco.training import DEFAULT_REWARD_TIMING, REWARD_TIMINGS, make_vec_env, train_expert, train_vim

GOAL = 0.10


def ppo_seconds(env: str, steps: int, n_envs: int, seed: int) -> tuple[float, float]:
    """Wall and CPU seconds of plain PPO's ``learn``."""
    torch.manual_seed(seed)
    model = PPO("MlpPolicy", make_vec_env(env, n_envs), n_steps=min(2048, steps // n_envs), seed=seed,
                device="cpu", verbose=0)
    t0, c0 = time.perf_counter(), time.process_time()
    model.learn(steps)
    return time.perf_counter() - t0, time.process_time() - c0


def vim_seconds(env: str, steps: int, n_envs: int, seed: int, demos: str, out: str,
                timing: str) -> tuple[float, float]:
    """Wall and CPU seconds of RKL-VIM's training (``learn`` and the final checkpoint)."""
    r = train_vim(env, divergence="rkl", demos=demos, timesteps=steps, out=out, seed=seed, n_envs=n_envs,
                  reward_timing=timing)
    return r["learn_s"], r["learn_cpu_s"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="Hopper-v5")
    ap.add_argument("--steps", type=int, default=20480)
    ap.add_argument("--n-envs", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reward-timing", choices=REWARD_TIMINGS, default=DEFAULT_REWARD_TIMING,
                    help="rollout: one call per rollout (default); step: one call per step over the environments")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    ppo_t, vim_t = [], []
    with tempfile.TemporaryDirectory() as tmp:
        train_expert(args.env, timesteps=2048, out=f"{tmp}/expert", episodes=2)
        for k in range(args.repeats):
            ppo_t.append(ppo_seconds(args.env, args.steps, args.n_envs, args.seed))
            vim_t.append(vim_seconds(args.env, args.steps, args.n_envs, args.seed, f"{tmp}/expert/demos.npz",
                                     f"{tmp}/run{k}", args.reward_timing))
    out = {"env": args.env, "steps": args.steps, "n_envs": args.n_envs, "repeats": args.repeats,
           "reward_timing": args.reward_timing, "goal": GOAL}
    for i, clock in enumerate(("wall", "cpu")):
        ppo, vim = statistics.median(t[i] for t in ppo_t), statistics.median(t[i] for t in vim_t)
        out[clock] = {"ppo_steps_per_s": args.steps / ppo, "vim_steps_per_s": args.steps / vim,
                      "overhead": vim / ppo - 1.0, "ppo_s": [t[i] for t in ppo_t], "vim_s": [t[i] for t in vim_t]}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for clock, what in (("wall", "wall-clock"), ("cpu", "CPU time (steady on a shared machine)")):
            o = out[clock]
            print(f"{args.env}, {args.steps} steps, {args.n_envs} env(s), rewards per {args.reward_timing}, "
                  f"median of {args.repeats}, {what}: "
                  f"PPO {o['ppo_steps_per_s']:.0f} steps/s, RKL-VIM {o['vim_steps_per_s']:.0f} steps/s: "
                  f"overhead {o['overhead']:+.1%} (goal < +{GOAL:.0%})")


if __name__ == "__main__":
    main()
