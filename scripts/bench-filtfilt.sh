#!/usr/bin/env bash
# Order-4 zero-phase Butterworth (filtfilt) of 10 M samples, crossid's bench_filter beside
# scipy.signal.filtfilt on the same kind of signal, in one run (SciPy from Debian's
# python3-scipy; skipped when it is missing).
#   scripts/bench-filtfilt.sh     (installs SciPy and builds first)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=scripts/bench-common.sh
. scripts/bench-common.sh
bench_setup
build/tests/bench_filter --benchmark_filter='BM_FiltFilt/4/(1000000|10000000)' --benchmark_repetitions=3 \
  --benchmark_report_aggregates_only=true 2>/dev/null | grep -E "median|BM_"
if /usr/bin/python3 -c "import scipy" 2>/dev/null; then
  /usr/bin/python3 - <<'PY'
import time
import numpy as np
from scipy import signal
b, a = signal.butter(4, 5.0, fs=50.0)
for n in (1_000_000, 10_000_000):
    rng = np.random.default_rng(3)
    x = np.sin(0.01 * np.arange(n)) + 0.1 * rng.standard_normal(n)
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        signal.filtfilt(b, a, x)
        times.append(time.perf_counter() - t0)
    t = sorted(times)[1]
    print("scipy.signal.filtfilt order 4, %d samples: %.1f ms median of 3 (%.1f M samples/s)" % (n, 1e3 * t, n / t / 1e6))
PY
else
  echo "(python3-scipy missing: no SciPy comparison)"
fi
