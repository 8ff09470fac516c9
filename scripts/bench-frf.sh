#!/usr/bin/env bash
# The frequency response of a 10-minute 2 kHz log (1.2 M samples): crossid frf, whole process
# (read, estimate, print), plain Welch (--window 4096) and composite, beside SciPy's H1 and
# coherence from scipy.signal.csd and welch on the same samples (their np.loadtxt excluded), in
# one run (SciPy from Debian's python3-scipy; skipped when it is missing).
#   scripts/bench-frf.sh [RUNS]     (installs SciPy and builds first)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=scripts/bench-common.sh
. scripts/bench-common.sh
bench_setup
runs=${1:-3}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
build/tests/make_synthetic_log cruise-roll "$tmp/c.log" --rate 2000 --duration 600
echo "crossid frf, whole process, median of $runs (1.2 M samples, 164 MB log):"
echo "  plain Welch, 4096-sample Hann window    $(median_time build/apps/crossid/crossid frf "$tmp/c.log" --input ua --output p --window 4096 --json) s"
echo "  composite of 5 windows                  $(median_time build/apps/crossid/crossid frf "$tmp/c.log" --input ua --output p --json) s"
echo "  crossid info (the read alone)           $(median_time build/apps/crossid/crossid info "$tmp/c.log") s"
if /usr/bin/python3 -c "import scipy" 2>/dev/null; then
  /usr/bin/python3 - "$tmp/c.log" "$runs" <<'PY'
import sys, time
import numpy as np
from scipy import signal
path, runs = sys.argv[1], int(sys.argv[2])
cols = None
for line in open(path):
    if line.startswith("# columns:"):
        cols = line.split(":", 1)[1].split()
        break
d = np.loadtxt(path, comments="#", usecols=(cols.index("ua"), cols.index("p")))
u, y = d[:, 0], d[:, 1]
times = []
for _ in range(runs):
    t0 = time.perf_counter()
    f, pxx = signal.welch(u, 2000.0, nperseg=4096)
    _, pyy = signal.welch(y, 2000.0, nperseg=4096)
    _, pxy = signal.csd(u, y, 2000.0, nperseg=4096)
    h, coh = pxy / pxx, np.abs(pxy) ** 2 / (pxx * pyy)
    times.append(time.perf_counter() - t0)
print("scipy csd + 2 welch (H1, coherence), 4096-sample Hann, estimate alone: %.3f s median of %d" % (sorted(times)[len(times) // 2], runs))
PY
else
  echo "(python3-scipy missing: no SciPy comparison)"
fi
