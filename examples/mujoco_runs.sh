#!/usr/bin/env bash
# The MuJoCo comparison of section 6.2 at the paper's breadth, as Ray sweeps (fdiv mujoco sweep):
# six tasks x {rkl, js} x three seeds, each task's PPO expert first; then the raw imitation scale (the
# paper's formula) on Hopper and HalfCheetah, and the alpha = 0 ablation on those two and Reacher.
# Every sweep is resumable: run this script again after an interruption and finished runs are skipped,
# interrupted ones resume from their checkpoints.  Needs the extra: pip install torch==2.13.0 '.[mujoco]'.
#
#   ./examples/mujoco_runs.sh OUT VIM_STEPS EXPERT_STEPS [ray options...]
#   ./examples/mujoco_runs.sh runs 500000 1000000                    # local Ray on this machine's cores
#   ./examples/mujoco_runs.sh runs 1000000 1000000 --address HOST:6379   # an existing cluster (shared OUT)
set -euo pipefail
out=${1:-runs}; steps=${2:-500000}; expert=${3:-1000000}; shift $(( $# < 3 ? $# : 3 ))
tasks=Hopper-v5,HalfCheetah-v5,Walker2d-v5,Ant-v5,Humanoid-v5,Reacher-v5
two=Hopper-v5,HalfCheetah-v5
ablation=Reacher-v5,Hopper-v5,HalfCheetah-v5   # Reacher too: cheap, and one of the paper's "similar" tasks
common=(--divergences rkl,js --seeds 0,1,2 --timesteps "$steps" --expert-timesteps "$expert" "$@")
# the main comparison: alpha = 0.2 as in the paper, the imitation term on a running scale (the default)
fdiv mujoco sweep --tasks "$tasks" --out "$out/main" --imitation-scale running --alpha 0.2 "${common[@]}"
# the paper's formula as printed (raw imitation term); the experts are reused from the main sweep
for t in ${two//,/ }; do mkdir -p "$out/raw/$t"
  [ -e "$out/raw/$t/expert" ] || ln -s "$(cd "$out/main/$t" && pwd)/expert" "$out/raw/$t/expert"
done
for t in ${ablation//,/ }; do mkdir -p "$out/alpha0/$t"
  [ -e "$out/alpha0/$t/expert" ] || ln -s "$(cd "$out/main/$t" && pwd)/expert" "$out/alpha0/$t/expert"
done
fdiv mujoco sweep --tasks "$two" --out "$out/raw" --imitation-scale raw --alpha 0.2 "${common[@]}"
# the ablation: no true reward at all (the paper: alpha = 0 gets stuck at saddle points)
fdiv mujoco sweep --tasks "$ablation" --out "$out/alpha0" --imitation-scale running --alpha 0 "${common[@]}"
for s in main raw alpha0; do
  fdiv mujoco plot --results "$out/$s" --out "figures/mujoco-$s.png"
  fdiv mujoco compare --results "$out/$s"
done
# the ablation read against the main sweep: alpha = 0.2 - alpha = 0 per task and divergence
fdiv mujoco ablation --results "$out/alpha0" --baseline "$out/main"
