#!/usr/bin/env bash
# The MuJoCo comparison of section 6.2 at the paper's breadth, as Ray sweeps (fdiv mujoco sweep):
# six tasks x {rkl, js} x three seeds, each task's expert first; then the raw imitation scale (the
# paper's formula) on Hopper and HalfCheetah, the alpha = 0 ablation (running scale) on those two and
# Reacher, and the paper's vanilla alpha = 0 (no shift, raw scale) on the same three.
# Every run continues in place until it converges (fdiv mujoco compare's rule) or reaches MAX_STEPS
# (--until-converged; each run's convergence.json says which).  Every sweep is resumable: run this
# script again after an interruption and finished runs are skipped, interrupted ones resume from their
# checkpoints.  Needs the extra: pip install torch==2.13.0 '.[mujoco]'.
#
# (examples/mujoco_runs.sh is the fixed-budget version that produced the committed results/mujoco logs.)
#
#   ./examples/mujoco_converge.sh OUT VIM_STEPS EXPERT_STEPS MAX_STEPS EXPERT_ALGO [ray options...]
#   ./examples/mujoco_converge.sh runs 500000 1000000 3000000 ppo        # local Ray on this machine's cores
#   ./examples/mujoco_converge.sh runs 1000000 3000000 3000000 sac --address HOST:6379   # a cluster
set -euo pipefail
out=${1:-runs}; steps=${2:-500000}; expert=${3:-1000000}; cap=${4:-3000000}; algo=${5:-ppo}
shift $(( $# < 5 ? $# : 5 ))
tasks=Ant-v5,HalfCheetah-v5,Hopper-v5,Walker2d-v5,Humanoid-v5,Reacher-v5   # the paper's "better" three first
two=Hopper-v5,HalfCheetah-v5
ablation=Reacher-v5,Hopper-v5,HalfCheetah-v5   # Reacher too: cheap, and one of the paper's "similar" tasks
common=(--divergences rkl,js --seeds 0,1,2 --timesteps "$steps" --expert-timesteps "$expert"
        --expert-algo "$algo" --until-converged --max-timesteps "$cap" "$@")
# the main comparison: alpha = 0.2 as in the paper, the imitation term on a running scale (the default)
fdiv mujoco sweep --tasks "$tasks" --out "$out/main" --imitation-scale running --alpha 0.2 "${common[@]}"
# the other settings reuse the main sweep's experts
link() { for t in ${2//,/ }; do mkdir -p "$out/$1/$t"
  [ -e "$out/$1/$t/expert" ] || ln -s "$(cd "$out/main/$t" && pwd)/expert" "$out/$1/$t/expert"; done; }
link raw "$two"; link alpha0 "$ablation"; link alpha0-vanilla "$ablation"
# the paper's formula as printed (raw imitation term)
fdiv mujoco sweep --tasks "$two" --out "$out/raw" --imitation-scale raw --alpha 0.2 "${common[@]}"
# the ablation: no true reward at all (the paper: alpha = 0 gets stuck at saddle points)
fdiv mujoco sweep --tasks "$ablation" --out "$out/alpha0" --imitation-scale running --alpha 0 "${common[@]}"
# the paper's vanilla alpha = 0: no true reward, no shift, the raw imitation term
fdiv mujoco sweep --tasks "$ablation" --out "$out/alpha0-vanilla" --imitation-scale raw --alpha 0 --no-shift \
    "${common[@]}"
for s in main raw alpha0 alpha0-vanilla; do
  fdiv mujoco plot --results "$out/$s" --out "figures/mujoco-$s.png" --force
  fdiv mujoco compare --results "$out/$s"
done
fdiv mujoco weights --results "$out/main"     # the discriminator's expert/learner weighting, RKL against JS
# the ablations read against the main sweep: alpha = 0.2 - alpha = 0 per task and divergence
fdiv mujoco ablation --results "$out/alpha0" --baseline "$out/main"
fdiv mujoco ablation --results "$out/alpha0-vanilla" --baseline "$out/main" --vanilla
