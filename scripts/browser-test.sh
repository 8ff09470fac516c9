#!/usr/bin/env bash
# The interactive reports in a real browser: Debian's headless chromium, driven by playwright-core
# (pinned in tests/browser/package-lock.json, installed here with npm ci), opens the pages crossid
# writes and fails unless each loads without console errors, every figure drew data, every canvas
# holds ink, linked time axes zoom together and a screenshot is not blank (tests/browser/check_report.mjs).
# Pages: the bundled campaign's validation, a 10-minute 2 kHz validation (its size under 20 MB),
# the tune's report, and `crossid view` of the bundled logs and of shared real logs when ../shared is there.
#   scripts/browser-test.sh [CROSSID]      (chromium and npm installed by scripts/setup.sh's callers)
set -euo pipefail
cd "$(dirname "$0")/.."
CROSSID=${1:-build/apps/crossid/crossid}
SYNTH=${SYNTH:-build/tests/make_synthetic_log}
SHARED=${CROSSID_SHARED_DIR:-../shared}
work=build/browser-tests
mkdir -p "$work"
cp tests/browser/package.json tests/browser/package-lock.json "$work/"
if [ ! -d "$work/node_modules/playwright-core" ] || [ tests/browser/package-lock.json -nt "$work/node_modules/playwright-core/package.json" ]; then
  (cd "$work" && npm ci --no-audit --no-fund --loglevel=error)
fi
cp tests/browser/check_report.mjs "$work/"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
F=data/flights
cp data/vehicles/thesis.yaml "$tmp/v.yaml"
pages=()
# The campaign's validation: every gyro model on its validation flights, the full model too.
"$CROSSID" validate -p "$tmp/v.yaml" "$F"/hover_{roll,pitch,yaw}_val.log "$F"/cruise_{roll,pitch,yaw}_val.log \
  --report "$tmp/campaign" >/dev/null || [ $? -eq 3 ]
pages+=("$tmp/campaign/index.html")
# A 10-minute 2 kHz log (1.2 M samples): the report stays small (min/max envelopes).
"$SYNTH" cruise-roll "$tmp/long.log" --rate 2000 --duration 600 --delay 0.00437 --seed 5
"$CROSSID" validate -p "$tmp/v.yaml" "$tmp/long.log" --no-full-model --report "$tmp/long" >/dev/null || [ $? -eq 3 ]
size=$(stat -c %s "$tmp/long/index.html")
echo "10-minute 2 kHz validation report: $size bytes"
if [ "$size" -gt 20000000 ]; then
  echo "the 10-minute 2 kHz report is $size bytes, over 20 MB" >&2
  exit 1
fi
pages+=("$tmp/long/index.html")
# A log's channels over time and their spectra.
"$CROSSID" view "$F/cruise_roll_val.log" p q ua --output "$tmp/view-campaign" >/dev/null
pages+=("$tmp/view-campaign/index.html")
"$CROSSID" view "$tmp/long.log" --output "$tmp/view-long" >/dev/null
pages+=("$tmp/view-long/index.html")
# The --plot folders' pages: a flight's frequency response, a frequency-domain fit with its band, a
# step response.
"$CROSSID" frf "$F/cruise_roll_val.log" --input ua --output p --plot "$tmp/frf" >/dev/null
"$CROSSID" identify gyro --mode rate --axis roll --delay "$F/cruise_roll_est.log" -p "$tmp/v.yaml" --domain frequency \
  --dry-run --plot "$tmp/fit" >/dev/null
"$CROSSID" step "$F/cruise_roll_val.log" --input ua --output p --plot "$tmp/step" >/dev/null || [ $? -eq 3 ]
pages+=("$tmp/frf/index.html" "$tmp/fit/index.html")
[ -f "$tmp/step/index.html" ] && pages+=("$tmp/step/index.html")
# The tune's report: the roll loop's Bode and steps before and after.
"$CROSSID" tune -p "$tmp/v.yaml" --axis roll --dry-run --report "$tmp/tune" >/dev/null
pages+=("$tmp/tune/index.html")
# A small fleet's trend (3 vehicles x 12 flights, v03's K_f drifting): every chart, an alarm among them.
python3 scripts/make-fleet.py "$tmp/fleet" --vehicles 3 --flights 12 --duration 30 --exe "$CROSSID" 2>/dev/null
"$CROSSID" batch "$tmp/fleet/manifest.csv" >/dev/null
"$CROSSID" trend "$tmp/fleet/manifest.sqlite" --report "$tmp/trend" >/dev/null 2>&1
pages+=("$tmp/trend/index.html")
# Real flights recorded by others: a Betaflight blackbox's third log and a 1 kHz PX4 ULog.
bbl=$SHARED/data/real/gimbal-ghost/test/btfl_001.bbl
ulg=$SHARED/data/real/kd0aij-impulse-response/sample_ulogs/1KHz/S250/flight3/log1.ulg
if [ -f "$bbl" ] && [ -f "$ulg" ]; then
  "$CROSSID" view "$bbl" --log 3 --output "$tmp/view-bbl" >/dev/null 2>&1
  "$CROSSID" view "$ulg" --output "$tmp/view-ulg" >/dev/null 2>&1
  pages+=("$tmp/view-bbl/index.html" "$tmp/view-ulg/index.html")
else
  echo "browser-test: the shared real logs are absent ($SHARED): no page of them" >&2
fi
node "$work/check_report.mjs" "${pages[@]}" --screenshot "$work/shots"
