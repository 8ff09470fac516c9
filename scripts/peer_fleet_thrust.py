#!/usr/bin/env python3
"""The peer of `crossid batch` for the fleet benchmark (scripts/bench-fleet.sh): the loop a competent
NumPy/SciPy user writes over a fleet's manifest, for its thrust jobs: read each crossid log with
np.loadtxt, fit eqs. 3.19/3.22 (sum f = K_f / (1 + tau_f s) sum m_i, output m (g cos theta cos phi - acz))
by output error with scipy.optimize.least_squares (the lag discretised exactly under a held input,
scipy.signal.lfilter; an output offset), and store K_f, tau_f with their standard deviations in
SQLite, one transaction per job, a job already stored skipped. No verdict, no residual analysis, no
noise model: less than crossid does per job.

  peer_fleet_thrust.py MANIFEST.csv DB [--mass 1.37]
"""
import argparse
import csv
import math
import os
import sqlite3
import sys

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter


def read_log(path):
    cols = None
    with open(path) as f:
        for line in f:
            if not line.startswith("#"):
                break
            if line.startswith("# columns:"):
                cols = line.split(":", 1)[1].split()
    data = np.loadtxt(path, comments="#")
    return {c: data[:, i] for i, c in enumerate(cols)}


def fit_thrust(d, mass, g=9.81):
    t = d["t"]
    h = t[1] - t[0]
    u = d["m1"] + d["m2"] + d["m3"] + d["m4"]
    y = mass * (g * np.cos(d["theta"]) * np.cos(d["phi"]) - d["acz"])

    def simulate(p):
        k, tau, b, x0 = p
        a = math.exp(-h / max(tau, 1e-6))
        x, _ = lfilter([0.0, (1 - a) * k], [1.0, -a], u, zi=[a * x0])
        return x + b

    p0 = [y.mean() / max(u.mean(), 1e-9), 0.1, 0.0, y[0]]
    r = least_squares(lambda p: simulate(p) - y, p0, method="lm")
    dof = max(1, len(y) - len(p0))
    s2 = float(r.fun @ r.fun) / dof
    cov = np.linalg.pinv(r.jac.T @ r.jac) * s2
    fit = 100 * (1 - np.linalg.norm(r.fun) / np.linalg.norm(y - y.mean()))
    return r.x, np.sqrt(np.diag(cov)), fit


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("manifest")
    ap.add_argument("db")
    ap.add_argument("--mass", type=float, default=1.37)
    a = ap.parse_args()
    folder = os.path.dirname(os.path.abspath(a.manifest))
    con = sqlite3.connect(a.db)
    con.execute("PRAGMA journal_mode = WAL")
    con.execute("CREATE TABLE IF NOT EXISTS jobs(vehicle TEXT, date TEXT, log TEXT, K_f REAL, K_f_std REAL, "
                "tau_f REAL, tau_f_std REAL, fit REAL, PRIMARY KEY(vehicle, log))")
    done = {(v, l) for v, l in con.execute("SELECT vehicle, log FROM jobs")}
    n = 0
    for row in csv.DictReader(open(a.manifest)):
        if row["jobs"].split()[0] != "thrust" or (row["vehicle"], row["log"]) in done:
            continue
        p, s, fit = fit_thrust(read_log(os.path.join(folder, row["log"])), a.mass)
        with con:
            con.execute("INSERT INTO jobs VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                        (row["vehicle"], row["date"], row["log"], p[0], s[0], p[1], s[1], fit))
        n += 1
    print(f"peer: {n} thrust jobs into {a.db}", file=sys.stderr)


if __name__ == "__main__":
    main()
