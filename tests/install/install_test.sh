#!/usr/bin/env bash
# make test: install into a temporary prefix, move it to another (a relocated install), hide the checkout and the
# build folder, and run the demo and the window from the prefix. Nothing may be written into the prefix or the
# current directory; the demo's recording goes to the user's XDG data folder.
#   install_test.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
. "$(dirname "$0")/hidden_checkout.sh"
prepare install "$@"  # build, source, work; skips (77) without mount namespaces

cmake --install "$build" --prefix "$work/first-prefix" --strip > "$work/install.log"
mv "$work/first-prefix" "$work/prefix"
prefix=$work/prefix
for f in bin/hipnav bin/hipnav-cli bin/hipnav-headset share/hipnav/resources/models/femur_right_mm.stl \
         share/hipnav/plans/demo.plan.json share/man/man1/hipnav-cli.1.gz share/applications/hipnav.desktop; do
  [[ -e "$prefix/$f" ]] || fail "the install lacks $f"
done
(cd "$prefix" && find . -type f -exec md5sum {} + | sort) > "$work/prefix.before"

[[ $(run_installed "$work" ls -A "$source" "$build" | grep -cv ':$') -eq 0 ]] || fail "the checkout is not hidden"

echo "== hipnav-cli demo from the relocated prefix, checkout hidden"
run_installed "$work" "$prefix/bin/hipnav-cli" demo > "$work/demo.log" 2>&1 || { cat "$work/demo.log"; fail "hipnav-cli demo failed"; }
tail -6 "$work/demo.log"
recording=$work/home/.local/share/hipnav/recordings/demo
grep -q "green where the truth is not: head 0, shaft 0 frames" "$work/demo.log" || fail "the demo's guidance was not checked against its truth"
for f in session.hnrec truth.jsonl drill_calibration.json guidance.jsonl; do
  [[ -s "$recording/$f" ]] || fail "the demo wrote no $f into the user's data folder $recording"
done

echo "== the simulator's depth camera through OpenNI2 from the prefix (its driver in the prefix's private folder)"
run_installed "$work" "$prefix/bin/hipnav-cli" devices > "$work/devices.log" 2>&1 || { cat "$work/devices.log"; fail "hipnav-cli devices failed"; }
grep -q "libHipnavSim.so.0" "$work/devices.log" || { cat "$work/devices.log"; fail "the installed OpenNI2 folder lacks the simulator's driver"; }
grep -q "not available" "$work/devices.log" && { cat "$work/devices.log"; fail "the simulator's camera is not available installed"; }
run_installed "$work" "$prefix/bin/hipnav-cli" register --source "openni2:hipnav-sim://$prefix/share/hipnav/resources/scenarios/register-depth.json?pace=manual" \
  --duration 1 --roi 0,0,700,70 --out "$work/home/live.jsonl" > "$work/register.log" 2>&1 || { cat "$work/register.log"; fail "register on the simulator's camera failed"; }
grep -q "register: 30 depth frames" "$work/register.log" || { cat "$work/register.log"; fail "register did not read the camera's 30 frames"; }

echo "== hipnav --quit-after from the prefix, on a virtual display"
run_installed "$work" xvfb-run -a -s "-screen 0 1280x800x24" "$prefix/bin/hipnav" --quit-after 4 \
  --screenshot "$work/window.png" > "$work/window.log" 2>&1 || { cat "$work/window.log"; fail "hipnav --quit-after failed"; }
grep "hipnav: session at" "$work/window.log"
grep -q "hipnav: error" "$work/window.log" && { cat "$work/window.log"; fail "the window reported an error"; }
[[ -s "$work/window.png" ]] || fail "the window saved no screenshot"

echo "== a data folder that is not there is named"
if run_installed "$work" env HIPNAV_RESOURCE_DIR=/nonexistent "$prefix/bin/hipnav-cli" demo > "$work/missing.log" 2>&1; then
  fail "hipnav-cli demo ran without its resources"
fi
grep -q "HIPNAV_RESOURCE_DIR=/nonexistent: not a folder" "$work/missing.log" || { cat "$work/missing.log"; fail "the missing folder was not named"; }
if run_installed "$work" env HIPNAV_PLAN_DIR=/nonexistent xvfb-run -a "$prefix/bin/hipnav" --quit-after 2 > "$work/missing.log" 2>&1; then
  fail "the window ran without its plans"
fi
grep -q "hipnav: HIPNAV_PLAN_DIR=/nonexistent: not a folder" "$work/missing.log" || { cat "$work/missing.log"; fail "the window did not name the missing folder"; }

echo "== nothing written into the prefix or the current directory"
(cd "$prefix" && find . -type f -exec md5sum {} + | sort) > "$work/prefix.after"
diff "$work/prefix.before" "$work/prefix.after" || fail "the programs changed their installation"
[[ -z "$(ls -A "$work/cwd")" ]] || fail "the programs wrote into the current directory: $(ls -A "$work/cwd")"
echo "install test passed"
