#!/usr/bin/env bash
# Identification at the size of real rate-loop logs: a first-order rate fit (gyro cruise roll) of
# 1 and 10 minutes at 2 kHz (120 000 and 1.2 M samples), crossid's whole process (median wall time
# and peak memory) beside SciPy's lfilter + least_squares fit of the same model on the same log
# (fit time only: its np.loadtxt of the log is excluded), and both with the verdict's residual
# tests (crossid's fit includes them; SciPy's written with scipy.signal / linalg / stats), in one
# run. The hover model (second
# order + a delay searched over 0..0.5 s) on the 10-minute log is timed too.
#   scripts/bench-identify-scale.sh [RUNS]     (installs SciPy and GNU time and builds first)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=scripts/bench-common.sh
. scripts/bench-common.sh
bench_setup
runs=${1:-3}
bench_identify_env
BENCH=build/tests/bench_identify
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
  # The fit with its verdict, in process, on the same flight (bench_identify synthesises exactly
  # this log's samples), beside SciPy's fit and the same residual tests written with SciPy: the
  # median of RUNS runs of each, alternated. The residual tests alone too (BM_ResidualTests is the
  # 10-minute flight).
  fits=() refs=() vrefs=() tests=() trefs=()
  for _ in $(seq "$runs"); do
    fits+=("$("$BENCH" --benchmark_filter="BM_FitCruiseAtScale/$((minutes * 60))/0" --benchmark_format=csv 2>/dev/null |
      awk -F, 'END {print $3}')")
    [ "$minutes" = 10 ] && tests+=("$("$BENCH" --benchmark_filter="BM_ResidualTests/0" --benchmark_format=csv 2>/dev/null |
      awk -F, 'END {print $3}')")
    if /usr/bin/python3 -c "import scipy" 2>/dev/null; then
      out=$(/usr/bin/python3 scripts/scipy_reference_fit.py "$log" cruise-roll --lfilter --verdict)
      refs+=("$(echo "$out" | sed -n 's/^scipy lfilter.*: \([0-9.]*\) s,.*/\1/p')")
      vrefs+=("$(echo "$out" | sed -n 's/.*fit + verdict \([0-9.]*\) s.*/\1/p')")
      trefs+=("$(echo "$out" | sed -n 's/^scipy verdict[^:]*: \([0-9.]*\) s,.*/\1/p')")
    fi
  done
  fit=$(median "${fits[@]}")
  echo "  crossid fit + verdict (bench_identify)            $fit ms"
  if [ ${#refs[@]} -gt 0 ]; then
    ref=$(median "${refs[@]}") vref=$(median "${vrefs[@]}")
    echo "  scipy lfilter + least_squares fit alone            $ref s   -> crossid with its verdict $(awk -v a="$ref" -v b="$fit" 'BEGIN {printf "%.1f", a * 1000 / b}')x faster"
    echo "  scipy fit + the same residual tests                $vref s   -> crossid $(awk -v a="$vref" -v b="$fit" 'BEGIN {printf "%.1f", a * 1000 / b}')x faster"
    if [ "$minutes" = 10 ]; then
      t=$(median "${tests[@]}") tref=$(median "${trefs[@]}")
      echo "  residual tests alone: crossid $t ms, scipy $tref s -> $(awk -v a="$tref" -v b="$t" 'BEGIN {printf "%.1f", a * 1000 / b}')x"
    fi
  else
    echo "  (python3-scipy missing: no SciPy comparison)"
  fi
done
"$SYNTH" hover-roll "$tmp/hover.log" --rate 2000 --duration 600
echo "== gyro hover roll (2nd order, delay searched over 0..0.5 s = 1000 samples), 10 min at 2 kHz"
echo "  crossid identify (whole process)                   $(run "$CROSSID" identify gyro --mode hover --axis roll "$tmp/hover.log" -p "$tmp/v.yaml" --dry-run)"
echo "  crossid identify --max-delay 0.15                  $(run "$CROSSID" identify gyro --mode hover --axis roll "$tmp/hover.log" -p "$tmp/v.yaml" --dry-run --max-delay 0.15)"
echo "  crossid identify --tie-poles                       $(run "$CROSSID" identify gyro --mode hover --axis roll "$tmp/hover.log" -p "$tmp/v.yaml" --dry-run --tie-poles)"
