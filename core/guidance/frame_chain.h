// The seed's frame equations (Liu et al.), written out once so that each is tested against the simulator's truth.
// Names follow dst_from_src: a_from_c = a_from_b * b_from_c. "target" is whatever the depth camera tracks (the
// femur); "anchor" is the headset's spatial anchor, fixed in the room.
#pragma once

#include "geometry/rigid3.h"

namespace hipnav::guidance {

using geometry::Rigid3;

// (1) The target in the headset frame through marker1, seen at once by the headset and the depth camera:
//     holo_from_target = holo_from_marker1 * inv(cam_from_marker1) * cam_from_target.
inline Rigid3 holoFromTargetViaMarker1(const Rigid3& holo_from_marker1, const Rigid3& cam_from_marker1,
                                       const Rigid3& cam_from_target) {
  return holo_from_marker1 * cam_from_marker1.inverse() * cam_from_target;
}

// (3) The spatial anchor: recorded once (t = 0) as the anchor in the camera frame and the camera in the robot base
// frame; afterwards the robot's kinematics carry the camera's motion, so the target stays in place when marker1
// leaves the view or the camera moves:
//     anchor_from_target(t) = inv(cam_from_anchor(0)) * inv(base_from_cam(0)) * base_from_cam(t) * cam_from_target(t).
struct SpatialAnchor {
  Rigid3 cam_from_anchor0;
  Rigid3 base_from_cam0;
};
inline Rigid3 anchorFromTarget(const SpatialAnchor& anchor, const Rigid3& base_from_cam, const Rigid3& cam_from_target) {
  return anchor.cam_from_anchor0.inverse() * anchor.base_from_cam0.inverse() * base_from_cam * cam_from_target;
}

// (4) The depth camera in the headset frame through marker2 on the robot base, seen by the headset:
//     cam_from_holo = cam_from_base * base_from_marker2 * inv(holo_from_marker2).
inline Rigid3 camFromHoloViaMarker2(const Rigid3& cam_from_base, const Rigid3& base_from_marker2,
                                    const Rigid3& holo_from_marker2) {
  return cam_from_base * base_from_marker2 * holo_from_marker2.inverse();
}

// (5) The drill (tip at the origin, +z its axis) from its marker cube: holo_from_drill = holo_from_cube * cube_from_drill.
inline Rigid3 holoFromDrill(const Rigid3& holo_from_cube, const Rigid3& cube_from_drill) {
  return holo_from_cube * cube_from_drill;
}

// The IR target path, an alternative source of the femur pose:
//     holo_from_femur = holo_from_tof * tof_from_ir_target * ir_target_from_femur.
inline Rigid3 holoFromFemurViaIrTarget(const Rigid3& holo_from_tof, const Rigid3& tof_from_ir_target,
                                       const Rigid3& ir_target_from_femur) {
  return holo_from_tof * tof_from_ir_target * ir_target_from_femur;
}

}  // namespace hipnav::guidance
