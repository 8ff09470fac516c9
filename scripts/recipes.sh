#!/usr/bin/env bash
# The README's recipes, run on the third-party logs in ../shared (each skipped, saying so, when its
# log is absent): a Betaflight blackbox, an ArduPilot SystemID sweep, a PX4 flight. Every step's
# exit status is checked and the figures the README quotes are looked for in the output, so that a
# recipe that stops working fails here.
#   scripts/recipes.sh [CROSSID]        (default build/apps/crossid/crossid)
set -euo pipefail
cd "$(dirname "$0")/.."
CROSSID=$(realpath "${1:-build/apps/crossid/crossid}")
SHARED=$(realpath -m "${CROSSID_SHARED_DIR:-../shared}")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
failed=0
# run EXPECTED_STATUS PATTERN COMMAND...: the command's status must be EXPECTED_STATUS and its output
# (stdout and stderr) must hold PATTERN (a fixed string; empty: anything).
run() {
  local want=$1 pattern=$2
  shift 2
  echo "\$ crossid ${*:2}" | sed "s|$SHARED|../shared|g"
  local status=0
  "$@" >out.txt 2>&1 || status=$?
  if [ "$status" != "$want" ]; then
    echo "recipes: exit status $status, expected $want" >&2
    sed -n 1,20p out.txt >&2
    failed=1
  elif [ -n "$pattern" ] && ! grep -qF -- "$pattern" out.txt; then
    echo "recipes: the output lacks \"$pattern\"" >&2
    sed -n 1,20p out.txt >&2
    failed=1
  fi
}

bbl=$SHARED/data/real/gimbal-ghost/test/btfl_001.bbl
if [ -f "$bbl" ]; then
  echo "== Betaflight: a rate model from a blackbox log, validated on another flight of the quad"
  run 0 "log 3:" "$CROSSID" info "$bbl"
  run 0 "5 channels over 130.02 s" "$CROSSID" view "$bbl" --log 3 p q r sp_p m1
  run 0 "at 250 Hz" "$CROSSID" import "$bbl" --log 3 -o flight3.log
  run 0 "at 250 Hz" "$CROSSID" import "$bbl" --log 2 -o flight2.log
  run 0 "written to quad.yaml: gyro.cruise.roll_rate" \
    "$CROSSID" identify gyro --mode rate --axis roll --delay --input setpoint flight3.log -p quad.yaml
  run 0 "written to quad.yaml: gyro.cruise.pitch_rate" \
    "$CROSSID" identify gyro --mode rate --axis pitch --delay --input setpoint flight3.log -p quad.yaml
  # Log 2 ends in a crash: validated up to it (the refusal names the range). The thesis's 1 rad/s
  # error limit is its own vehicle's: this quad's is half the output's range (the default).
  run 3 "not one regime" "$CROSSID" validate -p quad.yaml --model gyro-cruise-roll --input setpoint flight2.log \
    --no-full-model
  run 0 "passes" "$CROSSID" validate -p quad.yaml --model gyro-cruise-roll --model gyro-cruise-pitch \
    --input setpoint flight2.log --range 0:88 --no-full-model
  run 0 "final value" "$CROSSID" step flight3.log --input sp_p --output p
  run 0 "within +-2.51 (the logged rounding)" "$CROSSID" controller "$bbl" --log 3
  run 0 "written to quad.yaml: process.roll" "$CROSSID" identify process flight3.log --input ctl_roll --output p \
    --structure P0DI --closed-loop --name roll -p quad.yaml
  run 0 "passes" "$CROSSID" validate -p quad.yaml --model process.roll --closed-loop flight2.log --range 0:88
  run 0 "read back through its controller: the designed loop" "$CROSSID" tune -p quad.yaml --loop rate \
    --process roll --like flight3.log
  run 0 "parameters for betaflight into roll.txt" "$CROSSID" tune -p quad.yaml --export betaflight -o roll.txt
  # The quad's three logs as a fleet of one: batch records the two crashes' refusals, trend the rest.
  run 0 "at 250 Hz" "$CROSSID" import "$bbl" --log 1 -o flight1.log
  printf 'vehicle,date,log,jobs,base\n' >fleet.csv
  for k in 1 2 3; do
    echo "roma,2026-06-0$k,flight$k.log,gyro --mode rate --axis roll --delay --input setpoint;gyro --mode rate --axis pitch --delay --input setpoint,quad.yaml"
  done >>fleet.csv
  run 0 "6 jobs: 6 run (2 ok, 4 refused by their verdict, 0 failed)" "$CROSSID" batch fleet.csv
  run 0 "6 already stored" "$CROSSID" batch fleet.csv
  run 0 "(1 flight; 8 for an alarm" "$CROSSID" trend fleet.sqlite
  run 0 "flight2.log [gyro --mode rate --axis roll --delay --input setpoint] refused: crossid identify gyro: flight2.log: not one regime" \
    "$CROSSID" trend fleet.sqlite --failed
