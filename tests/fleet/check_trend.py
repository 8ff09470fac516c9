#!/usr/bin/env python3
"""Checks `crossid trend --json` on the seeded fleet of scripts/make-fleet.py (issue 32's acceptance):
exactly the drifting vehicles' drifting parameters alarm, none of the others' (no false alarm), and
each alarm comes within MAX_LATE flights after the flight where the true drift first exceeds 3 sigma
(sigma: the flight-to-flight scatter of the parameter's estimates about the truth on the vehicles that
do not drift), and not before the drift exceeds 1 sigma (an alarm then would be luck, not detection).

  check_trend.py TREND.json TRUTH.csv [--max-late 8]
Python's standard library only; exit status 1 with the reasons when a check fails.
"""
import argparse
import csv
import json
import math
import re
import statistics
import sys

DRIFTING = {("v03", "rotor.K_f"), ("v08", "rotor.tau_f"), ("v15", "rotor.d")}


def flight_of(log):
    m = re.search(r"f(\d+)_", log)
    return int(m.group(1))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("trend")
    ap.add_argument("truth")
    ap.add_argument("--max-late", type=int, default=8)
    a = ap.parse_args()
    trend = json.load(open(a.trend))
    truth = {}
    for row in csv.DictReader(open(a.truth)):
        truth[(row["vehicle"], int(row["flight"]))] = {k: float(row[k]) for k in ("K_f", "tau_f", "d")}
    # sigma per parameter: the estimates' scatter about the truth, relative, on the stable vehicles.
    rel = {}
    for s in trend["trends"]:
        if (s["vehicle"], s["parameter"]) in DRIFTING:
            continue
        name = s["parameter"].split(".")[-1]
        for p in s["series"]:
            t = truth[(s["vehicle"], flight_of(p["log"]))][name]
            rel.setdefault(name, []).append(p["value"] / t - 1)
    sigma = {k: statistics.pstdev(v) for k, v in rel.items()}
    problems = []
    print(f"{'vehicle':8} {'parameter':12} {'sigma %':>8} {'1 sigma':>8} {'3 sigma':>8} {'alarm':>6}")
    for s in trend["trends"]:
        key = (s["vehicle"], s["parameter"])
        name = s["parameter"].split(".")[-1]
        alarm = s["alarm"]
        if key not in DRIFTING:
            if alarm:
                problems.append(f"false alarm: {key} at {alarm}")
            continue
        first = truth[(s["vehicle"], 1)][name]
        one = three = None
        for k in range(1, 1000):
            if (s["vehicle"], k) not in truth:
                break
            drift = abs(truth[(s["vehicle"], k)][name] / first - 1)
            if one is None and drift > sigma[name]:
                one = k
            if three is None and drift > 3 * sigma[name]:
                three = k
        got = flight_of(alarm) if alarm else None
        print(f"{s['vehicle']:8} {s['parameter']:12} {100 * sigma[name]:8.3f} {one!s:>8} {three!s:>8} {got!s:>6}")
        if not alarm:
            problems.append(f"missed: {key} (the drift exceeds 3 sigma at flight {three})")
        elif three is not None and got > three + a.max_late:
            problems.append(f"late: {key} alarm at flight {got}, the drift exceeded 3 sigma at flight {three}")
        elif one is not None and got < one:
            problems.append(f"early: {key} alarm at flight {got}, before the drift exceeded 1 sigma (flight {one})")
    alarms = sum(1 for s in trend["trends"] if s["alarm"])
    print(f"{alarms} alarms on {len(trend['trends'])} series; expected {len(DRIFTING)}")
    if problems:
        print("\n".join(problems), file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
