# Helpers the bench-*.sh scripts share (sourced, not run).

# The median of the numbers given.
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }

# The median wall time, in seconds, of $runs runs of "$@" (its output discarded).
median_time() {
  local times=()
  for _ in $(seq "$runs"); do
    local t0 t1
    t0=$(date +%s.%N)
    "$@" >/dev/null 2>&1
    t1=$(date +%s.%N)
    times+=("$(awk -v a="$t0" -v b="$t1" 'BEGIN {print b - a}')")
  done
  printf '%.3f' "$(median "${times[@]}")"
}

# Installs what the benchmarks use beyond the build (SciPy for the peer's side, GNU time for peak
# memory) and builds what is missing, through scripts/setup.sh (idempotent; its output on stderr).
bench_setup() { EXTRA_PACKAGES="python3-scipy time ${EXTRA_PACKAGES:-}" scripts/setup.sh >&2; }

# The programs the identification benchmarks run, and $tmp, a scratch folder removed at exit.
bench_identify_env() {
  CROSSID=build/apps/crossid/crossid
  SYNTH=build/tests/make_synthetic_log
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
}

# The validation benchmarks' flight: a seeded 10-minute 2 kHz cruise-roll log (1.2 M samples, the
# thesis's first-order model 4.37 ms behind the stick) as $log, and the thesis vehicle as $tmp/v.yaml
# (after bench_identify_env).
bench_validation_flight() {
  cp data/vehicles/thesis.yaml "$tmp/v.yaml"
  log="$tmp/cruise_10min.log"
  "$SYNTH" cruise-roll "$log" --rate 2000 --duration 600 --delay 0.00437 --seed 5
}
