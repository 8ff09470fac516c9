#!/usr/bin/env bash
# Identification at the size of real rate-loop logs: a first-order rate fit (gyro cruise roll) of
# 1 and 10 minutes at 2 kHz (120 000 and 1.2 M samples), crossid's whole process (median wall time
# and peak memory) beside SciPy's lfilter + least_squares fit of the same model on the same log
# (fit time only: its np.loadtxt of the log is excluded), in one run. The hover model (second
# order + a delay searched over 0..0.5 s) on the 10-minute log is timed too.
#   scripts/bench-identify-scale.sh [RUNS]     (build first: scripts/setup.sh; needs GNU time)
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-3}
CROSSID=build/apps/crossid/crossid
SYNTH=build/tests/make_synthetic_log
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
  local med
  med=$(printf '%s\n' "${times[@]}" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}')
  echo "$med s, peak $((peak / 1024)) MB"
}

for minutes in 1 10; do
  log="$tmp/cruise_${minutes}min.log"
  "$SYNTH" cruise-roll "$log" --rate 2000 --duration $((minutes * 60))
  size=$(stat -c %s "$log")
  echo "== gyro cruise roll, $minutes min at 2 kHz ($((minutes * 120000)) samples, log $((size / 1000000)) MB)"
  echo "  crossid identify (whole process: read, cut, fit)   $(run "$CROSSID" identify gyro --mode cruise --axis roll "$log" -p "$tmp/v.yaml" --dry-run)"
  if /usr/bin/python3 -c "import scipy" 2>/dev/null; then
    echo "  $(/usr/bin/python3 scripts/scipy_reference_fit.py "$log" cruise-roll --lfilter)"
  else
    echo "  (python3-scipy missing: no SciPy comparison)"
  fi
done
"$SYNTH" hover-roll "$tmp/hover.log" --rate 2000 --duration 600
echo "== gyro hover roll (2nd order, delay searched over 0..0.5 s = 1000 samples), 10 min at 2 kHz"
echo "  crossid identify (whole process)                   $(run "$CROSSID" identify gyro --mode hover --axis roll "$tmp/hover.log" -p "$tmp/v.yaml" --dry-run)"
echo "  crossid identify --max-delay 0.15                  $(run "$CROSSID" identify gyro --mode hover --axis roll "$tmp/hover.log" -p "$tmp/v.yaml" --dry-run --max-delay 0.15)"
echo "  crossid identify --tie-poles                       $(run "$CROSSID" identify gyro --mode hover --axis roll "$tmp/hover.log" -p "$tmp/v.yaml" --dry-run --tie-poles)"
