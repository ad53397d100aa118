#!/bin/bash
# The simulated lab's own calibrations, made by the procedures a lab runs (docs/navigation.md, docs/robot.md) on the
# calibration scenarios, with the default rig's factory errors (calibration_errors: scale 1, seed 1):
#   resources/rig/hand_eye.json         the robot-held camera on the flange (calibrate hand-eye --views)
#   resources/rig/lab-tof.json          marker2 on the robot base + the pv against the ToF (calibrate marker2, pv)
#   resources/rig/lab-stereo.json       marker2 on the robot base + the pv against the stereo pair
# (resources/tools/hand_eye_demo.json, which the depth scenarios name, is the perfect rig's until their default
# becomes scale 1.) Run after a build: bash scripts/calibrate-lab-rig.sh [path/to/hipnav-cli]
set -euo pipefail
cd "$(dirname "$0")/.."
cli=$(realpath "${1:-build/app/cli/hipnav-cli}")
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
root=$(pwd)
scenarios=$root/resources/scenarios rig=$root/resources/rig
mkdir -p "$rig"
cd "$tmp"  # the recordings' names, which the files' "source" cites, are the same on every run
"$cli" sim "$scenarios/hand-eye-views.json" --out hand-eye-views >/dev/null
"$cli" calibrate hand-eye hand-eye-views --views --out "$rig/hand_eye.json"
"$cli" sim "$scenarios/marker2-views.json" --out marker2-views >/dev/null
for sensor in tof stereo; do
  scenario=$scenarios/pv-calibration.json
  [ "$sensor" = stereo ] && scenario=$scenarios/pv-calibration-stereo.json
  "$cli" sim "$scenario" --out "pv-$sensor" >/dev/null
  out=$rig/lab-$sensor.json
  rm -f "$out"
  "$cli" calibrate marker2 marker2-views --hand-eye "$rig/hand_eye.json" --out "$out"
  "$cli" calibrate pv "pv-$sensor" --sensor $sensor --out "$out"
done
