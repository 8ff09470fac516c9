#!/usr/bin/env python3
"""The peer of `identify process --closed-loop` (scripts/bench-closed-loop.sh): the same indirect
closed-loop output-error fit written as a competent SciPy user writes it, for the timing beside crossid.

The plant K e^(-Td s) / ((Tp1 s + 1)(Tp2 s + 1)), discretised with the command held
(scipy.signal.cont2discrete, zoh), its delay whole samples and a fraction; ArduPilot's rate PID
(P, I, D on the error, unfiltered) and attitude P (the attitude the trapezoid of the rate) simulated
with it from the attitude target and the injected chirp; scipy.optimize.least_squares (trust region,
2-point differences) over the plant, the integrator's and the attitude's initial values and the
plant's initial state.

  scipy_closed_loop_fit.py LOG.log KP KI KD ANGLE_P OUTPUT_SHIFT_SAMPLES
prints one line: K Tp1 Tp2 Td and the evaluations.
"""
import sys

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import cont2discrete


def read(path):
    cols = None
    for line in open(path):
        if line.startswith("# columns:"):
            cols = line.split()[2:]
            break
    d = np.loadtxt(path, comments="#")
    return {c: d[:, i] for i, c in enumerate(cols)}


def main():
    path = sys.argv[1]
    kp, ki, kd, ka = (float(v) for v in sys.argv[2:6])
    shift = int(sys.argv[6])
    D = read(path)
    h = float(np.median(np.diff(D["t"])))
    # The output measured `shift` samples after its stamp (crossid's --output-shift): read at t - shift,
    # the first samples dropped.
    y = D["sid_p"][: len(D["sid_p"]) - shift] if shift else D["sid_p"]
    r = D["ref_phi"][shift:]
    d = D["sid_targ"][shift:]
    u_first = D["ctl_roll"][shift]
    n = len(y)

    def simulate(theta):
        K, T1, T2, Td, i0, a0, x0, x1 = theta
        A = np.array([[0.0, 1.0], [-1.0 / (T1 * T2), -(T1 + T2) / (T1 * T2)]])
        B = np.array([[0.0], [K / (T1 * T2)]])
        Phi, G, _, _, _ = cont2discrete((A, B, np.eye(2), np.zeros((2, 1))), h, method="zoh")
        g = G[:, 0]
        whole = int(np.floor(Td / h))
        f = Td / h - whole
        hist = [u_first] * (whole + 2)
        x = np.array([x0, x1])
        att = a0
        last = y[0]
        integ = i0
        e_last = None
        out = np.empty(n)
        for k in range(n):
            yh = x[0]
            att += h * 0.5 * (yh + last)
            last = yh
            e = ka * (r[k] - att) - yh
            integ += ki * e * h
            deriv = 0.0 if e_last is None else (e - e_last) / h
            e_last = e
            u = kp * e + integ + kd * deriv + d[k]
            hist.append(u)
            ud = (1 - f) * hist[-1 - whole] + f * hist[-2 - whole]
            out[k] = yh
            x = Phi @ x + g * ud
        return out

    theta0 = np.array([20.0, 0.4, 0.03, 0.005, 0.0, 0.0, y[0], 0.0])  # 30 % and more from the truth
    lo = [-np.inf, 1e-3, 1e-3, 0.0, -np.inf, -np.inf, -np.inf, -np.inf]
    hi = [np.inf, 20, 20, 0.5, np.inf, np.inf, np.inf, np.inf]
    sol = least_squares(lambda th: simulate(th) - y, theta0, bounds=(lo, hi), method="trf")
    K, T1, T2, Td = sol.x[:4]
    if T1 < T2:
        T1, T2 = T2, T1
    print(f"K {K:.6g} Tp1 {T1:.6g} Tp2 {T2:.6g} Td {Td:.6g} evaluations {sol.nfev} jacobians {sol.njev}")


if __name__ == "__main__":
    main()
