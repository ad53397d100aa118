// The headset's IR sensors: the ToF camera (Embree ray casting through its per-pixel unprojection map, which need
// not be a pinhole) and the stereo IR pair (analytic spheres on a dark background).
#include <algorithm>
#include <cmath>

#include "sim/operating_room.h"
#include "sim/room_math.h"

namespace hipnav::sim {
namespace {

using geometry::Rigid3;
using sensors::ImageU16;

// Nearest intersection of a ray with a sphere; <0 when it misses.
double raySphere(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, const Eigen::Vector3d& centre, double radius) {
  const Eigen::Vector3d oc = origin - centre;
  const double b = oc.dot(dir);
  const double c = oc.squaredNorm() - radius * radius;
  const double disc = b * b - c;
  if (disc < 0) return -1;
  const double t = -b - std::sqrt(disc);
  return t > 0 ? t : -1;
}

// The scenario's sphere occluder in a sensor's frame: a disc facing the headset, in front of its sphere.
struct Disc {
  bool active = false;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::UnitZ();
  double radius = 0;
  // Distance along the unit ray `dir` from the sensor's origin to the disc, or < 0 when it misses.
  double hit(const Eigen::Vector3d& dir) const {
    const double dn = dir.dot(normal);
    if (!active || std::abs(dn) < 1e-9) return -1;
    const double t = centre.dot(normal) / dn;
    return t > 0 && (t * dir - centre).norm() <= radius ? t : -1;
  }
};

Disc sphereOccluder(const Scenario& scenario, const Truth& state, const Rigid3& sensor_from_world) {
  const SphereOccluderSpec& spec = scenario.sphere_occluder;
  Disc disc;
  if (!spec.enabled || state.t_s < spec.start_s || state.t_s > spec.end_s) return disc;
  for (const auto& placement : scenario.ir_targets) {
    const auto& def = placement.definition;
    if ((!spec.target.empty() && def.name != spec.target) || spec.sphere < 0 || spec.sphere >= static_cast<int>(def.spheres_mm.size()))
      continue;
    const Eigen::Vector3d sphere = state.world_from_ir_target.at(def.name) * def.spheres_mm[static_cast<size_t>(spec.sphere)];
    const Eigen::Vector3d to_headset = (state.world_from_holo.translation() - sphere).normalized();
    disc.active = true;
    disc.centre = sensor_from_world * (sphere + spec.gap_mm * to_headset);
    disc.normal = sensor_from_world.rotate(to_headset);
    disc.radius = spec.radius_mm;
    return disc;
  }
  return disc;
}

}  // namespace

sensors::TofFrame OperatingRoom::renderTof(std::uint64_t sequence) {
  const double t = static_cast<double>(sequence) / tofRateHz();
  const Truth state = truth(t);
  updateRaycaster(state);
  const Rigid3& world_from_tof = state.world_from_tof;
  detail::SimRandom rng = detail::frameRng(scenario_.seed, detail::kTofRandom, sequence);
  const TofSpec& spec = scenario_.tof;
  const double max_value = tof_sensor_.reflectivity_bits == 8 ? 255 : 65535;
  const double saturation = tof_sensor_.reflectivity_bits == 8 ? 250 : 250 * 257;  // the same fraction of full scale
  const double scale = max_value / 255.0;

  // Spheres in the sensor frame, and where they project (the map is a pinhole, see the constructor).
  struct Sphere {
    Eigen::Vector3d centre;
    double radius;
    double col, row, radius_px;
  };
  std::vector<Sphere> spheres;
  const Rigid3 tof_from_world = world_from_tof.inverse();
  const auto& map = *tof_map_;
  const double f = 1.0 / (map.u.at(0, 1) - map.u.at(0, 0));
  for (size_t i = 0; i < scenario_.ir_targets.size(); ++i) {
    const auto& def = scenario_.ir_targets[i].definition;
    const Rigid3 tof_from_target = tof_from_world * state.world_from_ir_target.at(def.name);
    for (const auto& s : def.spheres_mm) {
      Sphere sphere;
      sphere.centre = tof_from_target * s;
      sphere.radius = def.sphere_diameter_mm / 2;
      sphere.col = map.valid_centre_col + f * sphere.centre.x() / sphere.centre.z();
      sphere.row = map.valid_centre_row + f * sphere.centre.y() / sphere.centre.z();
      if (sphere.centre.z() <= sphere.radius + 1.0) continue;  // at or behind the sensor: never seen
      // Off axis a sphere projects to an ellipse stretched by up to (1 + rho^2): bound it generously.
      const double rho2 = (sphere.centre.x() * sphere.centre.x() + sphere.centre.y() * sphere.centre.y()) /
                          (sphere.centre.z() * sphere.centre.z());
      sphere.radius_px = (1 + rho2) * f * sphere.radius /
                         std::sqrt(std::max(1.0, sphere.centre.squaredNorm() - sphere.radius * sphere.radius));
      spheres.push_back(sphere);
    }
  }
  const Eigen::Vector3d origin = world_from_tof.translation();
  const Disc occluder = sphereOccluder(scenario_, state, tof_from_world);
  // Background (bone, table) along one ray: depth along the optical axis and reflectivity; depth 0 = no return.
  auto background = [&](const Eigen::Vector3d& dir_tof, double& z, double& reflectivity) {
    const Eigen::Vector3d dir_world = world_from_tof.rotate(dir_tof.normalized());
    const RayHit hit = raycaster_.cast(origin, dir_world, 3000);
    double distance = hit.hit ? hit.distance_mm : INFINITY;
    Eigen::Vector3d normal = hit.normal_world;
    double albedo = 0.6;  // bone
    if (dir_world.z() < 0) {  // the table top
      const double d_table = (table_height_mm_ - origin.z()) / dir_world.z();
      if (d_table < distance) {
        distance = d_table;
        normal = Eigen::Vector3d::UnitZ();
        albedo = 0.3;
      }
    }
    if (!std::isfinite(distance) || distance > 3000) {
      z = 0;
      reflectivity = 0;
      return;
    }
    z = distance * dir_tof.normalized().z();
    const double cosine = std::abs(normal.dot(dir_world));
    reflectivity = std::min(200.0, albedo * 220.0 * cosine * std::pow(600.0 / distance, 2));  // by range
  };

  sensors::TofFrame frame;
  frame.header = {sequence, static_cast<std::int64_t>(t * 1e9), static_cast<std::int64_t>(t * 1e9)};
  frame.sensor = tof_sensor_;
  frame.unprojection = tof_map_;
  frame.reflectivity = ImageU16(tof_sensor_.width, tof_sensor_.height);
  frame.depth_mm = ImageU16(tof_sensor_.width, tof_sensor_.height);
  constexpr int kSub = 4;  // 4x4 sub-rays on sphere silhouettes
  for (int row = 0; row < tof_sensor_.height; ++row)
    for (int col = 0; col < tof_sensor_.width; ++col) {
      if (!map.isValidPixel(row, col)) continue;
      const Eigen::Vector3d dir(map.u.at(row, col), map.v.at(row, col), 1.0);
      const Sphere* near = nullptr;  // the nearest sphere whose silhouette may touch this pixel
      for (const auto& s : spheres) {
        const double dc = col - s.col, dr = row - s.row;
        if (dc * dc + dr * dr <= (s.radius_px + 1.5) * (s.radius_px + 1.5) && (!near || s.centre.z() < near->centre.z()))
          near = &s;
      }
      double z = 0, reflectivity = 0;
      bool sphere_depth_invalid = false;
      if (const double t_disc = occluder.hit(dir.normalized()); t_disc > 0) {
        z = t_disc * dir.normalized().z();  // a dark glove in front of everything behind it
        reflectivity = std::min(200.0, 0.15 * 220.0 * std::pow(600.0 / t_disc, 2));
      } else if (!near) {
        background(dir, z, reflectivity);
      } else {
        // Coverage of the pixel by the sphere, and the depths seen by the covered and uncovered parts.
        int covered = 0;
        double z_sphere = 0;
        for (int a = 0; a < kSub; ++a)
          for (int b = 0; b < kSub; ++b) {
            const double dcol = (b + 0.5) / kSub - 0.5, drow = (a + 0.5) / kSub - 0.5;
            const Eigen::Vector3d sub(dir.x() + dcol / f, dir.y() + drow / f, 1.0);
            const double hit = raySphere(Eigen::Vector3d::Zero(), sub.normalized(), near->centre, near->radius);
            if (hit > 0) {
              ++covered;
              z_sphere += hit * sub.normalized().z();
            }
          }
        double z_back = 0, r_back = 0;
        background(dir, z_back, r_back);
        if (covered > 0 && z_back > 0 && z_back < z_sphere / covered) covered = 0;  // bone or table in front
        const double coverage = covered / double(kSub * kSub);
        if (covered == 0) {
          z = z_back;
          reflectivity = r_back;
        } else {
          z_sphere /= covered;
          reflectivity = coverage * (saturation / scale + 5 * rng.uniform()) + (1 - coverage) * r_back;
          if (coverage < 1 && z_back > 0 && rng.uniform() < spec.flying_pixel_fraction)
            z = coverage * z_sphere + (1 - coverage) * z_back;  // a flying pixel between sphere and background
          else
            z = coverage >= 0.5 || z_back == 0 ? z_sphere : z_back;
          sphere_depth_invalid = reflectivity * scale >= saturation && rng.uniform() < spec.saturated_invalid_fraction;
        }
      }
      if (z > 0 && !sphere_depth_invalid) {
        const double measured = map.depth_along_ray ? z * dir.norm() : z;  // the AHAT measures the range along the ray
        const double noisy = measured + spec.depth_noise_mm * (measured / 600.0) * rng.gauss();
        frame.depth_mm.at(row, col) = static_cast<std::uint16_t>(std::clamp(std::lround(noisy), 0L, 65535L));
      }
      const double noisy_r = reflectivity + (reflectivity > 0 && reflectivity < 240 ? 3.0 * rng.gauss() : 0.0);
      frame.reflectivity.at(row, col) =
          static_cast<std::uint16_t>(std::clamp(std::lround(noisy_r * scale), 0L, static_cast<long>(max_value)));
    }

  // Spurious specular spots: small, bright, anywhere in the valid circle; depth stays that of the surface.
  for (int k = 0; k < spec.spurious_reflections; ++k) {
    const double angle = 2 * detail::kPi * rng.uniform(), radius = map.valid_radius_px * std::sqrt(rng.uniform());
    const double cc = map.valid_centre_col + radius * std::cos(angle), cr = map.valid_centre_row + radius * std::sin(angle);
    const double spot = 0.6 + 0.9 * rng.uniform();
    for (int row = static_cast<int>(cr - 2); row <= static_cast<int>(cr + 2); ++row)
      for (int col = static_cast<int>(cc - 2); col <= static_cast<int>(cc + 2); ++col) {
        if (row < 0 || col < 0 || row >= tof_sensor_.height || col >= tof_sensor_.width) continue;
        if (!map.isValidPixel(row, col) || std::hypot(row - cr, col - cc) > spot) continue;
        frame.reflectivity.at(row, col) = static_cast<std::uint16_t>(std::min(max_value, saturation + 5 * rng.uniform() * scale));
      }
  }
  return frame;
}

sensors::StereoIrFrame OperatingRoom::renderStereo(std::uint64_t sequence) {
  const double t = static_cast<double>(sequence) / scenario_.stereo.rate_hz;
  const Truth state = truth(t);
  detail::SimRandom rng = detail::frameRng(scenario_.seed, detail::kStereoRandom, sequence);
  const StereoSpec& spec = scenario_.stereo;
  const sensors::PinholeIntrinsics& k = stereo_intrinsics_;

  sensors::StereoIrFrame frame;
  frame.header = {sequence, static_cast<std::int64_t>(t * 1e9), static_cast<std::int64_t>(t * 1e9)};
  frame.left_intrinsics = frame.right_intrinsics = k;
  frame.right_from_left = Rigid3::translation({-spec.baseline_mm, 0, 0});
  // Only the emitter-lit spheres are bright: bone and table return little IR at an exposure set for the spheres.
  auto render = [&](const Rigid3& cam_from_world) {
    sensors::ImageU8 image(k.width, k.height);
    for (auto& v : image.data) v = static_cast<std::uint8_t>(std::clamp(12 + spec.noise * rng.gauss(), 0.0, 255.0));
    const Disc occluder = sphereOccluder(scenario_, state, cam_from_world);
    for (size_t i = 0; i < scenario_.ir_targets.size(); ++i) {
      const auto& def = scenario_.ir_targets[i].definition;
      const Rigid3 cam_from_target = cam_from_world * state.world_from_ir_target.at(def.name);
      for (const auto& s : def.spheres_mm) {
        const Eigen::Vector3d c = cam_from_target * s;
        const double radius = def.sphere_diameter_mm / 2;
        if (c.z() <= radius + 1.0) continue;  // at or behind the camera
        const double col0 = k.cx + k.fx * c.x() / c.z(), row0 = k.cy + k.fy * c.y() / c.z();
        const double rho2 = (c.x() * c.x() + c.y() * c.y()) / (c.z() * c.z());
        const double r_px = (1 + rho2) * k.fx * radius / std::sqrt(std::max(1.0, c.squaredNorm() - radius * radius));
        // Bounds clamped as doubles before any cast: a sphere far outside the view costs nothing.
        const int row_lo = static_cast<int>(std::clamp(row0 - r_px - 2, 0.0, double(k.height)));
        const int row_hi = static_cast<int>(std::clamp(row0 + r_px + 2, -1.0, double(k.height - 1)));
        const int col_lo = static_cast<int>(std::clamp(col0 - r_px - 2, 0.0, double(k.width)));
        const int col_hi = static_cast<int>(std::clamp(col0 + r_px + 2, -1.0, double(k.width - 1)));
        constexpr int kSub = 4;
        for (int row = row_lo; row <= row_hi; ++row)
          for (int col = col_lo; col <= col_hi; ++col) {
            int covered = 0;
            for (int a = 0; a < kSub; ++a)
              for (int b = 0; b < kSub; ++b) {
                const Eigen::Vector3d dir = Eigen::Vector3d((col + (b + 0.5) / kSub - 0.5 - k.cx) / k.fx,
                                                            (row + (a + 0.5) / kSub - 0.5 - k.cy) / k.fy, 1.0)
                                                .normalized();
                const double hit = raySphere(Eigen::Vector3d::Zero(), dir, c, radius);
                const double hidden = occluder.hit(dir);
                if (hit > 0 && !(hidden > 0 && hidden < hit)) ++covered;
              }
            if (covered == 0) continue;
            const double coverage = covered / double(kSub * kSub);
            auto& v = image.at(row, col);
            v = static_cast<std::uint8_t>(std::clamp(coverage * 255.0 + (1 - coverage) * v, 0.0, 255.0));
          }
      }
    }
    for (int n = 0; n < spec.spurious_reflections; ++n) {
      const int row = static_cast<int>(rng.below(k.height)), col = static_cast<int>(rng.below(k.width));
      image.at(row, col) = 255;
      if (col + 1 < k.width) image.at(row, col + 1) = 240;
    }
    return image;
  };
  const Rigid3 left_from_world = state.world_from_stereo_left.inverse();
  frame.left = render(left_from_world);
  frame.right = render(frame.right_from_left * left_from_world);
  return frame;
}

}  // namespace hipnav::sim
