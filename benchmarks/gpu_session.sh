#!/usr/bin/env bash
# One GPU session: CUDA variants of the kernel tests, then every benchmark on cuda:0.
# Usage (on a CUDA machine with warp-lang importable):
#   OUT=dir bash benchmarks/gpu_session.sh [tests|tests-tiled|bench|bench-new|selection|stages|compare|train|plan|semantic-targets|gsplat-build|vs-gsplat|nbv-start|nbv-wait|explore-start|explore-wait|prepare]...
# gsplat-build installs the gsplat wheels carried in .whl/ (optional benchmark dependency: gsplat,
# rich, markdown-it-py, mdurl, pygments) under /tmp/gsplat-site and JIT-builds its CUDA extension
# in the background (~70 s); vs-gsplat waits for that build, then runs bench_splat --vs-gsplat.
# bench-new: only the benchmarks without CUDA figures so far (rasterizer with both forward paths,
# renderer, selection). stages: bench_splat --stages (wall / host / GPU busy time per call, per
# renderer stage and per kernel: where the gap to gsplat is). nbv-start launches experiments/paper_sweep.sh in the background (it
# outlives this shell; DATA: folder with lego/ and fox/, default /tmp/data; NBV: its output,
# default /tmp/nbv); nbv-wait waits up to NBV_WAIT seconds (default 500) for it and copies the
# results without the .rrd files to $OUT/nbv.tar.gz (merge it back with experiments/collect_sweep.sh). NBV_FROM: resume from the results.json files
# of an earlier sweep (docs/nbv_paper_h100). NBV_JOBS: jobs side by side (default 15); NBV_MPS=1
# starts the CUDA MPS daemon first (checked with one CUDA call; off again if that fails).
# Each step has a time limit so that one slow step cannot eat the others; logs go to $OUT.
# A GPU machine whose Warp build has no CPU compiler cannot generate scenes or run the CPU side
# of --compare: run `OUT=/tmp bash benchmarks/gpu_session.sh prepare` first on a CPU machine with
# the same code, and carry bench-out/ along (memoised scene set-up, CPU results). Or give that
# machine the CPU compiler: carry warp-clang.so from a local warp-lang 1.19.0 wheel (19 MB as
# .xz) and unpack it beside the installed warp/bin/warp.so; then every step runs there as is.
set -u
out=${OUT:?set OUT to a folder for logs}
export PYTHONPATH=$PWD${PYTHONPATH:+:$PYTHONPATH} PYTHONUNBUFFERED=1 VISTA_BENCH_RESULTS=$out/results.md
export WARP_CACHE_PATH=${WARP_CACHE_PATH:-/tmp/warp-cache} HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
step() { local name=$1 limit=$2; shift 2; echo "== $name"; timeout "$limit" "$@" > "$out/$name.log" 2>&1; echo "rc=$? ($name)"; tail -n 25 "$out/$name.log"; }
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader 2>/dev/null
export TORCH_EXTENSIONS_DIR=/tmp/torch-extensions MAX_JOBS=${MAX_JOBS:-16}
[ -d /tmp/gsplat-site ] && export PYTHONPATH=$PYTHONPATH:/tmp/gsplat-site
memo=$([ -f bench-out/memo.pkl ] && echo bench-out/memo.pkl)
compare=$([ -f bench-out/splat_cpu.pt ] && echo bench-out/splat_cpu.pt)
selection_bench() { step bench_selection 90 python -m benchmarks.bench_selection --device cuda:0 --record --repeats 5 ${memo:+--memo $memo}; }
for part in "${@:-tests bench}"; do
  case $part in
    tests)
      step tests 260 python -m pytest -q -k cuda -p no:cacheprovider \
        tests/test_map_traversal.py tests/test_map_voxel_map.py tests/test_map_directions.py tests/test_map_pending.py \
        tests/test_score_vista.py tests/test_splat_render.py tests/test_splat_fisher.py \
        tests/test_sim_render.py tests/test_semantic_hashgrid.py tests/test_score_baselines_info.py \
        tests/test_splat_render_tiled.py tests/test_semantic_targets.py tests/test_semantic_field.py tests/test_splat_train.py \
        tests/test_plan_topdown.py tests/test_plan_detect.py tests/test_splat_render_tiled_backward.py ;;
    plan)
      step bench_plan 120 python -m benchmarks.bench_plan --device cuda:0 --record ;;
    semantic-targets)
      step bench_semantic_targets 90 python -m benchmarks.bench_semantic --device cuda:0 --only targets --record ;;
    tests-tiled)
      step tests_tiled 150 python -m pytest -q -k cuda -p no:cacheprovider tests/test_splat_render_tiled.py ;;
    prepare)
      mkdir -p bench-out
      step prepare_memo 300 python -c "from benchmarks.common import memo; from benchmarks import bench_selection as bs
