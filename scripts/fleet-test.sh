#!/usr/bin/env bash
# The fleet's acceptance (issue 32, docs/fleet.md), run by scripts/test.sh:
#  1. 1,000 seeded flights of 20 vehicles flown by the flight core (scripts/make-fleet.py), 3 of them
#     drifting; `crossid batch` then `crossid trend` flags exactly the 3 drifting vehicles and
#     parameters, each within a few flights of its 3-sigma point, and nothing else
#     (tests/fleet/check_trend.py); a second run runs nothing.
#     The fleet runs as two GNU parallel workers on one database.
#  2. On the first 2 vehicles' 200 jobs, against one worker's run of them: GNU parallel's rows, a run
#     killed (kill -9) at seeded instants and resumed (every job exactly once), and a Slurm array on a
#     one-node cluster started here (scripts/slurm-local.sh) merged by `crossid batch merge`: the same
#     database.
#   scripts/fleet-test.sh [CROSSID]
set -euo pipefail
cd "$(dirname "$0")/.."
CROSSID=$(realpath "${1:-build/apps/crossid/crossid}")
work=$(mktemp -d)
slurm=""
cleanup() {
  [ -n "$slurm" ] && scripts/slurm-local.sh stop "$slurm" || true
  rm -rf "$work"
}
trap cleanup EXIT
F=$work/fleet
python3 scripts/make-fleet.py "$F" --exe "$CROSSID" --jobs "${JOBS:-2}"
# A database's content without who ran it, when, or for how long: equal databases dump equal.
dump() {
  sqlite3 "$1" "SELECT job_key, vehicle, flight_date, log, log_hash, job, options_hash, base, base_hash, version,
      manifest_line, status, exit_code, error, model, section, quote(fit), quote(attainable_fit), usable, reasons,
      decided_by, result FROM jobs ${2:-} ORDER BY job_key;
    SELECT p.job_key, name, quote(value), quote(std), quote(std_corrected) FROM parameters p JOIN jobs j
      ON j.job_key = p.job_key ${2:-} ORDER BY p.job_key, name;" | sha256sum | cut -d' ' -f1
}
count() { sqlite3 "$1" "SELECT count(*) || ' ' || count(DISTINCT job_key) FROM jobs"; }

echo "== batch: the fleet's 2,000 jobs, two workers of GNU parallel on one database"
parallel -j 2 "$CROSSID" batch "$F/manifest.csv" --db "$F/fleet.sqlite" --shard {}/2 ::: 0 1
echo "== trend: exactly the drifting vehicles' drifting parameters"
"$CROSSID" trend "$F/fleet.sqlite" --json >"$F/trend.json"
"$CROSSID" trend "$F/fleet.sqlite" | grep -E "alarm" || true
python3 tests/fleet/check_trend.py "$F/trend.json" "$F/truth.csv"
again=$("$CROSSID" batch "$F/manifest.csv" --db "$F/fleet.sqlite" --json)
python3 -c 'import json,sys; s=json.loads(sys.argv[1]); assert s["to_run"] == 0 and s["already_stored"] == 2000, s' "$again"
echo "a second run: nothing to run (2000 stored)"

echo "== one worker on the first 2 vehicles (rows 2..201: 100 flights, 200 jobs): the same rows as GNU parallel's"
head -n 201 "$F/manifest.csv" >"$F/sub.csv"
"$CROSSID" batch "$F/sub.csv" --db "$F/serial.sqlite"
want=$(dump "$F/serial.sqlite")
[ "$(dump "$F/fleet.sqlite" "WHERE manifest_line <= 201")" = "$want" ] \
  || { echo "GNU parallel's database differs from the serial run's" >&2; exit 1; }
echo "equal"

echo "== kill -9 at seeded instants, then a rerun: every job exactly once"
read -r -a instants < <(python3 -c 'import random; r=random.Random(32); print(*[round(r.uniform(0.05, 1.2), 2) for _ in range(5)])')
for t in "${instants[@]}"; do
  "$CROSSID" batch "$F/sub.csv" --db "$F/killed.sqlite" >/dev/null &
  pid=$!
  sleep "$t"
  kill -9 "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
  echo "  killed after $t s: $(count "$F/killed.sqlite" | cut -d' ' -f1) jobs stored"
done
"$CROSSID" batch "$F/sub.csv" --db "$F/killed.sqlite"
[ "$(count "$F/killed.sqlite")" = "200 200" ] || { echo "after the kills: $(count "$F/killed.sqlite") (jobs, distinct)" >&2; exit 1; }
[ "$(dump "$F/killed.sqlite")" = "$want" ] || { echo "the killed-and-resumed database differs from the serial run's" >&2; exit 1; }
echo "200 jobs, each once, equal to the serial run's"

echo "== two workers on one database with no shards: the flights' claims keep them apart"
"$CROSSID" batch "$F/sub.csv" --db "$F/shared.sqlite" >/dev/null &
w1=$!
"$CROSSID" batch "$F/sub.csv" --db "$F/shared.sqlite" >/dev/null
wait "$w1"
[ "$(count "$F/shared.sqlite")" = "200 200" ] && [ "$(dump "$F/shared.sqlite")" = "$want" ] \
  || { echo "two unsharded workers: $(count "$F/shared.sqlite") jobs, or another database" >&2; exit 1; }
echo "200 jobs, each once, equal to the serial run's"

echo "== Slurm: an array of 4 tasks on a one-node cluster, merged"
if command -v slurmctld >/dev/null && command -v munged >/dev/null && [ "$(id -u)" = 0 ]; then
  slurm=$work/slurm
  SLURM_CONF=$(scripts/slurm-local.sh start "$slurm")
  export SLURM_CONF
  "$CROSSID" batch "$F/sub.csv" --emit-slurm --shards 4 --shard-dir "$F/shards" --db "$F/slurm.sqlite" -o "$F/fleet.sbatch"
  mkdir -p "$F/shards"
  sbatch --wait --quiet "$F/fleet.sbatch"
  "$CROSSID" batch merge -o "$F/slurm.sqlite" "$F"/shards/shard-*.sqlite
  [ "$(dump "$F/slurm.sqlite")" = "$want" ] || { echo "the Slurm array's merged database differs from the serial run's" >&2; exit 1; }
  echo "equal to the serial run's"
else
  echo "Slurm (slurm-wlm, munge) is not installed or this is not root: skipped" >&2
  [ -z "${CROSSID_REQUIRE_SLURM:-}" ] || exit 1
fi
echo "fleet: every check passed"
