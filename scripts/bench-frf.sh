#!/usr/bin/env bash
# The frequency response of a 10-minute 2 kHz log (1.2 M samples): crossid frf, whole process
# (read, estimate, print), plain Welch (--window 4096) and composite, and the estimates alone
# (bench_filter), beside SciPy's H1 and coherence from scipy.signal.csd and welch on the same
# samples (their np.loadtxt timed apart) and its spectra of the composite's windows, in one run (SciPy from Debian's python3-scipy; skipped when it is missing).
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
echo "  crossid info (reads all 25 columns)     $(median_time build/apps/crossid/crossid info "$tmp/c.log") s"
echo "crossid's estimate alone (bench_filter, 1.2 M samples, median of $runs):"
build/tests/bench_filter --benchmark_filter='BM_FrequencyResponse' --benchmark_repetitions="$runs" \
  --benchmark_report_aggregates_only=true 2>/dev/null | awk '/_median/ {printf "  %-40s %s %s\n", ($1 ~ /\/0/ ? "plain Welch, 4096-sample Hann window" : "composite of 5 windows"), $2, $3}'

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
t0 = time.perf_counter()
d = np.loadtxt(path, comments="#", usecols=(cols.index("ua"), cols.index("p")))
load = time.perf_counter() - t0
u, y = d[:, 0], d[:, 1]
times = []
for _ in range(runs):
    t0 = time.perf_counter()
    f, pxx = signal.welch(u, 2000.0, nperseg=4096)
    _, pyy = signal.welch(y, 2000.0, nperseg=4096)
    _, pxy = signal.csd(u, y, 2000.0, nperseg=4096)
    h, coh = pxy / pxx, np.abs(pxy) ** 2 / (pxx * pyy)
    times.append(time.perf_counter() - t0)
est = sorted(times)[len(times) // 2]
# The composite's five windows as crossid chooses them (a fifth of the record down to 1/16 of
# that, each the largest 2^a 3^b 5^c at most its log-spaced length), 80 % overlap, with SciPy.
def smooth(n):
    best, p5 = 1, 1
    while p5 <= n:
        p3 = p5
        while p3 <= n:
            v = p3
            while v * 2 <= n:
                v *= 2
            best, p3 = max(best, v), p3 * 3
        p5 *= 5
    return best
wmax = len(u) // 5
wmin = max(32, wmax // 16)
sizes = [smooth(round(wmax * (wmin / wmax) ** (i / 4))) for i in range(5)]
ctimes = []
for _ in range(runs):
    t0 = time.perf_counter()
    for n in sizes:
        nov = int(0.8 * n)
        _, cxx = signal.welch(u, 2000.0, nperseg=n, noverlap=nov)
        _, cyy = signal.welch(y, 2000.0, nperseg=n, noverlap=nov)
        _, cxy = signal.csd(u, y, 2000.0, nperseg=n, noverlap=nov)
    ctimes.append(time.perf_counter() - t0)
print("scipy csd + 2 welch (H1, coherence), 4096-sample Hann, estimate alone: %.3f s median of %d" % (est, runs))
print("  and with its np.loadtxt of the two columns (once): %.3f s" % (load + est))
print("scipy the composite's 5 windows (%s samples, 80 %% overlap), spectra alone: %.3f s median of %d" % (
    ", ".join(str(n) for n in sizes), sorted(ctimes)[len(ctimes) // 2], runs))
PY
else
  echo "(python3-scipy missing: no SciPy comparison)"
fi
