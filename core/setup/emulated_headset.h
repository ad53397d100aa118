// A simulated HoloLens 2 on the hl2ss ports: what a scenario's headset has that hl2ss serves (the AHAT, the front
// VLC pair, the PV) added to an hl2ss Emulator with the simulator's calibration, and each simulator frame sent as
// the headset sends it (with the head's pose; the operator's spoken commands heard when the simulator says them).
// `hipnav-cli hl2ss-emulate` and the tests of a live headset feed the emulator through these.
#pragma once

#include <cstdint>
#include <string>

#include "devices/hl2ss/emulator.h"
#include "sensors/frames.h"

namespace hipnav::sim {
class SimSource;
struct Scenario;
}  // namespace hipnav::sim

namespace hipnav::setup {

struct EmulatedSensors {
  bool ahat = false, vlc = false, pv = false;
};
// The scenario's HoloLens 2 sensors (tof/stereo sensor "hololens2", the PV when enabled); throws InvalidInput naming
// `file` when it has neither an AHAT nor a front VLC pair.
EmulatedSensors emulatedSensors(const sim::Scenario& scenario, const std::string& file);
// Adds those sensors (and voice input) to the emulator, before its start().
void addEmulatedSensors(devices::hl2ss::Emulator& emulator, const sim::SimSource& source, const sim::Scenario& scenario,
                        const EmulatedSensors& sensors);

struct EmulatedCounts {
  std::uint64_t ahat = 0, vlc = 0, pv = 0, said = 0;
};
// Sends one simulator frame the headset would stream (others are ignored); a spoken command is said at its time
// (`utc_offset_ticks`: the emulator's). Counts what went out.
void sendEmulatedFrame(devices::hl2ss::Emulator& emulator, const sim::SimSource& source, std::uint64_t utc_offset_ticks,
                       const std::string& stream, const sensors::Frame& frame, EmulatedCounts& counts);

}  // namespace hipnav::setup
