#!/usr/bin/env bash
# Set up mrihand on Debian 12: install the Debian packages that are missing, then configure
# and build (Release, Ninja) into build/. Idempotent: a second run installs nothing and the
# build is a no-op.  Usage: scripts/setup.sh [BUILD_DIR]   (env HAND_BUILD_TYPE=Debug etc.)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${1:-$here/build}"

packages=(
  build-essential cmake ninja-build pkg-config git zlib1g-dev
  libcgal-dev libtet1.5-dev libvtk9-dev libceres-dev libopenmesh-dev libeigen3-dev
  libflann-dev libopenimageio-dev openimageio-tools libsuitesparse-dev libtbb-dev
  libcli11-dev nlohmann-json3-dev libgtest-dev libnifti2-dev
  libopenblas0-pthread  # CHOLMOD through the libblas.so.3 alternative: 2x faster than ATLAS
  python3  # the command-line tests write corrupt fixtures and check JSON with it
  xvfb xauth  # hview renders offscreen with VTK, which needs an X display: xvfb-run gives one
)

# Optional: Debian's Slurm, for cli.pipeline_slurm (which starts its own single-node cluster and
# skips without it). Never a reason for the set-up to fail: when it cannot be installed (no
# network, no root) setup says so, notes it in BUILD_DIR, and does not try again until that note
# is removed. HAND_NO_SLURM=1: not at all.
optional=(slurmctld slurmd slurm-client)

# missing PACKAGE...: those not installed.
missing() {
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || echo "$p"
  done
}
sudo=""
[ "$(id -u)" = 0 ] || sudo=sudo
updated=0
# apt_install PACKAGE...: apt-get install (after one apt-get update).
apt_install() {
  echo "setup: installing $*"
  [ -z "$sudo" ] || command -v sudo >/dev/null || { echo "setup: need root (or sudo) to install packages" >&2; return 1; }
  export DEBIAN_FRONTEND=noninteractive
  [ "$updated" = 1 ] || { $sudo apt-get update -qq && updated=1; } || return 1
  $sudo apt-get install -y --no-install-recommends "$@"
}

mapfile -t need < <(missing "${packages[@]}")
[ ${#need[@]} -eq 0 ] || apt_install "${need[@]}"
mkdir -p "$build"
mapfile -t need < <(missing "${optional[@]}")
if [ ${#need[@]} -gt 0 ] && [ -z "${HAND_NO_SLURM:-}" ] && [ ! -e "$build/.slurm-not-installed" ]; then
  if ! apt_install "${need[@]}"; then
    echo "setup: could not install ${need[*]} (optional: only the Slurm test needs them, and skips;" \
      "remove $build/.slurm-not-installed to try again)" >&2
    touch "$build/.slurm-not-installed"
  fi
fi

# One build at a time in a build folder (test.sh, demo.sh and bench.sh may run together).
exec 9> "$build/.setup.lock"
flock 9
if [ ! -f "$build/build.ninja" ]; then
  launcher=()
  # ccache, where the machine has it (not installed by this script), for rebuilds in new clones.
  if command -v ccache > /dev/null && [ -z "${HAND_NO_CCACHE:-}" ]; then
    launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  fi
  cmake -S "$here" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE="${HAND_BUILD_TYPE:-Release}" "${launcher[@]}"
fi
# Two compile jobs at most: CGAL translation units need over 1 GB each.
ninja -C "$build" -j "${HAND_JOBS:-2}"
flock -u 9
echo "setup: tools are in $build/bin"
