#!/usr/bin/env bash
# Set-up as scripts/setup.sh, then every test: the unit and CLI tests through CTest, the readers',
# the fleet's and every CLI test again under AddressSanitizer and UndefinedBehaviorSanitizer (the
# program sanitised), then a seeded random campaign of hostile options and inputs over every subcommand.
set -euo pipefail
cd "$(dirname "$0")/.."
# Each section says when it starts (seconds since the script began): where CI's time goes.
section() { echo "== $* (at ${SECONDS} s)"; }
# The third-party logs beside the repository (CI has them; a user's clone has not).
SHARED=${CROSSID_SHARED_DIR:-../shared}
# The test build treats every compiler warning (-Wall -Wextra -Wpedantic) as an error.
# chromium: the interactive reports are opened in a real browser (scripts/browser-test.sh).
# parallel, slurm-wlm, munge: the fleet runs on GNU parallel and a Slurm array (scripts/fleet-test.sh).
# python3-pytest, -pandas, -matplotlib: the Python module's tests and its tutorial (tests/python).
EXTRA_PACKAGES="clang-format-14 chromium parallel slurm-wlm munge python3-pytest python3-pandas python3-matplotlib" \
  scripts/setup.sh -DCROSSID_WERROR=ON

section "formatting: every C++ file as the repository's .clang-format writes it"
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  mapfile -t sources < <(git ls-files '*.cc' '*.h')
else
  mapfile -t sources < <(find apps lib tests -name '*.cc' -o -name '*.h')
fi
clang-format-14 --dry-run --Werror "${sources[@]}" 2>&1 | head -40
if ! clang-format-14 --dry-run --Werror "${sources[@]}" >/dev/null 2>&1; then
  echo "format differs: run  clang-format-14 -i \$(git ls-files '*.cc' '*.h')" >&2
  exit 1
fi
echo "${#sources[@]} files formatted"

# The sanitizer build starts now, beside the Release tests and the campaigns below (which run one
# program at a time and leave a core idle), at a lower priority so that they keep theirs.
if [ ! -f build-asan/CMakeCache.txt ] || ! grep -q "CMAKE_BUILD_TYPE:STRING=Sanitize" build-asan/CMakeCache.txt \
  || ! grep -q "CROSSID_WERROR:BOOL=ON" build-asan/CMakeCache.txt; then
  rm -rf build-asan
  GEN=()
  command -v ninja >/dev/null && GEN=(-G Ninja)
  # -O1 with line tables only: a sanitised build that compiles in minutes on two cores, keeps
  # its asserts, and still names the file and line of a fault.
  cmake -S . -B build-asan "${GEN[@]}" -DCMAKE_BUILD_TYPE=Sanitize -DCMAKE_CXX_FLAGS_SANITIZE="-O1 -g1" \
    -DCROSSID_SANITIZE=ON -DCROSSID_WERROR=ON -DCROSSID_BUILD_BENCHMARKS=OFF >/dev/null
fi
setsid nice -n 10 cmake --build build-asan -j "${JOBS:-2}" >build-asan/build.log 2>&1 &
asan_build=$!
trap 'kill -- -"$asan_build" 2>/dev/null || true' EXIT

section "tests (Release build)"
ctest --test-dir build --output-on-failure -j "${JOBS:-2}"

section "the Python module, as installed (tests/python: every binding against the CLI, the tutorial)"
(cd tests/python && CROSSID_EXE="$PWD/../../build/apps/crossid/crossid" /usr/bin/python3 -m pytest -q -p no:cacheprovider .)

section "the interactive reports in headless chromium (scripts/browser-test.sh)"
scripts/browser-test.sh build/apps/crossid/crossid

section "the README's recipes on the logs in ../shared (scripts/recipes.sh)"
scripts/recipes.sh build/apps/crossid/crossid

