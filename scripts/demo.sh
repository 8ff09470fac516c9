#!/usr/bin/env bash
# Set-up as scripts/setup.sh, then the main job on the bundled data/: the thesis's
# identification campaign (trims, every identification, validation, the tune of chapter 4's
# autopilot) on the flights in data/flights/,
# starting from a vehicle file that holds only the ground measurements. Ends by printing
# where the vehicle file is.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
CROSSID=build/apps/crossid/crossid
F=data/flights
out=build/campaign
mkdir -p "$out"
V=$out/vehicle.yaml
# What is known before any experiment: the weighing scale and a ruler.
cat > "$V" <<'YAML'
format: crossid-params/1
vehicle: {mass: 1.37, arm_length: 0.325, drag: 0.05}
YAML
step() { echo; echo "== $*"; "$@"; }
# Ground experiments (section 3.3.1).
step "$CROSSID" inertia data/ground/rig.yaml -p "$V"
step "$CROSSID" cg data/ground/photos.yaml -p "$V"
step "$CROSSID" identify static data/ground/thrust_stand.csv data/ground/step.csv -p "$V"
step "$CROSSID" info "$F/trim_hover.log"
step "$CROSSID" identify trim "$F/trim_hover.log" --range 10:50 -p "$V"
step "$CROSSID" segment "$F/hover_roll_est.log" --channel ua
step "$CROSSID" chirp --fit "$F/hover_roll_est.log" --channel ua --range 10:40
for axis in roll pitch; do
  step "$CROSSID" identify gyro --mode hover --axis $axis --tie-poles "$F/hover_${axis}_est.log" -p "$V"
done
step "$CROSSID" identify gyro --mode hover --axis yaw --delay "$F/hover_yaw_est.log" -p "$V"
for axis in roll pitch yaw; do
  step "$CROSSID" identify gyro --mode cruise --axis $axis --delay "$F/cruise_${axis}_est.log" -p "$V"
done
step "$CROSSID" identify thrust "$F/throttle_est.log" -p "$V"
step "$CROSSID" identify yaw "$F/rudder_est.log" -p "$V"
# Validation (section 3.5) on the flights kept aside for it, with a report.
status=0
step "$CROSSID" validate -p "$V" "$F"/hover_{roll,pitch,yaw}_val.log "$F"/cruise_{roll,pitch,yaw}_val.log \
  --report "$out/report" || status=$?
step "$CROSSID" validate -p "$V" --model thrust "$F/throttle_val.log" --no-full-model || status=$?
step "$CROSSID" validate -p "$V" --model yaw "$F/rudder_val.log" --no-full-model || status=$?
# Tune (chapter 4): the autopilot's loops designed on the identified models (attitude first, then the
# position loops whose Table 4.1 gains are unstable), verified in the flight core, written into
# control.tuned; then the flight core holds position in wind with them.
step "$CROSSID" tune -p "$V" --loop all --report "$out/tune" || status=$?
step "$CROSSID" simulate -p "$V" --scenario position-hold --gyro-mode cruise -o "$out/position_hold_tuned.log" \
  || status=$?
echo
echo "vehicle file: $V"
echo "report:       $out/report/index.html"
echo "tune:         $out/tune/index.html"
exit $status
