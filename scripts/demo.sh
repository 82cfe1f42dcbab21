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

# Each stage below runs when its tool exists in this checkout.
if [ ! -x "$bin/hphantom" ]; then
  echo "-- the pipeline starts with hphantom (the synthetic sample subject), not built yet:"
  echo "   this checkout has the foundation only (formats, hinfo, skeleton)."
fi
echo "== results in $out"
