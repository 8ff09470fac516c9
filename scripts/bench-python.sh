#!/usr/bin/env bash
# The Python module at the sizes users have, beside the peers in one run (median of RUNS each):
#   - a 10-minute 2 kHz crossid log (1.2 M samples x 25 columns, 164 MB) into NumPy: crossid.read_log
#     against np.loadtxt and pandas.read_csv (C engine), each as a competent user writes it;
#   - a ULog: crossid.read_ulog against pyulog 1.2.3's ULog (../shared/tools; the shared 3 MB 1 kHz
#     flight and the bundled small log), every topic;
#   - identifying from arrays in memory: identify on the 1.2 M-sample dataset (25 channels) against
#     the same fit on a dataset of only the channels it reads, and the memory the call adds (peak
#     RSS) against the dataset's own size: a copy of the whole dataset would show in both.
#   scripts/bench-python.sh [RUNS]     (installs what is missing and builds first)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=scripts/bench-common.sh
. scripts/bench-common.sh
EXTRA_PACKAGES="python3-pandas ${EXTRA_PACKAGES:-}" bench_setup
runs=${1:-3}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
build/tests/make_synthetic_log cruise-roll "$tmp/c.log" --rate 2000 --duration 600 --seed 5
PYTHONPATH=build/python${PYTHONPATH:+:$PYTHONPATH} /usr/bin/python3 - "$tmp/c.log" "$runs" "${CROSSID_SHARED_DIR:-../shared}" <<'PY'
import os, statistics, sys, time
import numpy as np
import crossid

path, runs, shared = sys.argv[1], int(sys.argv[2]), sys.argv[3]

def median_time(f):
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)

size_mb = os.path.getsize(path) / 1e6
print(f"10-minute 2 kHz log ({size_mb:.0f} MB, 1.2 M samples x 25 columns) into NumPy, median of {runs}:")
t_cx = median_time(lambda: crossid.read_log(path).to_numpy())
t_cx_views = median_time(lambda: crossid.read_log(path))
t_np = median_time(lambda: np.loadtxt(path, comments="#"))
import pandas as pd
t_pd = median_time(lambda: pd.read_csv(path, sep=" ", comment="#", header=None, engine="c").to_numpy())
print(f"  crossid.read_log (channels as views)      {t_cx_views:7.3f} s")
print(f"  crossid.read_log + to_numpy (one 2-D copy){t_cx:7.3f} s")
print(f"  np.loadtxt                                {t_np:7.3f} s   crossid x{t_np / t_cx_views:.1f} faster")
print(f"  pandas.read_csv (C engine) + to_numpy     {t_pd:7.3f} s   crossid x{t_pd / t_cx_views:.1f} faster")
a, b = crossid.read_log(path).to_numpy(), np.loadtxt(path, comments="#")
print(f"  the same numbers: {np.array_equal(a, b)}")

sys.path.insert(0, os.path.join(shared, "tools", "pyulog-1.2.3"))
try:
    from pyulog import ULog
except ImportError:
    ULog = None
ulogs = [os.path.join(shared, "data/real/kd0aij-impulse-response/sample_ulogs/1KHz/S250/flight3/log1.ulg"),
         "data/real/sample_log_small.ulg"]
for u in ulogs:
    if not os.path.exists(u) or ULog is None:
        print(f"ULog {u}: skipped (../shared or pyulog absent)")
        continue
    t_c = median_time(lambda: crossid.read_ulog(u))
    t_p = median_time(lambda: ULog(u))
    print(f"ULog {os.path.basename(u)} ({os.path.getsize(u) / 1e6:.1f} MB), every topic, median of {runs}:")
    print(f"  crossid.read_ulog {t_c:7.3f} s   pyulog.ULog {t_p:7.3f} s   crossid x{t_p / t_c:.1f} faster")