else
  echo "recipes: the Betaflight recipe skipped ($bbl is absent)"
fi

sweep=$SHARED/data/ardupilot/synthetic_systemid_roll.bin
if [ -f "$sweep" ]; then
  echo "== ArduPilot SystemID: the roll plant from a mixer sweep, in both domains"
  run 0 "SID_AXIS 10 (mixer roll), 0.5 to 20 Hz" "$CROSSID" segment "$sweep" --systemid
  run 0 "at 400 Hz" "$CROSSID" import "$sweep" --systemid 1 -o sweep.log
  # The mixer holds its input over each loop and the rate is sampled at the loop's end: the import
  # records zoh and a one-loop output shift (docs/import.md), which identify uses unless told.
  run 0 "fitted with --intersample zoh --output-shift 0.0025 as its import recorded" "$CROSSID" identify process \
    sweep.log --input ctl_roll --output sid_p --structure P2D --name roll -p quad.yaml
  run 0 "written to quad.yaml: process.roll_freq" "$CROSSID" identify process sweep.log --input ctl_roll \
    --output sid_p --structure P2D --domain frequency --name roll_freq -p quad.yaml
  run 0 "excited" "$CROSSID" frf sweep.log --input ctl_roll --output sid_p
  run 0 "passes" "$CROSSID" validate -p quad.yaml --model process.roll sweep.log --no-full-model
  run 0 "the gyro of the row before" "$CROSSID" controller "$sweep"
  run 0 "written to quad.yaml: process.roll_cl" "$CROSSID" identify process sweep.log --input ctl_roll \
    --output sid_p --structure P2D --output-shift 0.0025 --closed-loop --setpoint ref_phi --name roll_cl -p quad.yaml
  run 0 "predicted:" "$CROSSID" margins sweep.log --plant-input ctl_roll --injection sid_targ -p quad.yaml \
    --model roll_cl --setpoint ref_phi
  run 0 "measured on sweep.log (its SystemID sweep): crossover 1.15 Hz" "$CROSSID" tune -p quad.yaml --loop rate \
    --process roll_cl --like sweep.log --setpoint ref_phi
  run 0 "parameters for ardupilot into roll.param" "$CROSSID" tune -p quad.yaml --export ardupilot -o roll.param
else
  echo "recipes: the ArduPilot recipe skipped ($sweep is absent)"
fi

zmr=$SHARED/data/real/kd0aij-impulse-response/sample_ulogs/ZMR250/flips_250
if [ -d "$zmr" ]; then
  echo "== PX4: a rate model from pyulog's CSV topics of a flight with flips"
  run 0 "from 8 files (px4)" "$CROSSID" import "$zmr"/log001_*.csv -o zmr.log
  # Its rates start with NaN: the refusal names the complete stretch, which the next step takes.
  run 1 "the longest complete stretch is 11.44-100.06 s" \
    "$CROSSID" identify gyro --mode rate --axis roll --delay --input setpoint zmr.log -p quad.yaml
  run 0 "written to quad.yaml: gyro.cruise.roll_rate" "$CROSSID" identify gyro --mode rate --axis roll --delay \
    --input setpoint zmr.log -p quad.yaml --range 11.44:100.06
else
  echo "recipes: the PX4 recipe skipped ($zmr is absent)"
fi

if [ "$failed" != 0 ]; then
  echo "recipes: FAILED" >&2
  exit 1
fi
echo "recipes: every step as the README says"
