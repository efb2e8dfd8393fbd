#!/usr/bin/env bash
# The paper-sized object search (Table I in simulation) on one CUDA GPU: both maps (easy: target
# visible from the start, hard: hidden), the paper's three targets at their distances (ladder
# close, sofa medium, wagon far), SEEDS seeds each (a new scene per seed); every job runs all five
# methods on its scene (`+preset=paper`), JOBS jobs side by side; then the report (SR with 95 %
# Wilson intervals, TTR, SPL, failure counts, VISTA against each baseline on the same episodes).
#
#   JOBS=12 SEEDS="0 1" bash experiments/explore_sweep.sh [OUT_DIR [overrides...]]
#
# SEEDS="0 1" gives 3 targets x 2 seeds = 6 episodes per method per map, 12 jobs (as the paper:
# 6 per map); SEEDS="0 1 2 3 4" gives 15 per map. Restarting keeps every finished episode (same code, protocol
# and method parameters: vista.study.resume), so a sweep can grow over several sessions. The
# text model is not needed: queries and labels come from vista/explore/minilm_texts.json.
# A first job (`+preset=tiny` on cuda:0, seconds) checks the GPU path before the sweep starts.
# FROM=DIR copies the job folders' results.json of an earlier sweep (e.g. a committed
# docs/explore_paper) into OUT_DIR first, so a session on a fresh machine resumes it.
# ARCHIVE=FILE.tar.gz packs what a sweep wrote without the .rrd recordings (the device machine
# returns few files): results.json / results.md / config.yaml / trajectories.png per job,
# trajectory.png per episode, logs/, report.md and sr.png; it is written however the script
# ends. LIMIT=SECONDS stops the jobs that long after the script started (their finished
# episodes are kept: rerun to go on) and still reports and archives.
set -u
# The deadline counts from here: the smoke run's kernel compilation included.
export VISTA_SWEEP_DEADLINE=${LIMIT:+$(($(date +%s) + LIMIT))}
out=${1:-outputs/explore/paper}
[ $# -gt 0 ] && shift
jobs=${JOBS:-12}
seeds=${SEEDS:-0 1}
preset=${PRESET:-paper}   # PRESET=tiny DEVICE=cpu SEEDS=0: the whole script in a few minutes on a CPU;
                          # PRESET=none: explore.yaml as it is (the CPU study: JOBS=2 DEVICE=cpu)
device=${DEVICE:-cuda:0}
mkdir -p "$out/logs"
if [ -n "${FROM:-}" ]; then
  for job in "$FROM"/*/; do
    [ -f "$job/results.json" ] && mkdir -p "$out/$(basename "$job")" && cp "$job/results.json" "$out/$(basename "$job")/"
  done
  echo "resuming from $FROM"
fi
# One torch CPU thread per job: the jobs run side by side on the cores.
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} PYTHONUNBUFFERED=1 VISTA_SWEEP_OUT=$out
export VISTA_SWEEP_PRESET=$([ "$preset" = none ] || echo "+preset=$preset")
export VISTA_SWEEP_OVERRIDES="text_cache=vista/explore/minilm_texts.json device=$device $*"

smoke=${TMPDIR:-/tmp}/explore-smoke-$$
python -m experiments.explore +preset=tiny $VISTA_SWEEP_OVERRIDES hydra.run.dir="$smoke" > "$out/logs/smoke.log" 2>&1 \
  || { echo "smoke run failed: see $out/logs/smoke.log" >&2; tail -n 30 "$out/logs/smoke.log" >&2; exit 1; }
rm -rf "$smoke"

job_list() {
  for seed in $seeds; do
    for map in easy hard; do
      for pair in ladder:close sofa:medium wagon:far; do
        target=${pair%%:*} distance=${pair##*:}
        echo "$map-$target-seed$seed scene=$map scene.layout.target=$target scene.layout.distance=$distance seed=$seed"
      done
    done
  done
  # PARAPHRASE_SEEDS: the paraphrase queries of the ladder and the sofa on these seeds' scenes, after
  # the rest (the same scenes as the plain queries: scene_seed follows seed).
  for seed in ${PARAPHRASE_SEEDS:-}; do
    for map in easy hard; do
      echo "$map-ladder-climb-seed$seed scene=$map scene.layout.target=ladder scene.layout.distance=close seed=$seed query.text='something to climb up'"
      echo "$map-sofa-sit-seed$seed scene=$map scene.layout.target=sofa scene.layout.distance=medium seed=$seed query.text='a place to sit'"
    done
  done
}

run_job() {
  local name=$1
  shift
  local start=$SECONDS left=""
  if [ -n "$VISTA_SWEEP_DEADLINE" ]; then
    left=$((VISTA_SWEEP_DEADLINE - $(date +%s)))
    [ "$left" -gt 20 ] || { echo "$name skipped (LIMIT reached)"; return; }
  fi
  # shellcheck disable=SC2086
  ${left:+timeout --signal=INT $left} python -m experiments.explore $VISTA_SWEEP_PRESET "$@" \
    $VISTA_SWEEP_OVERRIDES hydra.run.dir="$VISTA_SWEEP_OUT/$name" > "$VISTA_SWEEP_OUT/logs/$name.log" 2>&1
  echo "$name rc=$? $((SECONDS - start)) s"
}
export -f run_job

pack() {
  if [ -n "${ARCHIVE:-}" ]; then
    tar -C "$out" -czf "$ARCHIVE" --exclude='*.rrd' --exclude='.hydra' .
    echo "archive: $ARCHIVE ($(du -h "$ARCHIVE" | cut -f1))"
  fi
}
trap pack EXIT

job_list | xargs -P "$jobs" -L 1 bash -c 'run_job "$@"' _ | tee -a "$out/logs/jobs.txt"
python -m experiments.explore report "$out" || echo "report: no finished episode yet" >&2