full = crossid.read_log(path)
# The channels identify gyro reads of a log (lib/fit/experiments.cc ChannelsRead): ua, p, the motors.
read = [c for c in ("ua", "p", "mode", "m1", "m2", "m3", "m4") if c in full]
few = crossid.Dataset.from_arrays(full.t, {c: full[c] for c in read}, full.metadata, path)
# A user's own arrays (NumPy's, as np.loadtxt or pandas would leave them): shared, not copied.
mine = {c: np.array(full[c]) for c in read}
arrays = crossid.Dataset.from_arrays(np.array(full.t), mine, full.metadata, path)
kw = dict(mode="cruise", axis="roll", delay=True)
crossid.identify("gyro", few, **kw)  # warm
t_full = median_time(lambda: crossid.identify("gyro", full, **kw))
t_few = median_time(lambda: crossid.identify("gyro", few, **kw))
t_arrays = median_time(lambda: crossid.identify("gyro", arrays, **kw))
t_file = median_time(lambda: crossid.identify("gyro", path, **kw))
r1, r2, r3 = (crossid.identify("gyro", x, **kw) for x in (full, path, arrays))
data_mb = 8 * len(full) * (1 + len(full.channels)) / 1e6
print(f"identify gyro cruise roll --delay on 1.2 M samples, median of {runs}:")
print(f"  from the 25-channel dataset in memory     {t_full:7.3f} s")
print(f"  from a dataset of only the {len(read)} channels it reads {t_few:7.3f} s   (the others are not copied)")
print(f"  from a dataset of the user's NumPy arrays {t_arrays:7.3f} s")
print(f"  from the log file (read + fit)            {t_file:7.3f} s")
read_mb = 8 * len(full) * (1 + len(read)) / 1e6
channel_mb = 8 * len(full) / 1e6
# Peak memory in fresh processes: the data put in memory (the log read, or the user's arrays), the
# high-water mark reset (clear_refs 5), then the call; its peak over the resident size before it is what
# the call adds. Every block over 128 kB is its own mapping, returned when freed (MALLOC_MMAP_THRESHOLD_):
# the call's arrays cannot hide in heap pages an earlier free left resident.
import subprocess
probe = ("import crossid, warnings, sys, numpy as np; warnings.simplefilter('ignore'); "
         "st = lambda k: [int(l.split()[1]) for l in open('/proc/self/status') if l.startswith(k)][0] / 1024; "
         "d = crossid.read_log(sys.argv[1]); {}; open('/proc/self/clear_refs', 'w').write('5'); "
         "before = st('VmRSS'); crossid.identify('gyro', {}, mode='cruise', axis='roll', delay=True); "
         "print(st('VmHWM') - before)")
env = dict(os.environ, MALLOC_MMAP_THRESHOLD_="131072")
added = lambda setup, arg="d": float(subprocess.run([sys.executable, "-c", probe.format(setup, arg), path],
                                                    capture_output=True, text=True, check=True, env=env).stdout)
own = ("a = {c: np.array(d[c]) for c in d.channels}; t = np.array(d.t); m = d.metadata; del d; "
       "d = crossid.Dataset.from_arrays(t, a, m, sys.argv[1])")
# The same call with the channels it reads copied inside it (copy=True): what a copy costs, measured.
read_arg = "{" + ", ".join(f"'{c}': d['{c}']" for c in read) + "}"
copied = f"crossid.Dataset.from_arrays(d.t, {read_arg}, d.metadata, sys.argv[1], copy=True)"
print(f"  memory the call adds (peak over resident, a fresh process): the log read into a dataset "
      f"{added('pass'):.0f} MB; the user's NumPy arrays {added(own):.0f} MB; "
      f"the same call copying the {len(read)} channels first {added('pass', copied):.0f} MB")
print(f"  the dataset holds {data_mb:.0f} MB, the channels the fit reads {read_mb:.0f} MB; "
      f"one channel is {channel_mb:.1f} MB (a copy of the input and output alone would add {2 * channel_mb:.0f} MB)")
print(f"  the same fit from memory, the user's arrays and the file: "
      f"{r1.json['parameters'] == r2.json['parameters'] == r3.json['parameters']}")
PY
