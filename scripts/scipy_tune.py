#!/usr/bin/env python3
"""The peer of `crossid tune --axis roll` (scripts/bench-tune.sh): the same robust design of chapter
4's roll PID written as a competent SciPy user writes it.

The loop: the cruise roll rate model K / (1 + tau s) e^(-delay s) with the angle its integral,
discretised for a held input (scipy.linalg.expm of the augmented matrix), the PID of the flight core
(kp on the angle error, kd on the measured rate and the reference's filtered difference, the sum
ki T / (1 - z^-1)), at 50 Hz. On the estimate and the 8 corners of +-3 standard deviations of K, tau
and the delay: phase margin >= 45 deg, gain margin >= 6 dB, sensitivity peak <= 6 dB, the command's
noise (angle 0.003 rad, rate 0.01 rad/s white) <= 0.05 rms, the reference step's overshoot <= 25 %
(inverse FFT of the closed loop); the objective: the largest ki (MIGO). scipy.optimize.minimize
(SLSQP) over the gains' logarithms from five loop-shaping starts.

  scipy_tune.py K TAU DELAY SK STAU SDELAY      prints: kp kd ki crossover_hz met
"""
import sys

import numpy as np
from scipy.linalg import expm
from scipy.optimize import minimize

T = 0.02
TAU_REF = 0.04
F = np.geomspace(0.005, 0.499 / T, 300)
W = 2 * np.pi * F
N = 512


def plant_basis(K, tau, delay, w):
    """Per unit kp, kd, ki: the broken loop, the reference path and the noise paths at w."""
    z = np.exp(1j * w * T)
    sgn = -1.0 if K < 0 else 1.0
    d = sgn * np.exp(-1j * w * delay)
    if tau == 0:
        angle = K * T / (z - 1) * d
        rate = K / z * d
    else:
        A = np.array([[0.0, 1.0, 0.0], [0.0, -1 / tau, K / tau], [0.0, 0.0, 0.0]])
        E = expm(A * T)
        phi, gam = E[:2, :2], E[:2, 2]
        angle = np.empty(len(w), complex)
        rate = np.empty(len(w), complex)
        for k, zk in enumerate(z):
            x = np.linalg.solve(zk * np.eye(2) - phi, gam)
            angle[k], rate[k] = x[0] * d[k], x[1] * d[k]
    zi = 1 / z
    integ = T / (1 - zi)
    a = T / (TAU_REF + T)
    diff = (1 - zi) / T * a / (1 - (1 - a) * zi)
    L = np.stack([angle, rate, integ * angle])
    R = np.stack([angle, diff * angle, integ * angle])
    return L, R, angle, integ