from vista.sim import candidate_poses, make_scene
size, path = bs.GPU, 'bench-out/memo.pkl'
memo(path, ('selection', 0, tuple(sorted(size.items()))), lambda: (lambda s: (s, candidate_poses(s, size['train'] + size['candidates'], seed=0)))(make_scene('default', seed=0)))
scene = memo(path, ('raycast-scene', 'hard', 0), lambda: make_scene('hard', seed=0))
[memo(path, ('raycast-poses', b), lambda: candidate_poses(scene, b, seed=0)) for b in (1, 16, 64, 256)]"
      step prepare_compare 300 python -m benchmarks.bench_splat --compare --compare-file bench-out/splat_cpu.pt ;;
    bench)
      step bench_voxel 70 python -m benchmarks.bench_voxel --device cuda:0 --record
      step bench_splat 240 python -m benchmarks.bench_splat --device cuda:0 --record
      step bench_raycast 40 python -m benchmarks.bench_raycast --device cuda:0 --record ${memo:+--memo $memo}
      step bench_train 80 python -m benchmarks.bench_train --device cuda:0 --record
      step bench_semantic 60 python -m benchmarks.bench_semantic --device cuda:0 --record
      selection_bench ;;
    train)
      step bench_train 120 python -m benchmarks.bench_train --device cuda:0 --record ;;
    gsplat-build)
      python -m pip install -q --no-index --no-deps --target /tmp/gsplat-site .whl/*.whl
      export PYTHONPATH=$PYTHONPATH:/tmp/gsplat-site
      (cd /tmp && setsid nohup bash -c 'python -c "from gsplat.cuda._backend import _C; assert _C is not None" && touch /tmp/gsplat-built' \
        > /tmp/gsplat_build.log 2>&1 < /dev/null &)
      echo "== gsplat-build: started in the background" ;;
    vs-gsplat)
      waited=0
      while [ ! -f /tmp/gsplat-built ] && [ "$waited" -lt 300 ]; do sleep 5; waited=$((waited + 5)); done
      echo "== vs-gsplat: build waited ${waited} s"; cp /tmp/gsplat_build.log "$out/" 2>/dev/null; tail -n 5 /tmp/gsplat_build.log 2>/dev/null
      step bench_splat_vs_gsplat 300 python -m benchmarks.bench_splat --vs-gsplat --device cuda:0 --record --repeats 20 --warmup 3 ;;
    selection)
      selection_bench ;;
    stages)
      step bench_splat_stages 150 python -m benchmarks.bench_splat --stages --device cuda:0 --record ;;
    bench-new)
      step bench_splat 240 python -m benchmarks.bench_splat --device cuda:0 --record
      step bench_raycast 40 python -m benchmarks.bench_raycast --device cuda:0 --record ${memo:+--memo $memo}
      selection_bench ;;
    nbv-start)
      mkdir -p "${NBV:-/tmp/nbv}"
      # NBV_FROM: a folder of finished jobs (e.g. docs/nbv_paper_h100) to resume from.
      if [ -n "${NBV_FROM:-}" ]; then
        for job in "$NBV_FROM"/*/; do [ -f "$job/results.json" ] && mkdir -p "${NBV:-/tmp/nbv}/$(basename "$job")" && cp "$job/results.json" "${NBV:-/tmp/nbv}/$(basename "$job")/"; done
        echo "== nbv-start: resuming from $NBV_FROM"
      fi
      if [ "${NBV_MPS:-0}" = 1 ] && command -v nvidia-cuda-mps-control > /dev/null; then
        # MPS lets the side-by-side jobs' small kernels share the GPU instead of time-slicing it.
        nvidia-cuda-mps-control -d && sleep 2
        if timeout 120 python -c "import torch; torch.zeros(1, device='cuda').sum().item()"; then echo "== nbv-start: MPS on"
        else echo quit | nvidia-cuda-mps-control; echo "== nbv-start: MPS failed, off"; fi
      fi
      JOBS=${NBV_JOBS:-15} DATA=${DATA:-/tmp/data} setsid nohup bash experiments/paper_sweep.sh "${NBV:-/tmp/nbv}" log.rerun=false device=cuda:0 ${NBV_OVERRIDES:-} \
        > "${NBV:-/tmp/nbv}/sweep.log" 2>&1 < /dev/null &
      echo "== nbv-start: sweep pid $!" ;;
    nbv-wait)
      nbv=${NBV:-/tmp/nbv} waited=0
      while pgrep -f experiments/paper_sweep.sh > /dev/null && [ "$waited" -lt "${NBV_WAIT:-500}" ]; do sleep 5; waited=$((waited + 5)); done
      echo "== nbv-wait: ${waited} s; running: $(pgrep -fc 'experiments.nbv' || true) jobs"
      cat "$nbv/logs/jobs.txt" 2>/dev/null; tail -n 3 "$nbv"/logs/*.log 2>/dev/null | tail -n 60
      # One archive: the device returns at most 8 files.
      # The splats (splat_*.ply / .pt, tens of MB per trial) stay on the GPU machine.
      tar -C "$nbv" -czf "$out/nbv.tar.gz" --exclude='*.rrd' --exclude='splat_*.ply' --exclude='splat_*.pt' . ;;
    explore-start)
      # The object-search sweep in the background (outlives this shell); EXPLORE: its output
      # (default /tmp/explore), EXPLORE_JOBS (12), EXPLORE_SEEDS ("0 1"), EXPLORE_LIMIT (seconds
      # from now, default 840): jobs still running then stop, their finished episodes are kept.
      # EXPLORE_OVERRIDES: Hydra overrides for every job; PRESET, DEVICE, PARAPHRASE_SEEDS pass
      # through to explore_sweep.sh (PRESET=none DEVICE=cpu: the CPU study on the host's cores).
      mkdir -p "${EXPLORE:-/tmp/explore}"
      JOBS=${EXPLORE_JOBS:-12} SEEDS=${EXPLORE_SEEDS:-0 1} LIMIT=${EXPLORE_LIMIT:-840} ARCHIVE=/tmp/explore.tar.gz \
        setsid nohup bash experiments/explore_sweep.sh "${EXPLORE:-/tmp/explore}" ${EXPLORE_OVERRIDES:-} > /tmp/explore_sweep.log 2>&1 < /dev/null &
      echo "== explore-start: sweep pid $!" ;;
    explore-wait)
      waited=0
      while pgrep -f experiments/explore_sweep.sh > /dev/null && [ "$waited" -lt "${EXPLORE_WAIT:-500}" ]; do sleep 5; waited=$((waited + 5)); done
      echo "== explore-wait: ${waited} s; running: $(pgrep -fc 'experiments.explore' || true) jobs"
      tail -n 40 /tmp/explore_sweep.log
      # The sweep writes its archive however it ends; while it runs, pack what is there.
      if pgrep -f experiments/explore_sweep.sh > /dev/null || [ ! -f /tmp/explore.tar.gz ]; then
        tar -C "${EXPLORE:-/tmp/explore}" -czf "$out/explore.tar.gz" --exclude='*.rrd' --exclude='.hydra' .
      else cp /tmp/explore.tar.gz "$out/"; fi ;;
    compare)
      step bench_splat_compare 120 python -m benchmarks.bench_splat --compare --record ${compare:+--compare-file $compare} ;;
  esac
done
