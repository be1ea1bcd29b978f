"""Benchmark: environment steps per second of f-VIM training against plain PPO, same task, same run.

Needs the extra 'mujoco'.  The discriminator update and the reward wrapper should
cost less than 25% on top of PPO.  Run: ``python benchmarks/vim_overhead.py [--env Hopper-v5]
[--steps 20480] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import gymnasium as gym
from stable_baselines3 import PPO
import torch

from tabular_fdiv.deep import train_expert, train_vim


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="Hopper-v5")
    ap.add_argument("--steps", type=int, default=20480)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        train_expert(args.env, timesteps=2048, out=f"{tmp}/expert", episodes=2)
        env = gym.make(args.env)
        model = PPO("MlpPolicy", env, n_steps=2048, seed=0, device="cpu", verbose=0)
        t0 = time.perf_counter()
        model.learn(args.steps)
        t_ppo = time.perf_counter() - t0
        t0 = time.perf_counter()
        train_vim(args.env, divergence="rkl", demos=f"{tmp}/expert/demos.npz", timesteps=args.steps, out=f"{tmp}/run")
        t_vim = time.perf_counter() - t0
    out = {"env": args.env, "steps": args.steps, "ppo_steps_per_s": args.steps / t_ppo,
           "vim_steps_per_s": args.steps / t_vim, "overhead": t_vim / t_ppo - 1.0}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{args.env}, {args.steps} steps: PPO {out['ppo_steps_per_s']:.0f} steps/s, RKL-VIM "
              f"{out['vim_steps_per_s']:.0f} steps/s: overhead {out['overhead']:+.0%} (goal < +25%)")


if __name__ == "__main__":
    main()
