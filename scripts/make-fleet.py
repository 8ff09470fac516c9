#!/usr/bin/env python3
"""Writes a seeded fleet for `crossid batch` and `crossid trend` (docs/fleet.md): VEHICLES vehicles
of the thesis's design, each with its own rotor parameters near the thesis's (K_f, tau_f, d drawn
within a few per cent), FLIGHTS flights each, flown by the flight core (`crossid simulate`, full
plant): a throttle sweep (for `identify thrust`) and a rudder sweep (for `identify yaw`) per flight.
Three vehicles drift over their flights, linearly from the first to the last: v03 K_f down 10 %,
v08 tau_f up 20 %, v15 yaw d up 15 %; the others only fly with new noise.

Writes into OUT: base.yaml (the vehicle file the identifications read: the thesis's), manifest.csv,
truth.csv (every flight's true K_f, tau_f, d) and logs/VEHICLE/fNNN_{throttle,rudder}.log.

  scripts/make-fleet.py OUT [--vehicles 20] [--flights 50] [--duration 45] [--seed 32] [--jobs 2]
                            [--exe build/apps/crossid/crossid]
Python's standard library only.
"""
import argparse
import concurrent.futures
import datetime
import os
import random
import re
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
THESIS = os.path.join(HERE, "..", "data", "vehicles", "thesis.yaml")
DRIFT = {"v03": ("K_f", -0.10), "v08": ("tau_f", 0.20), "v15": ("d", 0.15)}


def vehicle_text(template, kf, tauf, d):
    t = re.sub(r"(?m)^(  K_f: )[0-9.]+", lambda m: m.group(1) + repr(kf), template)
    t = re.sub(r"(?m)^(  tau_f: )[0-9.]+", lambda m: m.group(1) + repr(tauf), t)
    return re.sub(r"(?m)^(  d: )[0-9.]+", lambda m: m.group(1) + repr(d), t)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--vehicles", type=int, default=20)
    ap.add_argument("--flights", type=int, default=50)
    ap.add_argument("--duration", type=float, default=45.0)
    ap.add_argument("--seed", type=int, default=32)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--exe", default=os.path.join(HERE, "..", "build", "apps", "crossid", "crossid"))
    a = ap.parse_args()
    rng = random.Random(a.seed)
    template = open(THESIS).read()
    base = {"K_f": 3.8738, "tau_f": 0.095583, "d": 0.013}
    os.makedirs(os.path.join(a.out, "logs"), exist_ok=True)
    os.makedirs(os.path.join(a.out, "flown"), exist_ok=True)
    with open(os.path.join(a.out, "base.yaml"), "w") as f:
        f.write(template)
    runs, manifest, truth = [], ["vehicle,date,log,jobs,base"], ["vehicle,flight,date,K_f,tau_f,d"]
    start = datetime.datetime(2026, 1, 5, 8, 0)
    for v in range(1, a.vehicles + 1):
        name = f"v{v:02d}"
        own = {"K_f": base["K_f"] * (1 + rng.uniform(-0.03, 0.03)),
               "tau_f": base["tau_f"] * (1 + rng.uniform(-0.05, 0.05)),
               "d": base["d"] * (1 + rng.uniform(-0.05, 0.05))}
        os.makedirs(os.path.join(a.out, "logs", name), exist_ok=True)
        for k in range(a.flights):
            p = dict(own)
            if name in DRIFT:
                key, total = DRIFT[name]
                p[key] = own[key] * (1 + total * k / max(1, a.flights - 1))
            p = {x: float(f"{y:.6g}") for x, y in p.items()}
            date = (start + datetime.timedelta(days=k, minutes=17 * v)).strftime("%Y-%m-%dT%H:%M:%S")
            vfile = os.path.join(a.out, "flown", f"{name}_f{k + 1:03d}.yaml")
            with open(vfile, "w") as f:
                f.write(vehicle_text(template, p["K_f"], p["tau_f"], p["d"]))
            truth.append(f"{name},{k + 1},{date},{p['K_f']!r},{p['tau_f']!r},{p['d']!r}")
            for kind, scenario, seed in (("throttle", "chirp-throttle", 0), ("rudder", "chirp-yaw", 500000)):
                log = os.path.join("logs", name, f"f{k + 1:03d}_{kind}.log")
                runs.append([a.exe, "simulate", "-p", vfile, "--scenario", scenario, "--gyro-mode", "hover",
                             "--plant", "full", "--duration", f"{a.duration:g}", "--digits", "6",
                             "--seed", str(a.seed * 1000003 + v * 1000 + k + 1 + seed), "-o", os.path.join(a.out, log)])
                manifest.append(f"{name},{date},{log},{'thrust' if kind == 'throttle' else 'yaw'},base.yaml")
    with open(os.path.join(a.out, "manifest.csv"), "w") as f:
        f.write("\n".join(manifest) + "\n")
    with open(os.path.join(a.out, "truth.csv"), "w") as f:
        f.write("\n".join(truth) + "\n")

    def fly(cmd):
        r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if r.returncode != 0:
            raise SystemExit(f"make-fleet: {' '.join(cmd)}: {r.stderr.strip()}")

    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, a.jobs)) as ex:
        for i, _ in enumerate(ex.map(fly, runs)):
            if sys.stderr.isatty() and (i + 1) % 50 == 0:
                print(f"\rmake-fleet: {i + 1}/{len(runs)} flights", end="", file=sys.stderr)
    if sys.stderr.isatty():
        print("\r\033[K", end="", file=sys.stderr)
    print(f"make-fleet: {a.vehicles} vehicles x {a.flights} flights ({len(runs)} logs) in {a.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
