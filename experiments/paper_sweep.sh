#!/usr/bin/env bash
# The next-best-view comparison on CUDA GPUs (README "Next-best-view results on a GPU"), JOBS
# jobs at a time, then `experiments.report` aggregates the finished trials.
#
#   DATA=../shared/data JOBS=15 bash experiments/paper_sweep.sh [OUT_DIR [overrides...]]
#   PRESET=long DATA=../shared/data JOBS=8 bash experiments/paper_sweep.sh outputs/nbv/long
#
# PRESET=paper (default): `+preset=paper` on the three simulated scenes (default, easy, hard),
# lego and fox, seeds 0, 1, 2; every job runs all five methods (they share the initial phase).
# PRESET=long: `+preset=long` (50,000 iterations a trial, docs/nbv_fidelity.md) on SCENES
# (default sim-default lego fox), seeds SEEDS (default 0 1 2), one job per method of METHODS
# (default all five), ordered seed by seed so that a cut-short session leaves whole (scene, seed)
# pairs.
# GPUS=n (default 1) spreads the jobs round-robin over n GPUs of one host (CUDA_VISIBLE_DEVICES).
# OUT_DIR (default outputs/nbv/$PRESET) gets one run directory per job, logs/, report.md and
# report_psnr.png. Extra arguments are Hydra overrides for every job (e.g. log.rerun=false).
# Restarting skips the trials already complete (experiments.nbv's resume rule). Jobs that share
# a GPU share its time: quote selection times from benchmarks/bench_selection.py, not from here.
set -u
preset=${PRESET:-paper}
out=${1:-outputs/nbv/$preset}
[ $# -gt 0 ] && shift
data=${DATA:-../shared/data}
jobs=${JOBS:-15}
gpus=${GPUS:-1}
seeds=${SEEDS:-0 1 2}
methods=${METHODS:-vista fisherrf bayesrays random uniform}
scenes=${SCENES:-sim-default lego fox}
case $preset in paper | long) ;; *) echo "PRESET: expected paper or long, got $preset" >&2; exit 2 ;; esac
for folder in "$data/lego" "$data/fox"; do
  [ -d "$folder" ] || { echo "DATA: $folder does not exist (set DATA to the folder holding lego/ and fox/)" >&2; exit 2; }
done
mkdir -p "$out/logs"
# One torch CPU thread per job: the jobs run side by side on the cores.
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} PYTHONUNBUFFERED=1 VISTA_SWEEP_OUT=$out
export VISTA_SWEEP_OVERRIDES="$*" VISTA_SWEEP_PRESET=$preset VISTA_SWEEP_GPUS=$gpus

job_list() {
  local seed scene method
  for seed in $seeds; do
    if [ "$preset" = paper ]; then
      for scene in default easy hard; do echo "sim-$scene-seed$seed scene=$scene seed=$seed"; done
      echo "lego-seed$seed dataset=blender path=$data/lego seed=$seed"
      echo "fox-seed$seed dataset=nerfstudio path=$data/fox seed=$seed"
    else
      for method in $methods; do
        for scene in $scenes; do
          case $scene in
            sim-*) echo "$scene-seed$seed-$method scene=${scene#sim-} seed=$seed method=$method" ;;
            lego) echo "lego-seed$seed-$method dataset=blender path=$data/lego seed=$seed method=$method" ;;
            fox) echo "fox-seed$seed-$method dataset=nerfstudio path=$data/fox seed=$seed method=$method" ;;
            *) echo "SCENES: unknown scene $scene (expected sim-default, sim-easy, sim-hard, lego, fox)" >&2 ;;
          esac
        done
      done
    fi
  done | awk '{print NR - 1, $0}'  # a job index, for the GPU it runs on
}

run_job() {
  local index=$1 name=$2
  shift 2
  local start=$SECONDS
  [ "$VISTA_SWEEP_GPUS" -gt 1 ] && export CUDA_VISIBLE_DEVICES=$((index % VISTA_SWEEP_GPUS))
  # shellcheck disable=SC2086
  python -m experiments.nbv +preset=$VISTA_SWEEP_PRESET "$@" $VISTA_SWEEP_OVERRIDES hydra.run.dir="$VISTA_SWEEP_OUT/$name" \
    > "$VISTA_SWEEP_OUT/logs/$name.log" 2>&1
  echo "$name rc=$? $((SECONDS - start)) s"
}
export -f run_job

job_list | xargs -P "$jobs" -L 1 bash -c 'run_job "$@"' _ | tee "$out/logs/jobs.txt"
python -m experiments.report "$out" --out "$out"
