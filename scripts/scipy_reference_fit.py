#!/usr/bin/python3
"""The same output-error fit crossid makes, done with SciPy, for the speed comparison.

  scipy_reference_fit.py LOG hover-roll|cruise-roll [--delay-search] [--lfilter [--verdict]]
  scipy_reference_fit.py LOG cruise-roll --lfilter-delay MAX_DELAY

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
scipy.signal.lfilter inside least_squares, the initial state through lfilter's zi. With
--lfilter-delay the same with the delay as a fifth parameter in [0, MAX_DELAY] s: the input
interpolated at t - delay (np.interp, a first-order hold), then lfilter. Needs Debian's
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
    if "--verdict" in sys.argv[3:]:
        t1 = time.perf_counter()
        v = verdict(y, simulate(res.x), u, h, res.x[1], res.jac)
        spent = time.perf_counter() - t1
        print("scipy verdict (the same residual tests): %.3f s, fit + verdict %.3f s; %s" %
              (spent, elapsed + spent, v))


def main_lfilter_delay(path, max_delay):
    d = load(path, ["t", "ua", "p"])
    t, u, y = d["t"], d["ua"], d["p"]
    h = t[1] - t[0]

    def simulate(th):
        K, tau, delay, y0, z0 = th
        a1 = np.exp(-h / tau)
        ud = np.interp(t - delay, t, u)  # u(t - delay), linear between samples, held before the first
        yo, _ = signal.lfilter([0.0, K * (1 - a1)], [1.0, -a1], ud, zi=[z0])
        return yo + y0

    start = [-2.3167 * 1.2, 0.033855 * 0.8, 0.5 * max_delay, 0.0, 0.0]
    t0 = time.perf_counter()
    res = optimize.least_squares(lambda th: y - simulate(th), start,
                                 bounds=([-np.inf, 1e-4, 0.0, -np.inf, -np.inf],
                                         [np.inf, 20, max_delay, np.inf, np.inf]))
    elapsed = time.perf_counter() - t0
    print("scipy lfilter + least_squares cruise-roll with delay (%d samples): %.3f s, %d evaluations, params %s" %
          (len(y), elapsed, res.nfev, " ".join("%.6g" % v for v in res.x)))


def verdict(y, yhat, u, h, tau, jac, lags=25, max_order=20, nl=8, confidence=0.99):
    """crossid's residual tests (lib/fit/residuals.cc) as a SciPy user writes them: an AR noise
    model by Levinson (solve_toeplitz) with its order by BIC, Ljung-Box, the prewhitened residual
    regressed on a Laguerre basis of past inputs (lfilter cascades, normal equations) with an F
    test, the prewhitened cross-correlation, and the colour-corrected covariance."""
    from scipy import linalg, stats
    n = len(y)
    e = y - yhat
    e = e - e.mean()
    uc = u - u.mean()
    full = signal.correlate(e, e, mode="full", method="fft")[n - 1:n + max(lags, max_order)] / n
    best = (n * np.log(full[0]), np.zeros(0), full[0])
    for p in range(1, max_order + 1):
        a = linalg.solve_toeplitz(full[:p], -full[1:p + 1])
        err = full[0] + np.dot(a, full[1:p + 1])
        bic = n * np.log(err) + p * np.log(n)
        if bic < best[0]:
            best = (bic, a, err)
    a, innovation = best[1], best[2]
    rho = full[1:lags + 1] / full[0]
    q = n * (n + 2) * np.sum(rho ** 2 / (n - np.arange(1, lags + 1)))
    p_white = stats.chi2.sf(q, lags)
    A = np.concatenate(([1.0], a))
    ew = signal.lfilter(A, [1.0], e)[len(a):]
    vw = signal.lfilter(A, [1.0], uc)[len(a):]
    pole = np.exp(-h / tau)

    def basis(x):
        x = np.concatenate(([0.0], x[:-1]))  # from lag 1
        cols = [x]
        z = signal.lfilter([0.0, np.sqrt(1 - pole ** 2)], [1.0, -pole], x)
        cols.append(z)
        for _ in range(nl - 1):
            z = signal.lfilter([-pole, 1.0], [1.0, -pole], z)
            cols.append(z)
        return np.column_stack(cols)

    X = basis(vw)
    G = X.T @ X
    g = X.T @ ew
    b = linalg.solve(G, g, assume_a="pos")
    explained = g @ b
    rss1 = ew @ ew - explained
    dof = len(ew) - X.shape[1]
    F = (explained / X.shape[1]) / (rss1 / dof)
    p_dep = stats.f.sf(F, X.shape[1], dof)
    Xr = basis(uc)
    gr = Xr.T @ e
    br = linalg.solve(Xr.T @ Xr, gr, assume_a="pos")
    noise = np.sqrt((e @ e - gr @ br) / (n - Xr.shape[1]))
    cross = signal.correlate(ew, vw, mode="full", method="fft")[len(ew) - 1 - lags:len(ew) + lags]
    cross /= np.sqrt((ew @ ew) * (vw @ vw))
    C = np.linalg.pinv(jac.T @ jac)
    Z = signal.lfilter([1.0], A, jac, axis=0)
    cov = innovation * C @ (Z.T @ Z) @ C
    return ("AR(%d), Q p %.3g, F %.3g p %.3g, noise %.4g, std %s, peak lag %d" %
            (len(a), p_white, F, p_dep, noise, " ".join("%.3g" % v for v in np.sqrt(np.diag(cov))),
             int(np.argmax(np.abs(cross[lags:])))))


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
    if "--lfilter-delay" in sys.argv[3:]:
        main_lfilter_delay(sys.argv[1], float(sys.argv[sys.argv.index("--lfilter-delay") + 1]))
    elif "--lfilter" in sys.argv[3:]:
        main_lfilter(sys.argv[1])
    else:
        main(sys.argv[1], sys.argv[2], "--delay-search" in sys.argv[3:])
