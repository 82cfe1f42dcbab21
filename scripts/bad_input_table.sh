#!/usr/bin/env bash
# The README's bad-input table: runs every case of tests/bad_input/catalogue.sh and prints one
# Markdown row per case (its name, tool, what is wrong, exit code, the message the user sees).
#   scripts/bad_input_table.sh [BUILD_DIR]   (needs the phantom fixture: ctest -R fixture.phantom$)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="$(cd "${1:-$here/build}" && pwd)"
export HAND_FIXTURE_SUBJECT="${HAND_FIXTURE_SUBJECT:-$build/tests/fixture/subject}" HAND_SHARE="$here/share"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
python3 - "$here/tests/bad_input/catalogue.sh" "$build/bin" "$work" "$here" "$HAND_FIXTURE_SUBJECT" <<'PY'
import re, subprocess, sys
script, bin_dir, work, src, subject = sys.argv[1:6]
text = open(script).read()
print("| case | tool | bad input | exit | message |\n|---|---|---|---|---|")
for name, tool, what in re.findall(r"^case_([a-z0-9_]+)\(\) \{\n  #: ([^|]+)\| (.*)$", text, re.M):
    body = text[text.index(f"case_{name}() {{"):]
    body = body[:body.index("\n}\n")]
    m = re.search(r'bad (\d) "', body)
    r = subprocess.run(["bash", script, name, bin_dir, f"{work}/{name}", src], capture_output=True, text=True)
    lines = [l for l in r.stdout.splitlines() if l.startswith(("error:", "warning:"))]
    msg = (lines[0] if lines else "(none)").replace(f"{work}/{name}/", "").replace(subject + "/", "SUBJECT/")
    msg = msg if len(msg) <= 150 else msg[:147] + "..."
    code = m.group(1) if m else "2"
    state = "" if r.returncode == 0 else (" (skipped)" if r.returncode == 77 else " (FAILS)")
    print(f"| `{name}`{state} | {tool.strip()} | {what.strip()} | {code} | `{msg}` |")
PY
