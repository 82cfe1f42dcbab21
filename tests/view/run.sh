#!/usr/bin/env bash
# Runs a test program that renders: on the X display when one opens, else under xvfb-run;
# exit 77 (ctest: skipped) when neither is there.
if [ -n "${DISPLAY:-}" ] && command -v xdpyinfo > /dev/null && xdpyinfo > /dev/null 2>&1; then exec "$@"; fi
if ! command -v xvfb-run > /dev/null; then
  echo "skipped: no X display and no xvfb-run (install xvfb: scripts/setup.sh)"
  exit 77
fi
exec xvfb-run -a -s "-screen 0 1280x1024x24 -noreset" "$@"
