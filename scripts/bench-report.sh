#!/usr/bin/env bash
# The interactive reports at the size of real logs: a seeded 10-minute 2 kHz cruise-roll flight
# (1.2 M samples). `crossid validate --no-full-model` with and without `--report` (the report's own
# cost, and its size), and `crossid view` of the log's first 16 channels beside its peer, the same
# channels over time and their Welch spectra drawn by matplotlib (scripts/matplotlib_view.py, a
# static PNG), whole process, median wall time of RUNS runs in the same run.
#   scripts/bench-report.sh [RUNS]     (builds first)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=scripts/bench-common.sh
. scripts/bench-common.sh
EXTRA_PACKAGES="python3-matplotlib" bench_setup
runs=${1:-3}
bench_identify_env
bench_validation_flight
echo "== 10 min at 2 kHz (1.2 M samples, 24 channels), median of $runs runs"
plain=$(median_time "$CROSSID" validate -p "$tmp/v.yaml" "$log" --no-full-model --model gyro-cruise-roll)
report=$(median_time "$CROSSID" validate -p "$tmp/v.yaml" "$log" --no-full-model --model gyro-cruise-roll \
  --report "$tmp/report")
echo "  validate:           $plain s"
echo "  validate --report:  $report s (index.html $(stat -c %s "$tmp/report/index.html") bytes, figures/ $(du -sb "$tmp/report/figures" | cut -f1) bytes)"
view=$(median_time "$CROSSID" view "$log" -o "$tmp/view")
peer=$(median_time /usr/bin/python3 scripts/matplotlib_view.py "$log" "$tmp/peer.png")
echo "  crossid view (16 channels, interactive): $view s (index.html $(stat -c %s "$tmp/view/index.html") bytes)"
echo "  matplotlib, the same 16 channels and spectra to a PNG: $peer s"
awk -v a="$view" -v b="$peer" 'BEGIN {printf "  crossid view is %.1fx faster\n", b / a}'
