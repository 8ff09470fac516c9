#!/usr/bin/python3
"""The peer of `crossid view` for the speed comparison: what a competent SciPy user writes to look at
a log's channels over time and their spectra. Reads a crossid log with numpy (pandas is not assumed),
draws the first 16 channels over time (channels of one unit to a panel, as crossid view groups them,
here simply four a panel) and their Welch spectra (scipy.signal.welch, Hann, half overlap, the same
segment rule as crossid) with matplotlib's Agg backend, into OUT.png (a static picture: no zoom).

  matplotlib_view.py LOG OUT.png

Needs Debian's python3-scipy and python3-matplotlib; not part of the tests.
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import signal  # noqa: E402


def load(path):
    names = None
    with open(path) as f:
        for line in f:
            if line.startswith("# columns:"):
                names = line.split(":", 1)[1].split()
            if not line.startswith("#"):
                break
    data = np.loadtxt(path, comments="#")
    return names, data


def segment(n):
    s = 64
    while s * 2 <= n // 4 and s < 8192:
        s *= 2
    return min(s, n)


def main():
    path, out = sys.argv[1], sys.argv[2]
    names, data = load(path)
    t = data[:, 0]
    chans = names[1:17]
    fs = (len(t) - 1) / (t[-1] - t[0])
    panels = [chans[i:i + 4] for i in range(0, len(chans), 4)]
    fig, axes = plt.subplots(len(panels), 2, figsize=(16, 3 * len(panels)), squeeze=False)
    for row, group in enumerate(panels):
        for c in group:
            y = data[:, names.index(c)]
            axes[row][0].plot(t, y, lw=0.6, label=c)
            f, p = signal.welch(y - np.mean(y), fs=fs, window="hann", nperseg=segment(len(y)))
            axes[row][1].loglog(f[1:], np.maximum(p[1:], 1e-30), lw=0.8, label=c)
        axes[row][0].legend(loc="upper right")
        axes[row][1].legend(loc="upper right")
    axes[-1][0].set_xlabel("time (s)")
    axes[-1][1].set_xlabel("frequency (Hz)")
    fig.tight_layout()
    fig.savefig(out, dpi=80)


if __name__ == "__main__":
    main()
