#!/usr/bin/env bash
# A Betaflight blackbox log into a crossid log: crossid's native decoder (crossid import FILE.bbl)
# beside the route it replaces, Betaflight's blackbox_decode to CSV and then crossid import of that
# CSV, on the shared real logs, in one run (median wall time of RUNS runs each). blackbox_decode is
# the peer: give its path in BLACKBOX_DECODE or have it on PATH (betaflight/blackbox-tools, built
# with `make obj/blackbox_decode`; GPL, not part of crossid); without it only crossid is timed.
#   scripts/bench-import-blackbox.sh [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=scripts/bench-common.sh
. scripts/bench-common.sh
runs=${1:-5}
CROSSID=build/apps/crossid/crossid
[ -x "$CROSSID" ] || { echo "build crossid first (scripts/test.sh or cmake --build build)" >&2; exit 1; }
DECODE=${BLACKBOX_DECODE:-$(command -v blackbox_decode || true)}
real=../shared/data/real
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
printf '%-28s %8s %10s %12s %14s %8s\n' "log" "MB" "crossid s" "decode s" "decode+import" "ratio"
for spec in "ilya-epifanov-fc-blackbox/src/test-data/btfl_002.bbl 1" "gimbal-ghost/test/btfl_001.bbl 3" \
  "ilya-epifanov-fc-blackbox/src/test-data/LOG00037.BFL 1"; do
  set -- $spec
  f=$real/$1
  [ -f "$f" ] || { echo "$f is absent: skipped" >&2; continue; }
  mb=$(awk -v b="$(stat -c %s "$f")" 'BEGIN {printf "%.2f", b / 1e6}')
  native=$(median_time "$CROSSID" import "$f" --log "$2" -o "$tmp/native.log")
  if [ -n "$DECODE" ]; then
    cp "$f" "$tmp/in.bbl"
    decode=$(median_time "$DECODE" --index "$2" "$tmp/in.bbl")
    csv=$(ls "$tmp"/in.*.csv | grep -v gps | head -1)
    import=$(median_time "$CROSSID" import "$csv" -o "$tmp/route.log")
    both=$(awk -v a="$decode" -v b="$import" 'BEGIN {printf "%.3f", a + b}')
    ratio=$(awk -v a="$both" -v b="$native" 'BEGIN {printf "%.1fx", a / b}')
    rm -f "$tmp"/in.*.csv "$tmp"/in.*.event
  else
    decode=-; both=-; ratio=-
  fi
  printf '%-28s %8s %10s %12s %14s %8s\n' "$(basename "$f") log $2" "$mb" "$native" "$decode" "$both" "$ratio"
done
