#!/bin/bash
# The simulated lab's own calibrations, made by the procedures a lab runs (docs/navigation.md, docs/robot.md) on the
# calibration scenarios, with the default rig's factory errors (calibration_errors: scale 1, seed 1):
#   resources/rig/hand_eye.json         the robot-held camera on the flange (calibrate hand-eye --views), through
#                                       the calibrated cam_from_cam_rgb
#   resources/rig/lab-tof.json          the depth camera's colour camera against its depth sensor (calibrate
#                                       depth-colour), marker2 on the robot base, the pv against the ToF (calibrate
#                                       marker2, pv)
#   resources/rig/lab-stereo.json       the same with the pv against the stereo pair
# (resources/tools/hand_eye_demo.json is the perfect rig's: calibration_errors.scale 0.)
# Run after a build: bash scripts/calibrate-lab-rig.sh [path/to/hipnav-cli]
set -euo pipefail
cd "$(dirname "$0")/.."
cli=$(realpath "${1:-build/app/cli/hipnav-cli}")
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
root=$(pwd)
scenarios=$root/resources/scenarios rig=$root/resources/rig
mkdir -p "$rig"
cd "$tmp"  # the recordings' and files' names, which the files' "source" cites, are the same on every run
ln -s "$rig" rig
"$cli" sim "$scenarios/depth-colour-views.json" --out depth-colour-views >/dev/null
"$cli" calibrate depth-colour depth-colour-views --out depth-colour.json
rm -rf depth-colour-views  # 280 MB of depth
"$cli" sim "$scenarios/hand-eye-views.json" --out hand-eye-views >/dev/null
"$cli" calibrate hand-eye hand-eye-views --views --rig-calibration depth-colour.json --out rig/hand_eye.json
"$cli" sim "$scenarios/marker2-views.json" --out marker2-views >/dev/null
for sensor in tof stereo; do
  scenario=$scenarios/pv-calibration.json
  [ "$sensor" = stereo ] && scenario=$scenarios/pv-calibration-stereo.json
  "$cli" sim "$scenario" --out "pv-$sensor" >/dev/null
  out=rig/lab-$sensor.json
  cp depth-colour.json "$out"
  "$cli" calibrate marker2 marker2-views --hand-eye rig/hand_eye.json --rig-calibration "$out" --out "$out"
  "$cli" calibrate pv "pv-$sensor" --sensor $sensor --out "$out"
done
