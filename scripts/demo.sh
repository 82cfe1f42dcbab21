#!/usr/bin/env bash
# The main job: run the mrihand pipeline, as far as it exists, on the built-in sample
# subject, and print where the results are and their key figures.
#   Usage: scripts/demo.sh [OUT]     (default OUT: ./demo-out)
# Sets up (installs missing Debian packages, builds) first.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="${1:-$PWD/demo-out}"
build="${HAND_BUILD_DIR:-$here/build}"
mkdir -p "$out"
if ! "$here/scripts/setup.sh" "$build" > "$out/setup.log" 2>&1; then
  tail -30 "$out/setup.log"; echo "demo: set-up failed, see $out/setup.log" >&2; exit 1
fi
bin="$build/bin"
export HAND_SHARE="$here/share"

echo "== mrihand demo -> $out"
echo "-- skeleton (share/skeleton.json)"
"$bin/hinfo" --quiet "$here/share/skeleton.json" | head -4
cp "$here/share/skeleton.json" "$out/skeleton.json"

subject="$out/subject"
voxel="${HAND_DEMO_VOXEL:-0.8}"   # the paper scans at 0.5 mm; 0.8 keeps the demo to a minute or two

# 1. The sample subject: 12 poses of a synthetic hand with ground truth.
echo "-- hphantom: synthetic subject, 12 poses at $voxel mm -> $subject"
"$bin/hphantom" "$subject" --force --voxel "$voxel" --skin-facet 0.8 --summary "$out/hphantom.json"
python3 - "$out/hphantom.json" <<'PY'
import json, sys
f = json.load(open(sys.argv[1]))["figures"]
p = f["poses"]
print(f"   {len(p)} poses, p00 {p[0]['dims'][0]}x{p[0]['dims'][1]}x{p[0]['dims'][2]} voxels; "
      f"skin {f['skin_triangles']} triangles ({f['skin_crease_triangles']} on creases); "
      f"truth bones {f['truth_bone_triangles']} triangles")
print(f"   seeds: {100 * max(x['seed_fraction'] for x in p):.3f}% of voxels at most; "
      f"{f['seconds']:.0f} s")
PY
echo "   pictures: $subject/mri/p00.png (neutral) ... p11.png"
echo "== results in $out"
