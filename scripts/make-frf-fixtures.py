#!/usr/bin/python3
"""Reference values for the frequency-response tests, computed with Debian's python3-scipy.

Writes tests/fixtures/scipy_frf.txt: the Welch H1 estimate (scipy.signal.csd / scipy.signal.welch)
and the coherence of two deterministic records, which the C++ test regenerates:
  u[k] = 0.5 sin(0.031 k + 0.001 k^2) + LCG noise (x 0.2),
  y    = scipy.signal.lfilter([0.05, 0.03], [1, -1.2, 0.44], u) + LCG noise (x 0.05),
the LCG being s <- (1103515245 s + 12345) mod 2^31, noise = s / 2^31 - 0.5, seeded 7 for record 1
and 11 for record 2 (3000 and 2200 samples; the input's noise drawn first, sample by sample,
then the output's). Several records are averaged segment by segment, as crossid does: the
record's spectra weighted by their segment counts. Run it with /usr/bin/python3; the output is
committed.
"""
import numpy as np
import scipy
from scipy import signal


def lcg(seed, n):
    s = seed
    out = []
    for _ in range(n):
        s = (1103515245 * s + 12345) % (1 << 31)
        out.append(s / float(1 << 31) - 0.5)
    return np.array(out)


def record(seed, n):
    k = np.arange(n)
    noise = lcg(seed, 2 * n)
    u = 0.5 * np.sin(0.031 * k + 0.001 * k * k) + 0.2 * noise[0::2]
    y = signal.lfilter([0.05, 0.03], [1.0, -1.2, 0.44], u) + 0.05 * noise[1::2]
    return u, y


out = ["# scipy %s numpy %s" % (scipy.__version__, np.__version__)]


def vec(name, v):
    out.append(name + " " + str(len(v)) + " " + " ".join(repr(float(a)) for a in v))


recs = [record(7, 3000), record(11, 2200)]
fs = 50.0
for tag, nper, overlap, window in [("hann256", 256, 0.5, "hann"), ("rect200", 200, 0.75, "boxcar")]:
    nover = int(np.floor(overlap * nper))
    step = nper - nover
    pxx = pyy = 0
    pxy = 0
    total = 0
    for u, y in recs:
        k = (len(u) - nper) // step + 1
        f, a = signal.welch(u, fs, window=window, nperseg=nper, noverlap=nover)
        _, b = signal.welch(y, fs, window=window, nperseg=nper, noverlap=nover)
        _, c = signal.csd(u, y, fs, window=window, nperseg=nper, noverlap=nover)
        pxx = pxx + k * a
        pyy = pyy + k * b
        pxy = pxy + k * c
        total += k
    pxx, pyy, pxy = pxx / total, pyy / total, pxy / total
    h = pxy / pxx
    vec("f_" + tag, f)
    vec("hre_" + tag, h.real)
    vec("him_" + tag, h.imag)
    vec("coh_" + tag, np.abs(pxy) ** 2 / (pxx * pyy))
    vec("gxx_" + tag, pxx)
    vec("gyy_" + tag, pyy)
    # One record alone against scipy.signal.coherence itself.
    u, y = recs[0]
    _, coh1 = signal.coherence(u, y, fs, window=window, nperseg=nper, noverlap=nover)
    vec("coh1_" + tag, coh1)
u, _ = recs[0]
vec("u1_head", u[:8])
print("\n".join(out))
