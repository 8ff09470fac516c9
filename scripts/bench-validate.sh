#!/usr/bin/env bash
# validate at the size of real logs: a seeded 10-minute 2 kHz cruise-roll flight (1.2 M samples,
# the thesis's first-order model 4.37 ms behind the stick), `crossid validate --no-full-model`
# with the model chosen from the log and named (--model), whole process, median wall time of RUNS
# runs; with BASELINE=path/to/another/crossid, that binary's figures in the same run, alternated,
# and the ratio.
#   scripts/bench-validate.sh [RUNS]     (builds first)
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=scripts/bench-common.sh
. scripts/bench-common.sh
scripts/setup.sh >&2
runs=${1:-3}
bench_identify_env
bench_validation_flight
echo "== validate, gyro cruise roll, 10 min at 2 kHz (1.2 M samples), --no-full-model"
for how in chosen named; do
  args=(validate -p "$tmp/v.yaml" "$log" --no-full-model)
  [ "$how" = named ] && args+=(--model gyro-cruise-roll)
  now=() base=()
  for _ in $(seq "$runs"); do
    now+=("$(runs=1 median_time "$CROSSID" "${args[@]}")")
    [ -n "${BASELINE:-}" ] && base+=("$(runs=1 median_time "$BASELINE" "${args[@]}")")
  done
  line="  model $how: crossid $(median "${now[@]}") s"
  if [ -n "${BASELINE:-}" ]; then
    line+=", baseline $(median "${base[@]}") s"
    line+=$(awk -v a="$(median "${now[@]}")" -v b="$(median "${base[@]}")" 'BEGIN {printf ", %.2fx faster", b / a}')
  fi
  echo "$line"
done
