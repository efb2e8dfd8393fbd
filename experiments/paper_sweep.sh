#!/usr/bin/env bash
# The paper-sized next-best-view comparison on one CUDA GPU (docs/runbook_gpu.md): three simulated
# scenes (default, easy, hard), lego and fox, seeds 0, 1, 2; every job runs all five methods with
# `+preset=paper` (they share the initial training phase), JOBS jobs at a time, then
# `experiments.report` aggregates the finished trials.
#
#   DATA=../shared/data JOBS=15 bash experiments/paper_sweep.sh [OUT_DIR [overrides...]]
#
# OUT_DIR (default outputs/nbv/paper) gets one run directory per job, logs/, report.md and
# report_psnr.png. Extra arguments are Hydra overrides for every job (e.g. log.rerun=false).
# Restarting skips the trials already complete (experiments.nbv's resume rule: same code, same
# protocol, same method parameters; resume.ignore_code=true keeps trials of other code). Jobs that
# share the GPU share its time: quote selection times from benchmarks/bench_selection.py. Each
# finished job prints one line (name, exit code, seconds) to the terminal and logs/jobs.txt.
# On a SLURM cluster use the submitit launcher instead (docs/sweeps.md).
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
    echo "lego-seed$seed dataset=blender dataset.path=$data/lego seed=$seed"
    echo "fox-seed$seed dataset=nerfstudio dataset.path=$data/fox seed=$seed"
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

total=$(job_list | wc -l)
job_list | xargs -P "$jobs" -L 1 bash -c 'run_job "$@"' _ | awk -v total="$total" '{ print "[" NR "/" total "] " $0; fflush() }' \
  | tee -a "$out/logs/jobs.txt"
python -m experiments.report dir="$out" out="$out"
