#!/usr/bin/env bash
# Identification at the size of real rate-loop logs: a first-order rate fit (gyro cruise roll) of
# 1 and 10 minutes at 2 kHz (120 000 and 1.2 M samples), crossid's whole process (median wall time
# and peak memory) beside SciPy's lfilter + least_squares fit of the same model on the same log
# (fit time only: its np.loadtxt of the log is excluded), in one run. The hover model (second
# order + a delay searched over 0..0.5 s) on the 10-minute log is timed too.
#   scripts/bench-identify-scale.sh [RUNS]     (installs SciPy and GNU time and builds first)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=scripts/bench-common.sh
. scripts/bench-common.sh
bench_setup
runs=${1:-3}
CROSSID=build/apps/crossid/crossid
SYNTH=build/tests/make_synthetic_log
BENCH=build/tests/bench_identify
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cp data/vehicles/thesis.yaml "$tmp/v.yaml"

run() {  # median wall time and the largest peak RSS of RUNS runs of "$@"
  local times=() peak=0
  for _ in $(seq "$runs"); do
    /usr/bin/time -f "%e %M" -o "$tmp/time" "$@" >/dev/null 2>&1
    read -r t m < <(tail -1 "$tmp/time")
    times+=("$t")
    [ "$m" -gt "$peak" ] && peak=$m
  done
  echo "$(median "${times[@]}") s, peak $((peak / 1024)) MB"
}

for minutes in 1 10; do
  log="$tmp/cruise_${minutes}min.log"
  "$SYNTH" cruise-roll "$log" --rate 2000 --duration $((minutes * 60))
  size=$(stat -c %s "$log")
  echo "== gyro cruise roll, $minutes min at 2 kHz ($((minutes * 120000)) samples, log $((size / 1000000)) MB)"
  echo "  crossid identify (whole process: read, cut, fit)   $(run "$CROSSID" identify gyro --mode cruise --axis roll "$log" -p "$tmp/v.yaml" --dry-run)"
  # The fit alone, in process, on the same flight (bench_identify synthesises exactly this log's
  # samples), beside SciPy's fit alone: the median of RUNS runs of each, alternated.
  fits=() refs=()
  for _ in $(seq "$runs"); do
    fits+=("$("$BENCH" --benchmark_filter="BM_FitCruiseAtScale/$((minutes * 60))/0" --benchmark_format=csv 2>/dev/null |
      awk -F, 'END {print $3}')")
    if /usr/bin/python3 -c "import scipy" 2>/dev/null; then
      refs+=("$(/usr/bin/python3 scripts/scipy_reference_fit.py "$log" cruise-roll --lfilter | sed -n 's/.*: \([0-9.]*\) s,.*/\1/p')")
    fi
  done
  fit=$(median "${fits[@]}")
  echo "  crossid fit alone (bench_identify, streaming LM)   $fit ms"
  if [ ${#refs[@]} -gt 0 ]; then
    ref=$(median "${refs[@]}")
    echo "  scipy lfilter + least_squares fit alone            $ref s   -> crossid $(awk -v a="$ref" -v b="$fit" 'BEGIN {printf "%.1f", a * 1000 / b}')x faster"
  else
    echo "  (python3-scipy missing: no SciPy comparison)"
  fi
done
"$SYNTH" hover-roll "$tmp/hover.log" --rate 2000 --duration 600
echo "== gyro hover roll (2nd order, delay searched over 0..0.5 s = 1000 samples), 10 min at 2 kHz"
echo "  crossid identify (whole process)                   $(run "$CROSSID" identify gyro --mode hover --axis roll "$tmp/hover.log" -p "$tmp/v.yaml" --dry-run)"
echo "  crossid identify --max-delay 0.15                  $(run "$CROSSID" identify gyro --mode hover --axis roll "$tmp/hover.log" -p "$tmp/v.yaml" --dry-run --max-delay 0.15)"
echo "  crossid identify --tie-poles                       $(run "$CROSSID" identify gyro --mode hover --axis roll "$tmp/hover.log" -p "$tmp/v.yaml" --dry-run --tie-poles)"
