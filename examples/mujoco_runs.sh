#!/usr/bin/env bash
# The MuJoCo comparison reported in the README: PPO experts, then RKL-VIM and JS-VIM (GAIL),
# two at a time on two cores.  Needs the extra: pip install torch==2.13.0 '.[mujoco]'.
# Budgets (environment steps) are arguments: ./examples/mujoco_runs.sh OUT HOPPER_EXPERT REACHER_EXPERT HOPPER_VIM REACHER_VIM
set -euo pipefail
out=${1:-runs}; he=${2:-500000}; re=${3:-200000}; hv=${4:-200000}; rv=${5:-100000}
fdiv mujoco expert --env Hopper-v5 --timesteps "$he" --out "$out/hopper-expert" > "$out.hopper-expert.log" 2>&1 &
fdiv mujoco expert --env Reacher-v5 --timesteps "$re" --out "$out/reacher-expert" > "$out.reacher-expert.log" 2>&1 &
wait
for div in rkl js; do
  fdiv mujoco train --env Hopper-v5 --divergence "$div" --demos "$out/hopper-expert/demos.npz" \
    --timesteps "$hv" --alpha 0.2 --seed 0 --out "$out/hopper-$div" > "$out.hopper-$div.log" 2>&1 &
  fdiv mujoco train --env Reacher-v5 --divergence "$div" --demos "$out/reacher-expert/demos.npz" \
    --timesteps "$rv" --alpha 0.2 --seed 0 --out "$out/reacher-$div" > "$out.reacher-$div.log" 2>&1 &
  wait
done
fdiv mujoco plot --runs "$out"/hopper-rkl "$out"/hopper-js "$out"/reacher-rkl "$out"/reacher-js --out figures/mujoco.png