section "the fleet: 1,000 flights through batch and trend, kill -9, GNU parallel, a Slurm array (scripts/fleet-test.sh)"
if [ "$(id -u)" = 0 ]; then export CROSSID_REQUIRE_SLURM=1; fi
scripts/fleet-test.sh build/apps/crossid/crossid

section "the tests and the campaign that read ../shared, once more with it hidden (as in a clone without it)"
# They must skip cleanly, each saying what it skipped, and the campaign draw its seeds from data/.
hidden=$(mktemp -d)/no-shared
CROSSID_SHARED_DIR=$hidden ctest --test-dir build --output-on-failure -j "${JOBS:-2}" \
  -R '^(RealLogs|Ulog|ArduPilot|Blackbox|BetaflightRate|Dataflash|CliSystemId|CliBlackbox|CliDataflash|CliImport)\.|^UlogCsvEqualsPyulog$'
CROSSID_SHARED_DIR=$hidden scripts/recipes.sh build/apps/crossid/crossid
(cd tests/python && CROSSID_SHARED_DIR=$hidden CROSSID_EXE="$PWD/../../build/apps/crossid/crossid" \
  /usr/bin/python3 -m pytest -q -p no:cacheprovider -rs . -k "ulog or dataflash or real_flight")
CROSSID_SHARED_DIR=$hidden python3 tests/campaign/campaign.py --exe build/apps/crossid/crossid \
  --cases "${CAMPAIGN_HIDDEN_CASES:-150}" --seed 2

section "seeded random campaign over every subcommand (Release build)"
# (1,200 cases in CI, which must stay well under 30 minutes on two cores; the campaigns of 10,000 and
# more that the reliability issues were closed on are run by hand: CAMPAIGN_CASES=10000.)
python3 tests/campaign/campaign.py --exe build/apps/crossid/crossid --cases "${CAMPAIGN_CASES:-1200}" --seed 1

section "the readers', the fleet's and every CLI test again under ASan + UBSan (the program itself too)"
if ! wait "$asan_build"; then
  tail -40 build-asan/build.log
  echo "the sanitizer build failed (build-asan/build.log)" >&2
  exit 1
fi
echo "sanitizer build: $(grep -c '^\[' build-asan/build.log) steps (build-asan/build.log)"
# (The numeric stages' own unit tests are the Release run's: tests/CMakeLists.txt leaves them out of
# the sanitised build, whose program still runs their code through every CLI test.)
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --test-dir build-asan --output-on-failure -j "${ASAN_JOBS:-3}" --timeout 600 \
  -E '^CliBlackbox\.TheClosedLoopFitThroughBetaflightsPid$'
# (That one is the Release run's: 69 s sanitised, the longest by far; the closed-loop fit and the
# blackbox decoder it runs are sanitised through CliSystemId's closed-loop route and CliBlackbox's others.)


