"""Where a trained run's true return comes from: episodes of its checkpoint, split into MuJoCo's reward terms.

Needs the extra 'mujoco' and a run directory that still holds ``checkpoint.zip`` (the sweep leaves it;
the committed logs do not).  For each run: the episode lengths and, averaged over the episodes, each
``reward_*`` term the environment reports in ``info`` (Ant-v5: forward, ctrl, contact, survive), with
the policy sampled as in training (``--deterministic`` for its mean action).

Run: ``python examples/mujoco_probe.py RUN_DIR [RUN_DIR ...] [--episodes 3] [--seed 100] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from tabular_fdiv.errors import FdivError
from tabular_fdiv.mujoco.runlogs import load_config
from tabular_fdiv.mujoco.training import PPO, gym, torch  # first: it keeps the legacy gym notice off stderr


def probe(run: Path, episodes: int, seed: int, deterministic: bool) -> dict:
    """``{"run", "env", "lengths", "terms", "return"}``: ``terms[name]`` is the mean over episodes of the
    episode's sum of ``info[name]``; ``return`` the mean episodic return."""
    env_id = load_config(run)["env"]
    env = gym.make(env_id)
    try:
        model = PPO.load(run / "checkpoint.zip", device="cpu")
    except Exception as e:  # stable-baselines3 raises several types for a file that is not its zip
        raise FdivError(f"runs: cannot load {run / 'checkpoint.zip'}: {type(e).__name__}") from None
    lengths, returns, terms = [], [], {}
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        done, n, ret = False, 0, 0.0
        while not done:
            act, _ = model.predict(obs, deterministic=deterministic)
            obs, r, term, trunc, info = env.step(act)
            n, ret, done = n + 1, ret + float(r), term or trunc
            for name, v in info.items():
                if name.startswith("reward_"):
                    terms[name] = terms.get(name, 0.0) + float(v) / episodes
        lengths.append(n)
        returns.append(ret)
    env.close()
    return {"run": str(run), "env": env_id, "lengths": lengths, "terms": terms,
            "return": float(np.mean(returns))}


def _fail(message: str) -> None:
    """One line on stderr, exit status 2 (the project's rule for bad input)."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--deterministic", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    missing = [str(r) for r in args.runs if not (r / "checkpoint.zip").is_file()]
    if missing:
        _fail(f"runs: no checkpoint.zip in {', '.join(missing)}")
    if args.episodes < 1:
        _fail(f"episodes: must be >= 1, got {args.episodes}")
    try:
        rows = [probe(r, args.episodes, args.seed, args.deterministic) for r in args.runs]
    except FdivError as e:  # e.g. a run directory without its config.json
        _fail(str(e))
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    for row in rows:
        terms = ", ".join(f"{k[len('reward_'):]} {v:+.1f}" for k, v in sorted(row["terms"].items()))
        print(f"{row['run']}: lengths {row['lengths']}, return {row['return']:+.1f} = {terms}")


if __name__ == "__main__":
    main()
