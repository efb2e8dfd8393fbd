#!/usr/bin/env bash
# Merge a sweep archive that came back from a GPU machine (benchmarks/gpu_session.sh nbv-wait:
# nbv.tar.gz) into the committed sweep folder, then re-aggregate it:
#
#   bash experiments/collect_sweep.sh path/to/nbv.tar.gz [docs/nbv_paper_h100]
#
# Each job's results.json and config.yaml replace the folder's copies (a resumed sweep rewrites
# results.json with the kept and the rerun trials together); the archive's jobs.txt is appended
# to the folder's. Then experiments.report rewrites report.md and report_psnr.png there.
set -euo pipefail
archive=${1:?usage: collect_sweep.sh ARCHIVE [DEST]}
dest=${2:-docs/nbv_paper_h100}
[ -f "$archive" ] || { echo "ARCHIVE: $archive is not a file" >&2; exit 2; }
[ -d "$dest" ] || { echo "DEST: $dest is not a folder" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
tar -C "$work" -xzf "$archive"
found=0
for results in "$work"/*/results.json; do
  [ -f "$results" ] || continue
  job=$(basename "$(dirname "$results")")
  mkdir -p "$dest/$job"
  cp "$results" "$dest/$job/results.json"
  [ -f "$work/$job/config.yaml" ] && cp "$work/$job/config.yaml" "$dest/$job/config.yaml"
  found=$((found + 1))
done
[ "$found" -gt 0 ] || { echo "ARCHIVE: no <job>/results.json in $archive" >&2; exit 2; }
[ -f "$work/logs/jobs.txt" ] && cat "$work/logs/jobs.txt" >> "$dest/jobs.txt"
echo "collected $found jobs into $dest"
python -m experiments.report dir="$dest" out="$dest"
