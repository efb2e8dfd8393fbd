#!/usr/bin/env bash
# The next-best-view comparison on CUDA GPUs (docs/runbook_gpu.md), JOBS jobs at a time, then
# `experiments.report` aggregates the finished trials.
#
#   DATA=../shared/data JOBS=15 bash experiments/paper_sweep.sh [OUT_DIR [overrides...]]
#   PRESET=long DATA=../shared/data JOBS=8 GPUS=4 bash experiments/paper_sweep.sh outputs/nbv/long
#
# PRESET=paper (default): `+preset=paper` on three simulated scenes (default, easy, hard), lego and
# fox, seeds 0, 1, 2; every job runs the config's methods (all five; they share the initial
# training phase). Another set for every job is an override, e.g.
# 'method=[vista,vista-batch,fisherrf,bayesrays,random,uniform]' (VISTA's batch-aware option beside
# the others, from the same initial phase).
# PRESET=long: `+preset=long` (the paper's horizon, 50,000 iterations a trial, docs/nbv_fidelity.md)
# on SCENES (default "sim-default lego fox"; also sim-easy, sim-hard), seeds SEEDS (default
# "0 1 2"), one job per word of METHODS (default "vista fisherrf bayesrays random uniform"; names
# of configs/method; "vista,vista-batch" is one job running both from one shared initial phase),
# ordered seed by seed, then scene, so that a cut-short session leaves whole (scene, seed) pairs.
# SEEDS applies to PRESET=paper too.
# GPUS=n (default 1) spreads the jobs round-robin over n GPUs of one host (CUDA_VISIBLE_DEVICES).
# OUT_DIR (default outputs/nbv/$PRESET) gets one run directory per job, logs/, report.md and
# report_psnr.png. Extra arguments are Hydra overrides for every job (e.g. log.rerun=false).
# Restarting skips the trials already complete (experiments.nbv's resume rule: same code, same
# protocol, same method parameters; resume.ignore_code=true keeps trials of other code). Jobs that
# share a GPU share its time: quote selection times from benchmarks/bench_selection.py. Each
# finished job prints one line (name, exit code, seconds) to the terminal and logs/jobs.txt.
# On a SLURM cluster use the submitit launcher instead (docs/sweeps.md).
set -u
preset=${PRESET:-paper}
out=${1:-outputs/nbv/$preset}
[ $# -gt 0 ] && shift
data=${DATA:-../shared/data}
jobs=${JOBS:-15}
gpus=${GPUS:-1}
seeds=${SEEDS:-0 1 2}
methods=${METHODS:-vista fisherrf bayesrays random uniform}
configs=$(cd "$(dirname "$0")/.." && pwd)/configs
case $preset in
  paper) scenes="sim-default sim-easy sim-hard lego fox" ;;
  long) scenes=${SCENES:-sim-default lego fox} ;;
  *) echo "PRESET: expected paper or long, got $preset" >&2; exit 2 ;;
esac
case $gpus in '' | *[!0-9]* | 0) echo "GPUS: expected a number of GPUs >= 1, got $gpus" >&2; exit 2 ;; esac
for scene in $scenes; do
  case $scene in
    sim-default | sim-easy | sim-hard) ;;
    lego | fox) [ -d "$data/$scene" ] || { echo "DATA: $data/$scene does not exist (set DATA to the folder holding lego/ and fox/)" >&2; exit 2; } ;;
    *) echo "SCENES: unknown scene $scene (expected sim-default, sim-easy, sim-hard, lego, fox)" >&2; exit 2 ;;
  esac
done
if [ "$preset" = long ]; then
  for method in $(echo "$methods" | tr ',' ' '); do
    [ -f "$configs/method/$method.yaml" ] || { echo "METHODS: no method $method (expected one of: $(cd "$configs/method" && ls *.yaml | sed 's/\.yaml$//' | tr '\n' ' '))" >&2; exit 2; }
  done
fi
mkdir -p "$out/logs"
# One torch CPU thread per job: the jobs run side by side on the cores.
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} PYTHONUNBUFFERED=1 VISTA_SWEEP_OUT=$out
export VISTA_SWEEP_OVERRIDES="$*" VISTA_SWEEP_PRESET=$preset VISTA_SWEEP_GPUS=$gpus

scene_args() {
  case $1 in
    sim-*) echo "scene=${1#sim-}" ;;
    lego) echo "dataset=blender dataset.path=$data/lego" ;;
    fox) echo "dataset=nerfstudio dataset.path=$data/fox" ;;
  esac
}

job_list() {
  local seed scene method
  for seed in $seeds; do
    for scene in $scenes; do
      if [ "$preset" = paper ]; then
        echo "$scene-seed$seed $(scene_args "$scene") seed=$seed"
      else
        for method in $methods; do echo "$scene-seed$seed-${method//,/+} $(scene_args "$scene") seed=$seed method=[$method]"; done
      fi
    done
  done | awk '{ print NR - 1, $0 }'  # a job index, for the GPU it runs on
}

run_job() {
  local index=$1 name=$2
  shift 2
  local start=$SECONDS
  set -f  # 'method=[a,b]' is a Hydra override, not a file pattern
  [ "$VISTA_SWEEP_GPUS" -gt 1 ] && export CUDA_VISIBLE_DEVICES=$((index % VISTA_SWEEP_GPUS))
  # shellcheck disable=SC2086
  python -m experiments.nbv +preset=$VISTA_SWEEP_PRESET "$@" $VISTA_SWEEP_OVERRIDES hydra.run.dir="$VISTA_SWEEP_OUT/$name" \
    > "$VISTA_SWEEP_OUT/logs/$name.log" 2>&1
  echo "$name rc=$? $((SECONDS - start)) s"
}
export -f run_job

total=$(job_list | wc -l)
job_list | xargs -P "$jobs" -L 1 bash -c 'run_job "$@"' _ | awk -v total="$total" '{ print "[" NR "/" total "] " $0; fflush() }' \
  | tee -a "$out/logs/jobs.txt"
python -m experiments.report dir="$out" out="$out"
