#!/usr/bin/env bash
# Whole-process identification speed on a 100 s, 50 Hz log (targets: first-order models under
# 0.1 s, the hover model with its delay under 0.3 s, and the first-order fit 30x faster than
# SciPy's whole process), and the same fits done with SciPy's least_squares, whole process and
# fit alone (needs Debian's python3-scipy; skipped when it is missing).
#   scripts/bench-identify.sh [RUNS]     (installs SciPy and builds first)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=scripts/bench-common.sh
. scripts/bench-common.sh
bench_setup
runs=${1:-7}
bench_identify_env
"$SYNTH" hover-roll "$tmp/hover.log"
"$SYNTH" cruise-roll "$tmp/cruise.log"
cp data/vehicles/thesis.yaml "$tmp/v.yaml"


cruise=$(median_time "$CROSSID" identify gyro --mode cruise --axis roll "$tmp/cruise.log" -p "$tmp/v.yaml" --dry-run)
hover=$(median_time "$CROSSID" identify gyro --mode hover --axis roll "$tmp/hover.log" -p "$tmp/v.yaml" --dry-run)
tied=$(median_time "$CROSSID" identify gyro --mode hover --axis roll --tie-poles "$tmp/hover.log" -p "$tmp/v.yaml" --dry-run)
echo "crossid identify, whole process, median of $runs runs (100 s at 50 Hz, 5001 samples):"
echo "  gyro cruise roll (1st order)              $cruise s"
echo "  gyro hover roll (2nd order + delay)       $hover s"
echo "  gyro hover roll, --tie-poles              $tied s"
if /usr/bin/python3 -c "import scipy" 2>/dev/null; then
  # Whole process beside whole process (the issue-13 target: 30x for the first-order fit).
  py_cruise=$(median_time /usr/bin/python3 scripts/scipy_reference_fit.py "$tmp/cruise.log" cruise-roll)
  py_hover=$(median_time /usr/bin/python3 scripts/scipy_reference_fit.py "$tmp/hover.log" hover-roll)
  ratio() { awk -v a="$1" -v b="$2" 'BEGIN {printf "%.1f", a / b}'; }
  echo "SciPy least_squares, whole process (python start, imports, np.loadtxt, fit), median of $runs runs:"
  echo "  gyro cruise roll (1st order)              $py_cruise s   -> crossid $(ratio "$py_cruise" "$cruise")x faster"
  echo "  gyro hover roll (2nd order + delay)       $py_hover s   -> crossid $(ratio "$py_hover" "$hover")x faster"
  echo "SciPy least_squares on the same logs (fit time only, imports and reading excluded):"
  /usr/bin/python3 scripts/scipy_reference_fit.py "$tmp/cruise.log" cruise-roll | sed 's/^/  /'
  /usr/bin/python3 scripts/scipy_reference_fit.py "$tmp/hover.log" hover-roll | sed 's/^/  /'
  [ "${WITH_SEARCH:-0}" = 1 ] && /usr/bin/python3 scripts/scipy_reference_fit.py "$tmp/hover.log" hover-roll --delay-search | sed 's/^/  (delay search) /'
else
  echo "(python3-scipy missing: no SciPy comparison)"
fi
