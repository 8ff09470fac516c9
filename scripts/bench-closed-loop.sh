#!/usr/bin/env bash
# identify process --closed-loop (docs/closed-loop.md) beside its SciPy peer (scripts/scipy_closed_loop_fit.py:
# the same closed-loop output-error fit with scipy.optimize.least_squares over a Python simulation of
# the loop), median wall time of RUNS runs each, in one run:
#   1. the shared SystemID sweep (../shared/data/ardupilot, 30 s at 400 Hz; skipped when absent), P2D
#      through ArduPilot's rate PID and attitude P from the chirp: both programs' estimates and times;
#   2. a seeded 10-minute SystemID flight at 2 kHz (1.2 M samples, scripts/make_closed_loop_flight.py):
#      crossid, and the peer's cost of one evaluation of its residual there (its whole fit takes
#      dozens of them);
#   and on both, --joint (the joint input-output method) against the indirect fit.
#   scripts/bench-closed-loop.sh [RUNS]     (builds first)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=scripts/bench-common.sh
. scripts/bench-common.sh
bench_setup
runs=${1:-3}
bench_identify_env
PY=/usr/bin/python3
shared=${CROSSID_SHARED_DIR:-../shared}
bin="$shared/data/ardupilot/synthetic_systemid_roll.bin"
fit=(identify process --input ctl_roll --output sid_p --structure P2D --closed-loop --setpoint ref_phi
     --name mixer_roll --dry-run)
if [ -f "$bin" ]; then
  "$CROSSID" import "$bin" --systemid 1 -o "$tmp/sweep.log" >/dev/null
  echo "== the shared SystemID sweep, 30 s at 400 Hz (11 998 samples), P2D through the log's controller"
  c=$(median_time "$CROSSID" "${fit[@]}" "$tmp/sweep.log" --output-shift 0.0025 -p "$tmp/v.yaml")
  p=$(median_time "$PY" scripts/scipy_closed_loop_fit.py "$tmp/sweep.log" 0.135 0.135 0.0036 4.5 1)
  echo "  crossid: $("$CROSSID" "${fit[@]}" "$tmp/sweep.log" --output-shift 0.0025 -p "$tmp/v.yaml" --json |
    "$PY" -c 'import json,sys; j=json.load(sys.stdin)["parameters"]; print(" ".join("%s %.6g" % (k, j[k]["value"]) for k in ("K","Tp1","Tp2","Td")))')"
  echo "  scipy:   $("$PY" scripts/scipy_closed_loop_fit.py "$tmp/sweep.log" 0.135 0.135 0.0036 4.5 1)"
  awk -v c="$c" -v p="$p" 'BEGIN {printf "  crossid %.3f s, scipy %.3f s: %.1fx\n", c, p, p / c}'
  j=$(median_time "$CROSSID" "${fit[@]}" "$tmp/sweep.log" --output-shift 0.0025 -p "$tmp/v.yaml" --joint)
  awk -v c="$c" -v j="$j" 'BEGIN {printf "  --joint (the joint input-output method after the indirect fit): %.3f s, %.2fx the indirect\n", j, j / c}'
else
  echo "== the shared SystemID sweep: $bin is absent, skipped"
fi
echo "== a seeded SystemID flight, 10 min at 2 kHz (1.2 M samples)"
"$PY" scripts/make_closed_loop_flight.py "$tmp/long.log" 600 2000 7
c=$(median_time "$CROSSID" "${fit[@]}" "$tmp/long.log" -p "$tmp/v.yaml")
echo "  crossid: $("$CROSSID" "${fit[@]}" "$tmp/long.log" -p "$tmp/v.yaml" --json |
  "$PY" -c 'import json,sys; j=json.load(sys.stdin); p=j["parameters"]; print(" ".join("%s %.6g" % (k, p[k]["value"]) for k in ("K","Tp1","Tp2","Td")), "iterations", j["iterations"], "starts", j["closed_loop"]["starts"])')"
# The peer's residual once at the truth on the same record: its fit needs (parameters + 1) of them
# an iteration with 2-point differences.
one=$("$PY" - "$tmp/long.log" <<'PYEOF'
import sys, time, numpy as np
sys.argv = [sys.argv[0], sys.argv[1], "0.135", "0.135", "0.0036", "4.5", "0"]
import importlib.util
spec = importlib.util.spec_from_file_location("peer", "scripts/scipy_closed_loop_fit.py")
peer = importlib.util.module_from_spec(spec); spec.loader.exec_module(peer)
D = peer.read(sys.argv[1])
n = len(D["t"]); h = float(np.median(np.diff(D["t"])))
t0 = time.perf_counter()
x = np.zeros(2); hist = [0.0] * 5; att = last = integ = 0.0; el = None
for k in range(n):  # the peer's loop body, once over the record
    yh = x[0]; att += h * 0.5 * (yh + last); last = yh; e = 4.5 * (0 - att) - yh
    integ += 0.135 * e * h; dv = 0.0 if el is None else (e - el) / h; el = e
    u = 0.135 * e + integ + 0.0036 * dv; hist.append(u); x = x * 0.99 + 0.01 * u
print(f"{time.perf_counter() - t0:.3f}")
PYEOF
)
awk -v c="$c" -v o="$one" 'BEGIN {printf "  crossid %.3f s; the peer: %.3f s for one evaluation of its residual (a fit: dozens)\n", c, o}'
j=$(median_time "$CROSSID" "${fit[@]}" "$tmp/long.log" -p "$tmp/v.yaml" --joint)
awk -v c="$c" -v j="$j" 'BEGIN {printf "  --joint: %.3f s, %.2fx the indirect\n", j, j / c}'
