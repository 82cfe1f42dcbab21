# Shared helpers for the command-line tests: sourced by tests/cli/*.sh, which ctest runs as
#   bash tests/cli/NAME.sh BIN_DIR WORK_DIR SOURCE_DIR
set -uo pipefail
BIN="$1"
WORK="$2"
SRC="$3"
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK" || exit 1
FAILED=0
CHECKS=0

fail() { echo "FAIL: $*"; FAILED=$((FAILED + 1)); }

# expect CODE NEEDLE -- command...: exit code must be CODE and stdout+stderr contain NEEDLE.
expect() {
  local code="$1" needle="$2"
  shift 3
  CHECKS=$((CHECKS + 1))
  local out rc
  out="$("$@" 2>&1)"
  rc=$?
  if [ "$rc" != "$code" ]; then
    fail "'$*' exited $rc, expected $code. Output:"
    echo "$out" | head -20
  elif [ -n "$needle" ] && ! grep -qF -- "$needle" <<<"$out"; then
    fail "'$*' output lacks '$needle'. Output:"
    echo "$out" | head -20
  fi
}

# valid_json FILE: python3 parses it.
valid_json() {
  CHECKS=$((CHECKS + 1))
  python3 -c 'import json,sys; json.load(open(sys.argv[1]))' "$1" 2>/dev/null || fail "$1 is not valid JSON"
}

# absent PATH...: no such file (and no staged temporary next to it).
absent() {
  for p in "$@"; do
    CHECKS=$((CHECKS + 1))
    [ -e "$p" ] && fail "$p exists but should not"
    ls -a "$(dirname "$p")" 2>/dev/null | grep -q '^\.tmp-' && fail "staged temporary left in $(dirname "$p")"
  done
  return 0
}

# pip_flexion SKELETON CSV FRAMES STEP: an animation of FRAMES frames at 25 fps, the PIP joints
# flexed by STEP degrees a frame, every other DOF of the skeleton at 0.
pip_flexion() {
  python3 - "$@" <<'PY'
import json, os, sys
skeleton, path, frames, step = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
dofs = [d for j in json.load(open(skeleton))["joints"] for d in j.get("dof_names", [])]
os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
with open(path, "w") as out:
    out.write("time," + ",".join(dofs) + "\n")
    for f in range(frames):
        out.write(",".join([str(0.04 * f)] + [str(step * f if d.startswith("pip") else 0.0) for d in dofs]) + "\n")
PY
}

# coarse_fixture_tets OUT: htet of the phantom fixture (truth bones and rig) at coarse settings,
# about 40k tets (the default mesh is 150k), into OUT; sets S, R and K to the fixture subject,
# its truth rig and its skeleton.
coarse_fixture_tets() {
  S="${HAND_FIXTURE_SUBJECT:?the phantom fixture subject}"
  R="$S/truth/rig.json"
  K="$S/skeleton.json"
  expect 0 "tets" -- "$BIN/htet" --skin "$S/skin/neutral.ply" --bones "$S/truth/bones/p00/full" --rig "$R" \
    --skeleton "$K" --out "$1" --coarse 5 --crease 2 --bone-size 4
}

finish() {
  echo "$CHECKS checks, $FAILED failed"
  [ "$FAILED" = 0 ]
  exit $?
}
