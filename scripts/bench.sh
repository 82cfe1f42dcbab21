#!/usr/bin/env bash
# Benchmarks of the stages that exist: every case of every build/bench/hand_bench_* program,
# run RUNS times (default 5) as separate processes; prints one table of medians. Then, as case
# "skimage", hseg's per-bone random walks side by side with scikit-image's random_walker on the
# same problems (hand_bench_seg export + scripts/bench_skimage.py; bones: the space-separated
# names in $HAND_BENCH_SKIMAGE_BONES, default all 27), and as case "open3d" hreg's ICP side by
# side with Open3D's registration_icp (hand_bench_reg export + scripts/bench_open3d.py), with
# "tetwild" in the filter htet's tets beside fTetWild's (scripts/bench_tetwild.py), and with
# "pbat" in the filter lib/sim's Newton solve beside pbatoolkit's, both plain StVK
# (hand_bench_sim export + scripts/bench_pbat.py).
#   Usage: scripts/bench.sh [RUNS] [CASE-FILTER-REGEX]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${HAND_BUILD_DIR:-$here/build}"
runs="${1:-5}"
filter="${2:-.}"
"$here/scripts/setup.sh" "$build" >/dev/null
export HAND_SHARE="$here/share"
raw="$(mktemp)"
peer_txt="$(mktemp)"
export_dir="$(mktemp -d)"
trap 'rm -rf "$raw" "$peer_txt" "$peer_txt".* "$export_dir"' EXIT
for prog in "$build"/bench/hand_bench_*; do
  for c in $("$prog" --list | grep -E "$filter"); do
    # hsim over the thumb opposition (a phantom with its fingers spread 8 degrees): only when the
    # filter names it (minutes per run; the 40k mesh about 7 minutes, the 100k one longer).
    [[ "$c" == *opposition* && "$filter" != *opposition* ]] && continue
    for ((r = 0; r < runs; r++)); do
      "$prog" "$c" >> "$raw"
    done
  done
done
# Peer comparisons, once each (their scripts take their own medians); their JSON lines join
# the table, their text is printed after it.
#   peer CASE PROGRAM SCRIPT PIP-NAME [EXPORT-ARGS...]
peer() {
  local name="$1" prog="$2" script="$3" pipname="$4"
  shift 4
  echo "$name" | grep -qE "$filter" || return 0
  [[ -x "$prog" ]] || return 0
  local dir="$export_dir/$name" out="$peer_txt.$name" rc=0
  mkdir -p "$dir"
  if ! python3 -c 'import sys' 2>/dev/null; then
    echo "$name comparison skipped: no python3" > "$out"
  elif ! "$prog" export "$dir" "$@" > /dev/null; then
    echo "$name comparison skipped: $(basename "$prog") export failed" > "$out"
  else
    python3 "$here/scripts/$script" "$dir" > "$out" || rc=$?
    if [[ $rc == 3 ]]; then
      echo "$name comparison skipped: pip could not install $pipname" > "$out"
    elif [[ $rc != 0 ]]; then
      echo "$name comparison failed (exit $rc)" >> "$out"
    fi
    grep '^{' "$out" >> "$raw" || true
  fi
}
# hseg's per-bone random walks against scikit-image's random_walker on the same problems.
peer skimage "$build/bench/hand_bench_seg" bench_skimage.py scikit-image ${HAND_BENCH_SKIMAGE_BONES:-}
# hreg's ICP against Open3D's registration_icp on the same pairs and initial guesses.
peer open3d "$build/bench/hand_bench_reg" bench_open3d.py open3d
# htet's tets against fTetWild's (pytetwild) on the same surfaces: only when the filter names
# "tetwild" (fTetWild takes about 3 minutes per run on 2 cores).
if [[ "$filter" == *tetwild* ]]; then
  peer tetwild "$build/bench/hand_bench_tet" bench_tetwild.py pytetwild
fi
# lib/sim's quasi-static Newton solve against pbatoolkit's, same mesh, springs and energy
# (plain StVK): only when the filter names "pbat" (pbatoolkit takes about 3 minutes).
if [[ "$filter" == *pbat* ]]; then
  peer pbat "$build/bench/hand_bench_sim" bench_pbat.py pbatoolkit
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
if [[ -s "$peer_txt.skimage" ]]; then
  echo
  echo "hseg vs scikit-image random_walker (cg_j), per bone, same problems (one run of the export; its rows above are medians of 3 solves per bone, not of RUNS):"
  grep -v '^{' "$peer_txt.skimage"
fi
if [[ -s "$peer_txt.tetwild" ]]; then
  echo
  echo "htet's tets vs fTetWild (pytetwild), same skin and bone surfaces:"
  grep -v '^{' "$peer_txt.tetwild"
fi
if [[ -s "$peer_txt.pbat" ]]; then
  echo
  echo "lib/sim vs pbatoolkit, quasi-static Newton, plain StVK, same mesh and springs (one run each):"
  grep -v '^{' "$peer_txt.pbat"
fi
if [[ -s "$peer_txt.open3d" ]]; then
  echo
  echo "hreg's ICP vs Open3D registration_icp (point-to-plane), same pairs and initial guesses (one run of the export; Open3D's times are medians of 3):"
  grep -v '^{' "$peer_txt.open3d"
fi
