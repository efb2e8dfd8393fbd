#!/usr/bin/env bash
# The paper-sized next-best-view comparison on one CUDA GPU (README "Next-best-view results on a
# GPU"): three simulated scenes (default, easy, hard), lego and fox, seeds 0, 1, 2; every job runs
# all five methods with `+preset=paper` (they share the initial training phase), JOBS jobs at a
# time, then `experiments.report` aggregates the finished trials.
#
#   DATA=../shared/data JOBS=15 bash experiments/paper_sweep.sh [OUT_DIR [overrides...]]
#
# OUT_DIR (default outputs/nbv/paper) gets one run directory per job, logs/, report.md and
# report_psnr.png. Extra arguments are Hydra overrides for every job (e.g. log.rerun=false).
# Restarting skips the trials already complete (experiments.nbv's resume rule). Jobs that share
# the GPU share its time: quote selection times from benchmarks/bench_selection.py, not from here.
set -u
out=${1:-outputs/nbv/paper}
[ $# -gt 0 ] && shift
data=${DATA:-../shared/data}
jobs=${JOBS:-15}
for folder in "$data/lego" "$data/fox"; do
  [ -d "$folder" ] || { echo "DATA: $folder does not exist (set DATA to the folder holding lego/ and fox/)" >&2; exit 2; }
done
mkdir -p "$out/logs"
# One torch CPU thread per job: the jobs run side by side on the cores.
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} PYTHONUNBUFFERED=1 VISTA_SWEEP_OUT=$out
export VISTA_SWEEP_OVERRIDES="$*"

job_list() {
  for seed in 0 1 2; do
    for scene in default easy hard; do echo "sim-$scene-seed$seed scene=$scene seed=$seed"; done
    echo "lego-seed$seed dataset=blender path=$data/lego seed=$seed"
    echo "fox-seed$seed dataset=nerfstudio path=$data/fox seed=$seed"
  done
}

run_job() {
  local name=$1
  shift
  local start=$SECONDS
  # shellcheck disable=SC2086
  python -m experiments.nbv +preset=paper "$@" $VISTA_SWEEP_OVERRIDES hydra.run.dir="$VISTA_SWEEP_OUT/$name" \
    > "$VISTA_SWEEP_OUT/logs/$name.log" 2>&1
  echo "$name rc=$? $((SECONDS - start)) s"
}
export -f run_job

job_list | xargs -P "$jobs" -L 1 bash -c 'run_job "$@"' _ | tee "$out/logs/jobs.txt"
python -m experiments.report "$out" --out "$out"
