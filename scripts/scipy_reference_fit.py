#!/usr/bin/python3
"""The same output-error fit crossid makes, done with SciPy, for the speed comparison.

  scipy_reference_fit.py LOG hover-roll|cruise-roll [--delay-search] [--lfilter]

Reads a crossid log, fits the model (hover roll: phi = K / (1 + tau s)^2 e^(-D s) ua, with
output offset and initial state; cruise roll: p = K / (1 + tau s) ua) by
scipy.optimize.least_squares on the simulation error, the model simulated by
scipy.signal.lsim (linear interpolation of the input: a first-order hold) and the delay
applied by interpolating the input. SciPy is given a good start (within 20 % of the truth,
so it needs no grid search). With --delay-search it does what crossid does for a delay: one
fit per whole-sample delay 0..0.5 s with the delay fixed, then a free refinement from the
best. Prints the fit time (imports and file reading excluded) and
the parameters, one line. With --lfilter (cruise roll) the model is written as a SciPy user
writes it for a long log: the first-order lag discretised (zero-order hold) and run by
scipy.signal.lfilter inside least_squares, the initial state through lfilter's zi. Needs Debian's
python3-scipy; not part of the tests.
"""
import sys
import time

import numpy as np
from scipy import optimize, signal


def load(path, wanted=None):
    """The log's columns by name (only `wanted` ones when given: a long log reads faster)."""
    names = None
    with open(path) as f:
        for line in f:
            if line.startswith("# columns:"):
                names = line.split(":", 1)[1].split()
                break
    wanted = wanted or names
    data = np.loadtxt(path, comments="#", usecols=[names.index(n) for n in wanted])
    return {n: data[:, i] for i, n in enumerate(wanted)}


def main_lfilter(path):
    d = load(path, ["t", "ua", "p"])
    t, u, y = d["t"], d["ua"], d["p"]
    h = t[1] - t[0]

    def simulate(th):
        K, tau, y0, z0 = th
        a1 = np.exp(-h / tau)
        yo, _ = signal.lfilter([0.0, K * (1 - a1)], [1.0, -a1], u, zi=[z0])
        return yo + y0

    start = [-2.3167 * 1.2, 0.033855 * 0.8, 0.0, 0.0]
    t0 = time.perf_counter()
    res = optimize.least_squares(lambda th: y - simulate(th), start,
                                 bounds=([-np.inf, 1e-4, -np.inf, -np.inf], [np.inf, 20, np.inf, np.inf]))
    elapsed = time.perf_counter() - t0
    print("scipy lfilter + least_squares cruise-roll (%d samples): %.3f s, %d evaluations, params %s" %
          (len(y), elapsed, res.nfev, " ".join("%.6g" % v for v in res.x)))


def main(path, model, search=False):
    d = load(path)
    t = d["t"]
    u = d["ua"]
    if model == "hover-roll":
        y = d["phi"]

        def simulate(th):
            K, tau, D, y0, x0, v0 = th
            p = tau * tau
            sys_ = signal.StateSpace([[0, 1], [-1 / p, -2 * tau / p]], [[0], [K / p]], [[1, 0]], [[0]])
            ud = np.interp(t - D, t, u)
            _, yo, _ = signal.lsim(sys_, ud, t, X0=[x0, v0], interp=True)
            return yo + y0

        start = [-0.8628 * 1.2, 0.0766 * 0.8, 0.08, -0.0381, 0.8628 * 0.066 * -1, 0.0]
        lb = [-np.inf, 1e-3, 0.0, -np.inf, -np.inf, -np.inf]
        ub = [np.inf, 20, 0.5, np.inf, np.inf, np.inf]
    else:
        y = d["p"]

        def simulate(th):
            K, tau, y0, x0 = th
            sys_ = signal.StateSpace([[-1 / tau]], [[K / tau]], [[1]], [[0]])
            _, yo, _ = signal.lsim(sys_, u, t, X0=[x0], interp=True)
            return yo + y0

        start = [-2.3167 * 1.2, 0.033855 * 0.8, 0.0, 0.0]
        lb = [-np.inf, 1e-3, -np.inf, -np.inf]
        ub = [np.inf, 20, np.inf, np.inf]
    t0 = time.perf_counter()
    if search and model == "hover-roll":
        h = t[1] - t[0]
        best = None
        for n in range(0, int(round(0.5 / h)) + 1):
            lb_n, ub_n = list(lb), list(ub)
            lb_n[2], ub_n[2] = n * h, n * h + 1e-12
            st = list(start)
            st[2] = n * h
            r = optimize.least_squares(lambda th: y - simulate(th), st, bounds=(lb_n, ub_n))
            if best is None or r.cost < best.cost:
                best = r
        start = best.x
    res = optimize.least_squares(lambda th: y - simulate(th), start, bounds=(lb, ub))
    elapsed = time.perf_counter() - t0
    print("scipy least_squares %s: %.3f s, %d evaluations, params %s" %
          (model, elapsed, res.nfev, " ".join("%.6g" % v for v in res.x)))


if __name__ == "__main__":
    if "--lfilter" in sys.argv[3:]:
        main_lfilter(sys.argv[1])
    else:
        main(sys.argv[1], sys.argv[2], "--delay-search" in sys.argv[3:])
