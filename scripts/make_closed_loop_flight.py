#!/usr/bin/env python3
"""A seeded ArduPilot-style SystemID flight for scripts/bench-closed-loop.sh: the SystemID plant
28.125 e^(-0.0075 s) / ((0.625 s + 1)(0.024 s + 1)) (the shared synthetic flight's) in ArduPilot's
rate PID and attitude P at RATE Hz, a chirp injected at the mixer, gyro noise; written as a crossid
log with the `ap_` header lines crossid import keeps (so `identify process --closed-loop` reads its
controller).

  make_closed_loop_flight.py OUT.log SECONDS RATE_HZ SEED
"""
import sys

import numpy as np
from scipy.signal import cont2discrete


def main():
    out, seconds, rate, seed = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
    h = 1 / rate
    n = int(round(seconds * rate))
    K, T1, T2, Td = 28.125, 0.625, 0.024, 0.0075
    kp, ki, kd, ka = 0.135, 0.135, 0.0036, 4.5
    A = np.array([[0.0, 1.0], [-1.0 / (T1 * T2), -(T1 + T2) / (T1 * T2)]])
    B = np.array([[0.0], [K / (T1 * T2)]])
    Phi, G, _, _, _ = cont2discrete((A, B, np.eye(2), np.zeros((2, 1))), h, method="zoh")
    g = G[:, 0]
    whole = int(np.floor(Td / h))
    f = Td / h - whole
    rng = np.random.default_rng(seed)
    t = np.arange(n) * h
    f0, f1 = 0.5, 20.0
    d = 0.1 * np.sin(2 * np.pi * (f0 * t + (f1 - f0) * t * t / (2 * seconds)))
    noise = rng.normal(0, 0.005, n)
    hist = [0.0] * (whole + 2)
    x = np.zeros(2)
    att, last, integ, e_last = 0.0, 0.0, 0.0, None
    y = np.empty(n)
    u = np.empty(n)
    for k in range(n):
        p = x[0]
        att += h * 0.5 * (p + last)
        last = p
        e = ka * (0 - att) - p
        integ += ki * e * h
        deriv = 0.0 if e_last is None else (e - e_last) / h
        e_last = e
        u[k] = kp * e + integ + kd * deriv + d[k]
        hist.append(u[k])
        ud = (1 - f) * hist[-1 - whole] + f * hist[-2 - whole]
        y[k] = p + noise[k]
        x = Phi @ x + g * ud
    with open(out, "w") as o:
        o.write("# crossid-log 1\n")
        o.write(f"# rate_hz: {rate:g}\n# gyro_mode: cruise\n")
        o.write("# systemid: sweep 1: SID_AXIS 10 (mixer roll), 0.5 to 20 Hz, magnitude 0.1; natural model "
                "ctl_roll -> sid_p\n")
        for k_, v in [("ATC_ANG_RLL_P", ka), ("ATC_RAT_RLL_P", kp), ("ATC_RAT_RLL_I", ki), ("ATC_RAT_RLL_D", kd),
                      ("SCHED_LOOP_RATE", rate)]:
            o.write(f"# ap_{k_}: {v:g}\n")
        o.write("# columns: t ctl_roll sid_p ref_phi sid_targ\n")
        np.savetxt(o, np.c_[t, u, y, np.zeros(n), d], fmt="%.9g")


if __name__ == "__main__":
    main()
