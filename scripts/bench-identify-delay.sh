#!/usr/bin/env bash
# A rate model with a delay that falls between samples, at the size of real logs: seeded 1- and
# 10-minute 2 kHz cruise-roll flights (first order, K and tau of Table 3.7, the rate 4.37 ms behind
# the stick, white noise 0.03 rad/s), `crossid identify gyro --mode cruise --delay --max-delay 0.005`
# as a whole process (reading the log included: median wall time of RUNS runs, and its iteration
# count), beside SciPy's least_squares on the same model with the delay as a parameter (lfilter on
# the input interpolated at t - delay; its np.loadtxt of the log excluded), in one run.
#   scripts/bench-identify-delay.sh [RUNS]     (installs SciPy and builds first)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=scripts/bench-common.sh
. scripts/bench-common.sh
bench_setup
runs=${1:-3}
bench_identify_env
cp data/vehicles/thesis.yaml "$tmp/v.yaml"
for minutes in 1 10; do
  log="$tmp/cruise_${minutes}min.log"
  "$SYNTH" cruise-roll "$log" --rate 2000 --duration $((minutes * 60)) --delay 0.00437 --seed 5
  echo "== gyro cruise roll with a 4.37 ms delay, $minutes min at 2 kHz ($((minutes * 120000)) samples)"
  args=(identify gyro --mode cruise --axis roll --delay --max-delay 0.005 "$log" -p "$tmp/v.yaml" --dry-run)
  its=$("$CROSSID" "${args[@]}" 2>/dev/null | sed -n 's/.* \([0-9]*\) iterations$/\1/p')
  wall=$(median_time "$CROSSID" "${args[@]}")
  echo "  crossid identify --delay (whole process)   $wall s, $its iterations"
  if /usr/bin/python3 -c "import scipy" 2>/dev/null; then
    refs=()
    for _ in $(seq "$runs"); do
      out=$(/usr/bin/python3 scripts/scipy_reference_fit.py "$log" cruise-roll --lfilter-delay 0.005)
      refs+=("$(echo "$out" | sed -n 's/^scipy lfilter.*: \([0-9.]*\) s,.*/\1/p')")
    done
    echo "  SciPy least_squares, delay a parameter       $(median "${refs[@]}") s (fit only), $(echo "$out" | sed 's/.*s, //')"
    awk -v a="$wall" -v b="$(median "${refs[@]}")" 'BEGIN {printf "  ratio SciPy / crossid                        %.1fx\n", b / a}'
  fi
done
