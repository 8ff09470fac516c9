#!/usr/bin/env python3
"""How often `crossid trend`'s charts alarm on a stable series, and how soon on a drift (docs/fleet.md):
a NumPy replica of lib/fleet/trend.cc (level from the first 5 flights; sigma the larger of the series'
trimmed successive-difference scatter and the fleet's; EWMA lambda 0.2 at L; two-sided CUSUM k, h),
on seeded white-noise series of 50 flights, and on series drifting linearly by 0.44 and 0.24 sigma a
flight (the fleet test's K_f and tau_f drifts).

  simulate-trend-limits.py [--series 20000] [--ewma-limit 5] [--cusum-k 1.5] [--cusum-h 6] [--no-fleet]
"""
import argparse

import numpy as np


def scatter(x):
    d = np.diff(x)
    s0 = np.median(np.abs(d)) / 0.9539
    kept = d[np.abs(d) <= 4 * np.sqrt(2) * s0]
    return np.sqrt(np.mean(kept * kept) / 2) if len(kept) else s0


def first_alarm(x, a, fleet_sigma):
    s = max(scatter(x), fleet_sigma)
    b = 5
    level = x[:b].mean()
    z, up, down, bv = level, 0.0, 0.0, 1.0 / b
    for i, v in enumerate(x):
        z = 0.2 * v + 0.8 * z
        limit = a.ewma_limit * s * np.sqrt(0.2 / 1.8 * (1 - 0.8 ** (2 * (i + 1))) + bv)
        st = (v - level) / (s * np.sqrt(1 + bv))
        up, down = max(0.0, up + st - a.cusum_k), max(0.0, down - st - a.cusum_k)
        if abs(z - level) > limit or up > a.cusum_h or down > a.cusum_h:
            return i + 1
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--series", type=int, default=20000)
    ap.add_argument("--ewma-limit", type=float, default=5.0)
    ap.add_argument("--cusum-k", type=float, default=1.5)
    ap.add_argument("--cusum-h", type=float, default=6.0)
    ap.add_argument("--no-fleet", action="store_true", help="no fleet floor under sigma")
    a = ap.parse_args()
    rng = np.random.default_rng(32)
    # The fleet's sigma: a median over many vehicles' scatter, a few per cent low or high.
    fleet = 0.0 if a.no_fleet else 0.95
    fa = sum(first_alarm(rng.normal(size=50), a, fleet) is not None for _ in range(a.series)) / a.series
    print(f"stable series: {100 * fa:.3f} % alarm within 50 flights")
    for slope in (0.44, 0.24):
        det = []
        for _ in range(a.series // 5):
            f = first_alarm(rng.normal(size=50) + slope * np.arange(50), a, fleet)
            det.append(f if f is not None else 99)
        det = np.array(det)
        print(f"drift {slope} sigma a flight (3 sigma at flight {1 + 3 / slope:.1f}): alarm at flight median "
              f"{np.median(det) + 1:.0f}, 95 % by {np.percentile(det, 95) + 1:.0f}, missed {np.mean(det == 99):.3f}")


if __name__ == "__main__":
    main()
