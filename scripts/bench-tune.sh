#!/usr/bin/env bash
# crossid tune (docs/tune.md) beside its SciPy peer (scripts/scipy_tune.py: the same robust design of
# chapter 4's roll PID, scipy.optimize.minimize SLSQP over the same loop, corners and targets), median
# wall time of RUNS runs each, in one run:
#   1. one loop: crossid tune --axis roll (design, 200 Monte Carlo draws, no flight) and the peer, with
#      both designs' gains;
#   2. the design alone per loop (build/tests/bench_tune: roll, the y position loop, ArduPilot's rate
#      PID around a P2D with 16 corners);
#   3. the whole autopilot (five loops, each flown in the flight core, the hold before and after);
#   4. ArduPilot's rate PID on the shared SystemID sweep (../shared/data/ardupilot; skipped when absent).
#   scripts/bench-tune.sh [RUNS]     (builds first)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=scripts/bench-common.sh
. scripts/bench-common.sh
bench_setup
runs=${1:-3}
bench_identify_env
PY=/usr/bin/python3
shared=${CROSSID_SHARED_DIR:-../shared}
# The thesis vehicle with the campaign's uncertainty on its cruise roll model.
sed 's/roll_rate:  {K: -2.3167, tau: 0.033855}/roll_rate:  {K: -2.32, tau: 0.0329, delay: 0.0009, std: {K: 0.0062, tau: 0.00086, delay: 0.00073}}/' \
  data/vehicles/thesis.yaml > "$tmp/v.yaml"
echo "== one loop, roll (the estimate and 8 corners at 3 sd; crossid also draws 200 Monte Carlo samples)"
c=$(median_time "$CROSSID" tune -p "$tmp/v.yaml" --axis roll --no-verify --dry-run)
p=$(median_time "$PY" scripts/scipy_tune.py -2.32 0.0329 0.0009 0.0062 0.00086 0.00073)
echo "  crossid: $("$CROSSID" tune -p "$tmp/v.yaml" --axis roll --no-verify --dry-run --json |
  "$PY" -c 'import json,sys; l=json.load(sys.stdin)["loops"][0]; g=l["gains"]; print("kp %.6g kd %.6g ki %.6g crossover %.4g Hz" % (g["kp"], g["kd"], g["ki"], l["after"]["crossover_hz"]))')"
echo "  scipy:   $("$PY" scripts/scipy_tune.py -2.32 0.0329 0.0009 0.0062 0.00086 0.00073 |
  awk '{printf "kp %s kd %s ki %s crossover %s Hz", $1, $2, $3, $4}')"
awk -v c="$c" -v p="$p" 'BEGIN {printf "  crossid %.3f s (the whole command), scipy %.3f s: %.1fx\n", c, p, p / c}'
echo "== the design alone (Google Benchmark)"
build/tests/bench_tune --benchmark_repetitions="$runs" --benchmark_report_aggregates_only=true 2>/dev/null |
  awk '/_median/ {print "  " $1, $2, $3}'
echo "== the whole autopilot: five loops designed, each flown in the flight core, the hold in wind"
a=$(median_time "$CROSSID" tune -p "$tmp/v.yaml" --loop all --dry-run)
echo "  crossid tune --loop all: $a s"
bin="$shared/data/ardupilot/synthetic_systemid_roll.bin"
if [ -f "$bin" ]; then
  "$CROSSID" import "$bin" --systemid 1 -o "$tmp/sweep.log" >/dev/null
  "$CROSSID" identify process "$tmp/sweep.log" --input ctl_roll --output sid_p --structure P2D --output-shift 0.0025 \
    --closed-loop --setpoint ref_phi --name roll_cl -p "$tmp/q.yaml" >/dev/null
  r=$(median_time "$CROSSID" tune -p "$tmp/q.yaml" --loop rate --process roll_cl --like "$tmp/sweep.log" --setpoint ref_phi --dry-run)
  echo "== ArduPilot's rate PID on the shared SystemID sweep (P2D, 16 corners, read back through AC_PID): $r s"
else
  echo "== the shared SystemID sweep: $bin is absent, skipped"
fi
