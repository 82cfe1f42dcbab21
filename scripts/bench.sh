#!/usr/bin/env bash
# Benchmarks of the stages that exist: every case of every build/bench/hand_bench_* program,
# run RUNS times (default 5) as separate processes; prints one table of medians. Then, as case
# "skimage", hseg's per-bone random walks side by side with scikit-image's random_walker on the
# same problems (hand_bench_seg export + scripts/bench_skimage.py; bones: the space-separated
# names in $HAND_BENCH_SKIMAGE_BONES, default all 27).
#   Usage: scripts/bench.sh [RUNS] [CASE-FILTER-REGEX]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${HAND_BUILD_DIR:-$here/build}"
runs="${1:-5}"
filter="${2:-.}"
"$here/scripts/setup.sh" "$build" >/dev/null
export HAND_SHARE="$here/share"
raw="$(mktemp)"
peer="$(mktemp)"
export_dir="$(mktemp -d)"
trap 'rm -rf "$raw" "$peer" "$export_dir"' EXIT
for prog in "$build"/bench/hand_bench_*; do
  for c in $("$prog" --list | grep -E "$filter"); do
    for ((r = 0; r < runs; r++)); do
      "$prog" "$c" >> "$raw"
    done
  done
done
# The peer comparison: once (bench_skimage.py takes its own medians); its JSON lines join the table.
if echo skimage | grep -qE "$filter" && [[ -x "$build/bench/hand_bench_seg" ]]; then
  bones="${HAND_BENCH_SKIMAGE_BONES:-}"  # empty: all 27 bones
  if ! python3 -c 'import sys' 2>/dev/null; then
    echo "skimage comparison skipped: no python3" > "$peer"
  elif ! "$build/bench/hand_bench_seg" export "$export_dir" $bones; then
    echo "skimage comparison skipped: hand_bench_seg export failed" > "$peer"
  else
    rc=0
    python3 "$here/scripts/bench_skimage.py" "$export_dir" > "$peer" || rc=$?
    if [[ $rc == 3 ]]; then
      echo "skimage comparison skipped: pip could not install scikit-image" > "$peer"
    elif [[ $rc != 0 ]]; then
      echo "skimage comparison failed (exit $rc)" >> "$peer"
    fi
    grep '^{' "$peer" >> "$raw" || true
  fi
fi
# Median seconds and median peak memory per (stage, size); the quality of the last run.
python3 - "$raw" "$runs" <<'PY'
import json, statistics, sys
rows = {}
for line in open(sys.argv[1]):
    line = line.strip()
    if not line.startswith("{"):
        continue
    r = json.loads(line)
    rows.setdefault((r["stage"], r["size"]), []).append(r)
print(f"machine: {__import__('os').cpu_count()} cores; medians of {sys.argv[2]} runs\n")
hdr = ("stage", "size", "median s", "peak MB", "quality")
table = [(s, z, f"{statistics.median(x['seconds'] for x in v):.3f}",
          f"{statistics.median(x['peak_mb'] for x in v):.0f}", v[-1]["quality"])
         for (s, z), v in rows.items()]
w = [max(len(str(r[i])) for r in table + [hdr]) for i in range(5)]
fmt = "  ".join("{:<%d}" % n for n in w)
print(fmt.format(*hdr)); print(fmt.format(*("-" * n for n in w)))
for r in table: print(fmt.format(*r))
PY
if [[ -s "$peer" ]]; then
  echo
  echo "hseg vs scikit-image random_walker (cg_j), per bone, same problems (one run of the export; its rows above are medians of 3 solves per bone, not of RUNS):"
  grep -v '^{' "$peer"
fi
