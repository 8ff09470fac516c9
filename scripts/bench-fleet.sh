#!/usr/bin/env bash
# The fleet's benchmark (issue 32, docs/performance.md): on a seeded fleet of 10 vehicles x 20 flights
# (scripts/make-fleet.py: 400 logs, 400 jobs), in one run:
#  - crossid batch's throughput, one worker and two (GNU parallel, one database): logs per second
#    per core, and the scaling from 1 to 2 workers;
#  - the thrust jobs beside the peer, scripts/peer_fleet_thrust.py (NumPy/SciPy's least_squares and
#    SQLite, as a competent user writes the loop), with the K_f each finds against the truth;
#  - planning and resuming manifests of 2,500, 5,000 and 10,000 jobs (distinct logs, every job already
#    stored): the time to find there is nothing to run, which must grow linearly;
#  - the database's size per job.
#   scripts/bench-fleet.sh [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/bench-common.sh
EXTRA_PACKAGES="parallel" bench_setup
runs=${1:-3}
CROSSID=$(realpath build/apps/crossid/crossid)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
F=$tmp/fleet
python3 scripts/make-fleet.py "$F" --vehicles 10 --flights 20 --exe "$CROSSID" >&2
grep -E "^vehicle|,thrust," "$F/manifest.csv" >"$F/thrust.csv"
n_all=$(($(wc -l <"$F/manifest.csv") - 1))
n_thrust=$(($(wc -l <"$F/thrust.csv") - 1))
fresh() { rm -f "$tmp"/b.sqlite*; "$@"; }
one=$(median_time fresh "$CROSSID" batch "$F/manifest.csv" --db "$tmp/b.sqlite")
two=$(median_time fresh parallel -j 2 "$CROSSID" batch "$F/manifest.csv" --db "$tmp/b.sqlite" --shard {}/2 ::: 0 1)
c_thrust=$(median_time fresh "$CROSSID" batch "$F/thrust.csv" --db "$tmp/b.sqlite")
p_thrust=$(median_time fresh /usr/bin/python3 scripts/peer_fleet_thrust.py "$F/thrust.csv" "$tmp/b.sqlite")
# Size per job and the estimates' error (the full batch's database; the peer's).
rm -f "$tmp"/b.sqlite* "$tmp"/p.sqlite*
"$CROSSID" batch "$F/manifest.csv" --db "$tmp/b.sqlite" >/dev/null
/usr/bin/python3 scripts/peer_fleet_thrust.py "$F/thrust.csv" "$tmp/p.sqlite" 2>/dev/null
sqlite3 "$tmp/b.sqlite" "PRAGMA wal_checkpoint(TRUNCATE)" >/dev/null
size=$(stat -c %s "$tmp/b.sqlite")
err=$(python3 - "$F/truth.csv" "$tmp/b.sqlite" "$tmp/p.sqlite" <<'PY'
import csv, re, sqlite3, statistics, sys
truth = {(r["vehicle"], int(r["flight"])): float(r["K_f"]) for r in csv.DictReader(open(sys.argv[1]))}
fl = lambda log: int(re.search(r"f(\d+)_", log).group(1))
c = sqlite3.connect(sys.argv[2]).execute(
    "SELECT j.vehicle, j.log, p.value FROM jobs j JOIN parameters p USING(job_key) WHERE p.name = 'K_f' AND j.usable")
p = sqlite3.connect(sys.argv[3]).execute("SELECT vehicle, log, K_f FROM jobs")
rel = lambda rows: [100 * (k / truth[(v, fl(l))] - 1) for v, l, k in rows]
a, b = rel(c), rel(p)
print(f"{statistics.mean(a):+.2f} {statistics.pstdev(a):.2f} {statistics.mean(b):+.2f} {statistics.pstdev(b):.2f}")
PY
)
read -r c_bias c_sd p_bias p_sd <<<"$err"
# Planning and resuming: manifests of N distinct tiny logs (each job fails at once: stored fast), run
# once, then planned again with everything stored.
plan_rows=()
for n in 2500 5000 10000; do
  d=$tmp/plan$n
  mkdir -p "$d"
  python3 - "$d" "$n" <<'PY'
import os, sys
d, n = sys.argv[1], int(sys.argv[2])
open(os.path.join(d, "base.yaml"), "w").write("format: crossid-params/1\nvehicle: {mass: 1.37}\n")
with open(os.path.join(d, "m.csv"), "w") as m:
    m.write("vehicle,date,log,jobs,base\n")
    for k in range(n):
        open(os.path.join(d, f"{k}.log"), "w").write(f"# crossid-log 1\n# columns: t x\n0 {k}\n")
        m.write(f"v{k % 50},2026-01-{1 + k % 28:02d}T{k // 28 % 24:02d}:{k % 60:02d},{k}.log,thrust,base.yaml\n")
PY
  t0=$(date +%s.%N)
  "$CROSSID" batch "$d/m.csv" --db "$d/r.sqlite" >/dev/null
  t1=$(date +%s.%N)
  resume=$(median_time "$CROSSID" batch "$d/m.csv" --db "$d/r.sqlite")
  plan_rows+=("$n $(awk -v a="$t0" -v b="$t1" 'BEGIN {printf "%.2f", b - a}') $resume")
done
cores=$(nproc)
echo
echo "fleet benchmark: $n_all jobs (10 vehicles x 20 flights, thrust and yaw), median of $runs runs, $cores cores"
awk -v n="$n_all" -v one="$one" -v two="$two" 'BEGIN {
  printf "  crossid batch, 1 worker:            %6.2f s  %6.1f logs/s per core\n", one, n / one
  printf "  crossid batch, 2 workers (parallel): %6.2f s  %6.1f logs/s per core  (x%.2f from 1 worker)\n", two, n / two / 2, one / two }'
awk -v n="$n_thrust" -v c="$c_thrust" -v p="$p_thrust" -v cb="$c_bias" -v cs="$c_sd" -v pb="$p_bias" -v ps="$p_sd" 'BEGIN {
  printf "  %d thrust jobs: crossid %.2f s (%.1f ms a job), the SciPy peer %.2f s (%.1f ms a job): peer/crossid %.2f\n", n, c, 1000 * c / n, p, 1000 * p / n, p / c
  printf "  K_f against the truth: crossid %s %% +- %s %% (usable fits), the peer %s %% +- %s %%\n", cb, cs, pb, ps }'
awk -v s="$size" -v n="$n_all" 'BEGIN { printf "  database: %.1f KB per job (the whole identify JSON kept)\n", s / n / 1024 }'
echo "  manifest  first run (every job fails at once)  resume (all stored: plan, nothing to run)"
for r in "${plan_rows[@]}"; do
  read -r n first resume <<<"$r"
  awk -v n="$n" -v f="$first" -v r="$resume" 'BEGIN { printf "  %8d  %8.2f s (%.2f ms a job)              %6.3f s (%.1f us a job)\n", n, f, 1000 * f / n, r, 1e6 * r / n }'
done
