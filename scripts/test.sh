#!/usr/bin/env bash
# Run the whole mrihand test suite (GoogleTest unit tests and command-line tests under
# ctest), after setting up and building what is missing.  Usage: scripts/test.sh [ctest args]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${HAND_BUILD_DIR:-$here/build}"
"$here/scripts/setup.sh" "$build"
cd "$build"
ctest --output-on-failure -j "${HAND_TEST_JOBS:-2}" "$@"