class Sample:
    def __init__(self, K, tau, delay):
        self.L, self.R, self.P, self.I = plant_basis(K, tau, delay, W)
        wc = 2 * np.pi * np.arange(N // 2 + 1) / (N * T)
        wc[0] = 1e-5 * wc[1]
        self.Lc, self.Rc, _, _ = plant_basis(K, tau, delay, wc)


def margins(l):
    mag = np.abs(l)
    ph = np.unwrap(np.angle(l))
    # The turn that puts the crossover's phase in (-360, 0].
    ldb = 20 * np.log10(mag)
    cross = np.where((ldb[:-1] >= 0) & (ldb[1:] < 0))[0]
    if len(cross) == 0:
        return np.nan, np.nan, np.nan
    pm_all = []
    for i in cross:
        u = ldb[i] / (ldb[i] - ldb[i + 1])
        p = ph[i] + u * (ph[i + 1] - ph[i])
        pm_all.append(180 + np.degrees(p))
    i = cross[0]
    u = ldb[i] / (ldb[i] - ldb[i + 1])
    fc = F[i] * (F[i + 1] / F[i]) ** u
    pm = min(((x + 180) % 360) - 180 for x in pm_all)
    # Gain margin: the phase through -180 (mod 360) above the crossover.
    gm = np.inf
    pd = np.degrees(ph)
    for k in range(cross[0], len(F) - 1):
        a, b = (pd[k] + 180) / 360, (pd[k + 1] + 180) / 360
        if np.floor(a) != np.floor(b):
            gm = min(gm, -ldb[k])
    return fc, pm, gm


def figures(s, g, with_time):
    l = g @ s.L
    S = 1 / (1 + l)
    fc, pm, gm = margins(l)
    ms = 20 * np.log10(np.max(np.abs(S)))
    c_angle = (g[0] + g[2] * s.I) * S
    c_rate = g[1] * S
    df = np.diff(F)
    var = 0.003 ** 2 * np.sum(0.5 * (np.abs(c_angle[1:]) ** 2 + np.abs(c_angle[:-1]) ** 2) * df) * 2 * T
    var += 0.01 ** 2 * np.sum(0.5 * (np.abs(c_rate[1:]) ** 2 + np.abs(c_rate[:-1]) ** 2) * df) * 2 * T
    os = 0.0
    if with_time:
        t = (g @ s.Rc) / (1 + g @ s.Lc)
        t[0] = t[0].real
        t[-1] = t[-1].real
        step = np.cumsum(np.fft.irfft(t, N))
        fin = np.mean(step[-N // 5:])
        os = max(0.0, 100 * (np.max(step) / fin - 1)) if fin > 0 else 1e3
    return fc, pm, gm, ms, np.sqrt(var), os


def main():
    K, tau, delay, sK, stau, sd = map(float, sys.argv[1:7])
    est = (K, tau, delay)
    samples = [Sample(*est)]
    for m in range(8):
        p = [K + (1 if m & 1 else -1) * 3 * sK, max(0.0, tau + (1 if m & 2 else -1) * 3 * stau),
             max(0.0, delay + (1 if m & 4 else -1) * 3 * sd)]
        samples.append(Sample(*p))

    def cons(x):
        g = np.exp(x)
        out = []
        for s in samples:
            fc, pm, gm, ms, noise, os = figures(s, g, True)
            out += [(pm - 45) if np.isfinite(pm) else -100, (gm - 6) if np.isfinite(gm) else 10, 6 - ms,
                    np.log(0.05 / noise), 25 - os]
        fc0 = figures(samples[0], g, False)[0]
        out.append(np.log(12.5 / fc0) if np.isfinite(fc0) else -10)
        return np.array(out)

    best = None
    for f0 in 0.05 * (12.5 / 0.05) ** ((np.arange(5) + 0.5) / 5):
        wc = 2 * np.pi * f0
        # The loop-shaping start: ki a decade below, kd for the phase, scaled to cross at wc.
        L1, _, _, _ = plant_basis(*est, np.array([wc]))
        g = np.array([1.0, 0.0, wc / 10])
        a = g @ L1[:, 0]
        kd = 1e-6
        while kd < 1e6 and np.angle(a + kd * L1[1, 0]) % (2 * np.pi) - 2 * np.pi < np.radians(-130):
            kd *= 1.5
        g[1] = kd
        g /= abs(g @ L1[:, 0])
        res = minimize(lambda x: -x[2], np.log(g), method="SLSQP",
                       constraints=[{"type": "ineq", "fun": cons}], options={"maxiter": 100, "ftol": 1e-8})
        ok = np.all(cons(res.x) >= -1e-3)
        if ok and (best is None or res.x[2] > best[2]):
            best = res.x
    if best is None:
        print("nan nan nan nan 0")
        return
    g = np.exp(best)
    fc = figures(samples[0], g, False)[0]
    print(f"{g[0]:.6g} {g[1]:.6g} {g[2]:.6g} {fc:.4g} 1")


if __name__ == "__main__":
    with np.errstate(all="ignore"):  # SLSQP's trial steps overflow exp() far from the optimum
        main()