section "libFuzzer on the INS packet codec (stream decoding and encode -> decode round trips) (when clang is installed)"
probe='extern "C" int LLVMFuzzerTestOneInput(const unsigned char*, unsigned long) { return 0; }'
if command -v clang++ >/dev/null 2>&1 && echo "$probe" | clang++ -x c++ -fsanitize=fuzzer - -o /tmp/crossid-fuzz-probe 2>/dev/null; then
  mkdir -p build-fuzz
  # The three fuzzers are compiled side by side (nothing else runs now).
  clang++ -std=c++20 -O1 -g -Wall -Wextra -Werror -fsanitize=fuzzer,address,undefined -Ilib tests/fuzz/fuzz_ins_decoder.cc \
    lib/serial/ins_packet.cc -o build-fuzz/fuzz_ins_decoder &
  c1=$!
  # The DataFlash reader, seeded with the shared real logs when they are there.
  clang++ -std=c++20 -O1 -g -Wall -Wextra -Werror -fsanitize=fuzzer,address,undefined -Ilib tests/fuzz/fuzz_dataflash.cc \
    lib/dataflash/dataflash.cc lib/common/atomic_file.cc lib/common/error.cc lib/common/memory.cc \
    lib/common/numbers.cc lib/common/text.cc -lfmt -o build-fuzz/fuzz_dataflash &
  c2=$!
  mkdir -p build-fuzz/dataflash-corpus
  cp "$SHARED"/data/ardupilot/*.bin "$SHARED"/data/ardupilot/*.BIN build-fuzz/dataflash-corpus/ 2>/dev/null || true
  # The blackbox decoder, seeded with the heads of the shared real logs (headers and first frames).
  clang++ -std=c++20 -O1 -g -Wall -Wextra -Werror -fsanitize=fuzzer,address,undefined -Ilib tests/fuzz/fuzz_blackbox.cc \
    lib/blackbox/blackbox.cc lib/common/atomic_file.cc lib/common/error.cc lib/common/memory.cc \
    -lfmt -o build-fuzz/fuzz_blackbox
  wait "$c1"
  wait "$c2"
  mkdir -p build-fuzz/blackbox-corpus
  for f in data/real/*.BFL "$SHARED"/data/real/*/test/*.bbl "$SHARED"/data/real/*/src/test-data/*; do
    [ -f "$f" ] && head -c 12000 "$f" >"build-fuzz/blackbox-corpus/$(basename "$f")"
  done
  # The three fuzz for 20 s each, side by side (each is one process).
  build-fuzz/fuzz_ins_decoder -max_total_time=20 -seed=1 -max_len=2048 >build-fuzz/fuzz.log 2>&1 &
  f1=$!
  build-fuzz/fuzz_dataflash -max_total_time=20 -seed=1 -max_len=16384 build-fuzz/dataflash-corpus \
    >build-fuzz/fuzz-dataflash.log 2>&1 &
  f2=$!
  build-fuzz/fuzz_blackbox -max_total_time=20 -seed=1 -max_len=16384 build-fuzz/blackbox-corpus \
    >build-fuzz/fuzz-blackbox.log 2>&1 &
  f3=$!
  for run in "$f1:build-fuzz/fuzz.log" "$f2:build-fuzz/fuzz-dataflash.log" "$f3:build-fuzz/fuzz-blackbox.log"; do
    pid=${run%%:*} log=${run#*:}
    if ! wait "$pid"; then
      tail -30 "$log"
      echo "fuzzing found a fault: $log" >&2
      exit 1
    fi
    echo "$log: $(grep -E "^Done|#[0-9]+ *DONE" "$log" | tail -1 || true)"
  done
else
  echo "clang with libFuzzer is not installed: skipped"
fi

section "install and find_package(crossid) from another project"
prefix=$(mktemp -d)
trap 'rm -rf "$prefix"' EXIT  # (the sanitizer build has ended: its trap is no longer needed)
cmake --install build --prefix "$prefix/usr" >/dev/null
cmake -S tests/install -B "$prefix/consumer" -DCMAKE_PREFIX_PATH="$prefix/usr" >/dev/null
cmake --build "$prefix/consumer" >/dev/null
"$prefix/consumer/consumer" data/flights/sample.log data/vehicles/thesis.yaml
"$prefix/usr/bin/crossid" --version
# The Python package, under the prefix as Debian's python3 lays it out.
repo=$PWD
(cd / && PYTHONPATH=$(echo "$prefix"/usr/lib/python3*/dist-packages) /usr/bin/python3 -c \
  'import crossid; d = crossid.read_log("'"$repo"'/data/flights/sample.log"); print("python:", crossid.__file__, len(d))')
# The install carries the man page, the completions, the documentation and the bundled data.
for f in share/man/man1/crossid.1 share/bash-completion/completions/crossid share/zsh/vendor-completions/_crossid \
  share/doc/crossid/reports.md share/doc/crossid/README.md share/crossid/data/flights/sample.log; do
  if [ ! -s "$prefix/usr/$f" ]; then
    echo "cmake --install did not install $f" >&2
    exit 1
  fi
done
section "every test passed"
