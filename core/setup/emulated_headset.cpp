#include "setup/emulated_headset.h"

#include <nlohmann/json.hpp>

#include "base/error.h"
#include "sim/scenario.h"
#include "sim/sim_source.h"

namespace hipnav::setup {

namespace hl2ss = devices::hl2ss;

EmulatedSensors emulatedSensors(const sim::Scenario& scenario, const std::string& file) {
  EmulatedSensors e{scenario.tof.enabled && scenario.tof.sensor == "hololens2", scenario.stereo.enabled && scenario.stereo.sensor == "hololens2"};
  if (!e.ahat && !e.vlc)
    throw InvalidInput(file + ": the emulator serves a HoloLens 2's AHAT (tof.sensor hololens2) or its front VLC pair (stereo.sensor "
                       "hololens2); the scenario's ToF is " + (scenario.tof.enabled ? "a " + scenario.tof.sensor : std::string("off")) +
                       ", its stereo pair " + (scenario.stereo.enabled ? "a " + scenario.stereo.sensor : std::string("off")));
  e.pv = scenario.pv_camera.enabled;
  return e;
}

void addEmulatedSensors(hl2ss::Emulator& emulator, const sim::SimSource& source, const sim::Scenario& scenario, const EmulatedSensors& sensors) {
  const auto& calibration = source.calibration();
  if (sensors.ahat) emulator.addAhat(hl2ss::ahatCalibrationOf(*source.tofUnprojection(), calibration.holo_from_tof.inverse()));
  if (sensors.vlc) {
    const geometry::Rigid3 left_from_holo = calibration.holo_from_stereo_left.inverse();
    // The simulator's right camera: the baseline along the left's +x.
    const geometry::Rigid3 right_from_holo = geometry::Rigid3::translation({-scenario.stereo.baseline_mm, 0, 0}) * left_from_holo;
    emulator.addVlc(hl2ss::Port::vlc_left_front, hl2ss::vlcCalibrationOf(source.stereoIntrinsics(), left_from_holo, hl2ss::Port::vlc_left_front));
    emulator.addVlc(hl2ss::Port::vlc_right_front, hl2ss::vlcCalibrationOf(source.stereoIntrinsics(), right_from_holo, hl2ss::Port::vlc_right_front));
  }
  if (sensors.pv) emulator.addPv(scenario.pv_camera.width, scenario.pv_camera.height, hl2ss::pvCalibrationOf(source.pvIntrinsics()));
  emulator.addVoice();
}

void sendEmulatedFrame(hl2ss::Emulator& emulator, const sim::SimSource& source, std::uint64_t utc_offset_ticks, const std::string& stream,
                       const sensors::Frame& frame, EmulatedCounts& counts) {
  auto ticksOf = [](const sensors::FrameHeader& h) { return static_cast<std::uint64_t>(h.device_time_ns / 100); };
  auto poseOf = [&](const sensors::FrameHeader& h) { return source.headsetPoseAt(static_cast<double>(h.device_time_ns) * 1e-9, h.sequence).dst_from_src; };
  if (const auto* tof = std::get_if<sensors::TofFrame>(&frame); tof && emulator.serves(hl2ss::Port::ahat)) {
    emulator.sendAhat(hl2ss::ahatFrameOf(*tof), ticksOf(tof->header), poseOf(tof->header));
    ++counts.ahat;
  } else if (const auto* stereo = std::get_if<sensors::StereoIrFrame>(&frame); stereo && emulator.serves(hl2ss::Port::vlc_left_front)) {
    const auto pose = poseOf(stereo->header);
    for (const auto& [port, image] : {std::pair{hl2ss::Port::vlc_left_front, &stereo->left}, {hl2ss::Port::vlc_right_front, &stereo->right}})
      emulator.sendVlc(port, {hl2ss::sidewaysImage(*image, port), ticksOf(stereo->header), 0, 0}, ticksOf(stereo->header), pose);
    ++counts.vlc;
  } else if (const auto* pv = std::get_if<sensors::ColorFrame>(&frame); pv && stream == "pv" && emulator.serves(hl2ss::Port::pv)) {
    // The PV's own pose, as the headset's tracker places it: the head's pose and the device's (factory) placement.
    emulator.sendPv(pv->rgb, hl2ss::pvMetadataOf(pv->intrinsics), ticksOf(pv->header), poseOf(pv->header) * source.calibration().holo_from_pv);
    ++counts.pv;
  } else if (const auto* event = std::get_if<sensors::EventRecord>(&frame); event && event->type == "command") {
    const nlohmann::json j = nlohmann::json::parse(event->json, nullptr, false);
    if (j.is_object() && j.contains("command") && j["command"].is_string()) {
      emulator.say(j["command"].get<std::string>(), utc_offset_ticks + ticksOf(event->header));
      ++counts.said;
    }
  }
}

}  // namespace hipnav::setup
