# Every tool: --help, --version, a bad option, --summary.
source "$(dirname "$0")/common.sh"
tools=$(ls "$BIN")
[ -n "$tools" ] || fail "no tools in $BIN"
for t in $tools; do
  expect 0 "Usage" -- "$BIN/$t" --help
  expect 0 "(mrihand)" -- "$BIN/$t" --version
  expect 1 "" -- "$BIN/$t" --no-such-option
done
expect 0 "" -- "$BIN/hinfo" --quiet --summary s.json "$SRC/share/skeleton.json"
valid_json s.json
python3 - s.json <<'PY' || fail "summary lacks tool/status/seconds"
import json, sys
s = json.load(open(sys.argv[1]))
assert s["tool"] == "hinfo" and s["status"] == "ok" and s["exit_code"] == 0
assert s["seconds"] >= 0 and s["figures"]["files"] == 1
PY
finish
