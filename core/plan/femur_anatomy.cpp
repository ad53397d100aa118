// Femoral anatomy: head sphere (RANSAC + least squares), shaft axis (section centroids), neck axis (the
// narrowest section), posterior condylar axis, anatomical frame.
#include "plan/femur_anatomy.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <random>

#include "base/error.h"
#include "model/mesh_slice.h"

namespace hipnav::plan {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180;

// The sphere through two surface points whose inward normals meet (nothing when the normal lines pass more than
// 2 mm apart or meet outside the surface).
std::optional<SphereFit> sphereFromNormals(const Eigen::Vector3d& p1, const Eigen::Vector3d& n1, const Eigen::Vector3d& p2,
                                           const Eigen::Vector3d& n2) {
  // Closest points of the lines p1 - t n1 and p2 - s n2.
  const Eigen::Vector3d w = p1 - p2;
  const double b = n1.dot(n2), d = n1.dot(w), e = n2.dot(w);
  const double denominator = 1 - b * b;
  if (denominator < 1e-3) return std::nullopt;  // parallel normals
  const double t = (d - b * e) / denominator, u = (b * d - e) / denominator;
  const Eigen::Vector3d c1 = p1 - t * n1, c2 = p2 - u * n2;
  if (t <= 0 || u <= 0 || (c1 - c2).norm() > 2.0) return std::nullopt;
  SphereFit s;
  s.centre_mm = 0.5 * (c1 + c2);
  s.radius_mm = 0.5 * ((p1 - s.centre_mm).norm() + (p2 - s.centre_mm).norm());
  return s;
}

// Gauss-Newton on sum (|p - c| - r)^2.
SphereFit refineSphere(const std::vector<Eigen::Vector3d>& points, SphereFit s) {
  for (int iteration = 0; iteration < 20; ++iteration) {
    Eigen::Matrix4d jtj = Eigen::Matrix4d::Zero();
    Eigen::Vector4d jtr = Eigen::Vector4d::Zero();
    for (const auto& p : points) {
      const Eigen::Vector3d d = p - s.centre_mm;
      const double len = d.norm();
      if (len < 1e-9) continue;
      Eigen::Vector4d j;
      j << -d / len, -1;
      const double r = len - s.radius_mm;
      jtj += j * j.transpose();
      jtr += j * r;
    }
    const Eigen::Vector4d step = jtj.ldlt().solve(-jtr);
    s.centre_mm += step.head<3>();
    s.radius_mm += step(3);
    if (step.norm() < 1e-9) break;
  }
  double ss = 0;
  for (const auto& p : points) ss += std::pow((p - s.centre_mm).norm() - s.radius_mm, 2);
  s.points = static_cast<int>(points.size());
  s.rms_mm = points.empty() ? 0 : std::sqrt(ss / static_cast<double>(points.size()));
  return s;
}

// Principal direction of points (unit) and their mean.
AxisLine fitLine(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points) cov += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(cov);
  return {mean, eigen.eigenvectors().col(2).normalized()};
}

Eigen::Vector3d perpendicularPart(const Eigen::Vector3d& v, const Eigen::Vector3d& axis) { return v - v.dot(axis) * axis; }

// The loop of the section through `point` with `normal` around that point, or null.
std::optional<model::SliceLoop> sectionAt(const model::TriangleMesh& mesh, const Eigen::Vector3d& point, const Eigen::Vector3d& normal) {
  const auto loops = model::sliceMesh(mesh, point, normal);
  const model::SliceLoop* loop = model::loopAround(loops, point, normal);
  if (!loop || !model::loopContains(*loop, point, normal)) return std::nullopt;
  return *loop;
}

// The centroids of sections perpendicular to `axis` between fractions [from, to] of the length from `start`.
std::vector<Eigen::Vector3d> shaftCentroids(const model::TriangleMesh& mesh, const AxisLine& axis, double start, double length,
                                            double from, double to) {
  std::vector<Eigen::Vector3d> centroids;
  for (int i = 0; i <= 10; ++i) {
    const double s = start - (from + (to - from) * i / 10.0) * length;  // from the proximal end down
    const Eigen::Vector3d at = axis.point_mm + (s - axis.point_mm.dot(axis.direction)) * axis.direction;
    const auto loops = model::sliceMesh(mesh, at, axis.direction);
    const model::SliceLoop* loop = model::loopAround(loops, at, axis.direction);
    if (loop) centroids.push_back(loop->centroid);
  }
  return centroids;
}

}  // namespace

void AnatomyOptions::validate() const {
  if (samples < 2000) throw InvalidInput("femur anatomy: at least 2000 surface samples are needed, not " + std::to_string(samples));
}

SphereFit fitSphere(const std::vector<Eigen::Vector3d>& points, const std::vector<Eigen::Vector3d>& normals,
                    double min_radius_mm, double max_radius_mm, double inlier_mm, std::uint64_t seed) {
  if (points.size() != normals.size()) throw InvalidInput("sphere fit: as many normals as points are needed");
  if (points.size() < 8) throw InvalidInput("sphere fit: " + std::to_string(points.size()) + " points, at least 8 needed");
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, points.size() - 1);
  auto inliersOf = [&](const SphereFit& s, double tolerance) {
    std::vector<Eigen::Vector3d> in;
    for (size_t i = 0; i < points.size(); ++i) {
      const Eigen::Vector3d d = points[i] - s.centre_mm;
      const double len = d.norm();
      // On the sphere, and facing away from its centre (the outside of a convex cap, not a concave patch).
      if (std::abs(len - s.radius_mm) < tolerance && normals[i].dot(d) > 0.8 * len) in.push_back(points[i]);
    }
    return in;
  };
  std::optional<SphereFit> best;
  size_t best_count = 0;
  for (int trial = 0; trial < 1500; ++trial) {
    const size_t i = pick(rng), j = pick(rng);
    const auto s = sphereFromNormals(points[i], normals[i], points[j], normals[j]);
    if (!s || s->radius_mm < min_radius_mm || s->radius_mm > max_radius_mm) continue;
    const size_t count = inliersOf(*s, inlier_mm).size();
    if (count > best_count) {
      best_count = count;
      best = s;
    }
  }
  if (!best || best_count < 20) throw InvalidInput("sphere fit: no sphere of radius " + std::to_string(min_radius_mm) + "-" +
                                                   std::to_string(max_radius_mm) + " mm fits the points");
  // Grow the consensus to the whole spherical surface: a real head is not a perfect sphere, and a tight band
  // would settle on whichever part of it the random start found.
  SphereFit s = *best;
  size_t previous = 0;
  for (int round = 0; round < 20; ++round) {
    const auto in = inliersOf(s, 2 * inlier_mm);
    if (in.size() < 20) break;
    s = refineSphere(in, s);
    if (in.size() == previous) break;
    previous = in.size();
  }
  // A sphere, not a ring on a flat face: its points must face many ways (the mean of their normals is short).
  Eigen::Vector3d mean_normal = Eigen::Vector3d::Zero();
  int count = 0;
  for (size_t i = 0; i < points.size(); ++i)
    if (std::abs((points[i] - s.centre_mm).norm() - s.radius_mm) < 2 * inlier_mm) {
      mean_normal += normals[i];
      ++count;
    }
  if (count == 0 || (mean_normal / count).norm() > 0.75)
    throw InvalidInput("sphere fit: the best sphere's points are a narrow patch, not a spherical cap");
  if (s.radius_mm < min_radius_mm || s.radius_mm > max_radius_mm)
    throw InvalidInput("sphere fit: the sphere grew to a radius of " + std::to_string(s.radius_mm) + " mm, outside " +
                       std::to_string(min_radius_mm) + "-" + std::to_string(max_radius_mm) + " mm");
  return s;
}

Eigen::Vector3d FemurAnatomy::medial() const {
  const Eigen::Vector3d z = femur_from_anatomical.rotate(Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d m = perpendicularPart(head.centre_mm - shaft.point_mm, z);
  return m.normalized();
}

Eigen::Vector3d FemurAnatomy::towardsHead(const Eigen::Vector3d& direction) const {
  const Eigen::Vector3d d = direction.normalized();
  return d.dot(neck.direction) >= 0 ? d : -d;
}

double FemurAnatomy::stemShaftAngleDeg(const Eigen::Vector3d& direction) const {
  const Eigen::Vector3d h = femur_from_anatomical.inverse().rotate(towardsHead(direction));  // anatomical frame
  // The coronal projection (x, z) against -z.
  return std::atan2(std::abs(h.x()), -h.z()) / kDeg;
}

double FemurAnatomy::versionDeg(const Eigen::Vector3d& direction) const {
  if (!has_condyles) return 0;
  const Eigen::Vector3d h = femur_from_anatomical.inverse().rotate(towardsHead(direction));
  const double medial_x = side == Side::left ? 1.0 : -1.0;  // medial is -x for a right femur
  return std::atan2(h.y(), medial_x * h.x()) / kDeg;
}

FemurAnatomy analyzeFemur(const model::TriangleMesh& mesh, const AnatomyOptions& options) {
  options.validate();
  model::SurfaceSamples samples = model::sampleSurface(mesh, static_cast<size_t>(options.samples), options.seed);
  const model::MeshInfo info = model::analyzeMesh(mesh);
  if (info.volume_mm3 < 0)  // wound inwards: the normals the head's fit relies on point in
    for (auto& n : samples.normals) n = -n;
  FemurAnatomy a;
  // 1. The long axis, and the end that carries a spherical head.
  const AxisLine long_axis = fitLine(samples.points);
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& p : samples.points) {
    lo = std::min(lo, p.dot(long_axis.direction));
    hi = std::max(hi, p.dot(long_axis.direction));
  }
  const double length = hi - lo;
  if (length < 60) throw InvalidInput("femur anatomy: the model is only " + std::to_string(length) + " mm long");
  // The head is the end whose sphere covers the largest share of a whole sphere (a condyle is a partial cylinder).
  const double samples_per_mm2 = static_cast<double>(samples.points.size()) / info.area_mm2;
  auto coverage = [&](const SphereFit& s) { return s.points / (samples_per_mm2 * 4 * kPi * s.radius_mm * s.radius_mm); };
  std::optional<SphereFit> head;
  double head_end = 0;
  int head_sign = 0;
  for (int sign : {+1, -1}) {
    std::vector<Eigen::Vector3d> pts, nrm;
    const double end = sign > 0 ? hi : lo;
    for (size_t i = 0; i < samples.points.size(); ++i)
      if (std::abs(samples.points[i].dot(long_axis.direction) - end) < std::min(0.3 * length, 120.0)) {
        pts.push_back(samples.points[i]);
        nrm.push_back(samples.normals[i]);
      }
    try {
      const SphereFit s = fitSphere(pts, nrm, 15, 35, 0.5, options.seed + static_cast<std::uint64_t>(sign + 1));
      if (!head || coverage(s) > coverage(*head)) {
        head = s;
        head_end = end;
        head_sign = sign;
      }
    } catch (const InvalidInput&) {
      // no head at this end
    }
  }
  if (!head || coverage(*head) < 0.3)
    throw InvalidInput("femur anatomy: no spherical femoral head (radius 15-35 mm, 30 % of a sphere or more) at either end of the model");
  a.head = *head;
  a.length_mm = length;

  // 2. The shaft axis: a line through the centroids of sections between 35 % and 75 % of the length from the
  //    head's end, fitted, then refitted on sections perpendicular to it.
  AxisLine shaft{long_axis.point_mm, head_sign * long_axis.direction};
  const double start = head_sign * head_end;
  for (int round = 0; round < 2; ++round) {
    const double s0 = a.head.centre_mm.dot(shaft.direction);
    const auto centroids = shaftCentroids(mesh, shaft, round == 0 ? start : s0 + a.head.radius_mm, length, 0.35, 0.75);
    if (centroids.size() < 5) throw InvalidInput("femur anatomy: no shaft sections found");
    AxisLine fitted = fitLine(centroids);
    if (fitted.direction.dot(shaft.direction) < 0) fitted.direction = -fitted.direction;
    shaft = fitted;
  }
  a.shaft = shaft;
  const Eigen::Vector3d z = shaft.direction;

  // 3. The neck: from the head centre towards the shaft, the narrowest section, its plane turned to the smallest
  //    area; the axis through the head centre and that section's centroid; repeated until it settles.
  const Eigen::Vector3d c = a.head.centre_mm;
  // First guess: towards the centroid of the surface just beyond the head (the neck's surface surrounds its axis).
  Eigen::Vector3d shell = Eigen::Vector3d::Zero();
  int shell_points = 0;
  for (const auto& p : samples.points) {
    const double r = (p - c).norm();
    if (r > a.head.radius_mm + 2 && r < a.head.radius_mm + 20) {
      shell += p;
      ++shell_points;
    }
  }
  if (shell_points < 50) throw InvalidInput("femur anatomy: no neck below the femoral head");
  Eigen::Vector3d lateral = (shell / shell_points - c).normalized();
  model::SliceLoop narrowest;
  for (int iteration = 0; iteration < 12; ++iteration) {
    // The waist: the first minimum of the section area going out from the head (past it the sections widen
    // into the trochanters, and at the far cortex they shrink to nothing, which is not the neck).
    double best_area = INFINITY, best_s = 0;
    for (double s = 0.5 * a.head.radius_mm; s <= a.head.radius_mm + 40; s += 1.0) {
      const auto loop = sectionAt(mesh, c + s * lateral, lateral);
      if (!loop) break;
      if (loop->area_mm2 < best_area) {
        best_area = loop->area_mm2;
        best_s = s;
      } else if (loop->area_mm2 > 1.25 * best_area) {
        break;
      }
    }
    if (!std::isfinite(best_area)) throw InvalidInput("femur anatomy: no neck sections found below the head");
    // Turn the plane about the section point to the smallest area (a tube's smallest section is square to it).
    const Eigen::Vector3d at = c + best_s * lateral;
    Eigen::Vector3d normal = lateral;
    double step = 4 * kDeg;
    auto area = [&](const Eigen::Vector3d& n) {
      const auto loop = sectionAt(mesh, at, n);
      return loop ? loop->area_mm2 : INFINITY;
    };
    double current = area(normal);
    for (int evaluations = 0; step > 0.01 * kDeg && evaluations < 200; evaluations += 4) {
      bool improved = false;
      const Eigen::Vector3d e1 = normal.unitOrthogonal(), e2 = normal.cross(e1);
      const Eigen::Vector3d axes[4] = {e1, -e1, e2, -e2};
      for (const Eigen::Vector3d& axis : axes) {
        const Eigen::Vector3d candidate = Eigen::AngleAxisd(step, axis) * normal;
        const double value = area(candidate);
        if (value < current) {
          current = value;
          normal = candidate;
          improved = true;
        }
      }
      if (!improved) step /= 2;
    }
    const auto loop = sectionAt(mesh, at, normal);
    if (!loop) throw InvalidInput("femur anatomy: the neck section was lost");
    narrowest = *loop;
    const Eigen::Vector3d next = (narrowest.centroid - c).normalized();
    const double change = std::acos(std::clamp(next.dot(lateral), -1.0, 1.0));
    lateral = next;
    if (change < 0.001 * kDeg) break;
  }
  a.neck = {c, -lateral};
  a.neck_centre_mm = narrowest.centroid;
  a.neck_area_mm2 = narrowest.area_mm2;
  a.neck_diameter_mm = 2 * std::sqrt(narrowest.area_mm2 / kPi);

  // 4. The posterior condylar axis, when the far end is a knee (the model is longer than a proximal femur).
  const Eigen::Vector3d medial0 = perpendicularPart(c - shaft.point_mm, z).normalized();
  Eigen::Vector3d posterior = z.cross(medial0).normalized();  // a guess; its sign is settled below
  double distal_end = INFINITY;  // along the shaft axis
  for (const auto& p : samples.points) distal_end = std::min(distal_end, p.dot(z));
  std::vector<Eigen::Vector3d> distal;
  for (const auto& p : samples.points)
    if (p.dot(z) < distal_end + 0.12 * length) distal.push_back(p);
  a.has_condyles = length > 300 && distal.size() > 200;
  if (a.has_condyles) {
    // The condyles reach further behind the shaft than the trochlea does in front of it.
    const Eigen::Vector3d distal_centre = shaft.point_mm + (distal_end + 0.06 * length - shaft.point_mm.dot(z)) * z;
    double ahead = 0, behind = 0;
    for (const auto& p : distal) {
      ahead = std::max(ahead, (p - distal_centre).dot(-posterior));
      behind = std::max(behind, (p - distal_centre).dot(posterior));
    }
    if (ahead > behind) posterior = -posterior;
    Eigen::Vector3d medial_point = Eigen::Vector3d::Zero(), lateral_point = Eigen::Vector3d::Zero();
    for (int iteration = 0; iteration < 10; ++iteration) {
      const Eigen::Vector3d ml = z.cross(posterior).normalized() * (z.cross(posterior).dot(medial0) >= 0 ? 1.0 : -1.0);
      double best_m = -INFINITY, best_l = -INFINITY;
      for (const auto& p : distal) {
        const Eigen::Vector3d q = p - distal_centre;
        const double back = q.dot(posterior);
        if (q.dot(ml) >= 0 && back > best_m) {
          best_m = back;
          medial_point = p;
        } else if (q.dot(ml) < 0 && back > best_l) {
          best_l = back;
          lateral_point = p;
        }
      }
      if (!std::isfinite(best_m) || !std::isfinite(best_l)) break;  // one side empty: no condyles to speak of
      // The line touching both condyles behind; the posterior direction square to it.
      const Eigen::Vector3d axis = perpendicularPart(medial_point - lateral_point, z).normalized();
      Eigen::Vector3d next = z.cross(axis).normalized();
      if (next.dot(posterior) < 0) next = -next;
      const bool settled = next.dot(posterior) > std::cos(0.001 * kDeg);
      posterior = next;
      if (settled) break;
    }
    a.medial_condyle_mm = medial_point;
    a.lateral_condyle_mm = lateral_point;
    if (medial_point.isZero() || lateral_point.isZero()) a.has_condyles = false;
  }
  if (!a.has_condyles) {
    // A proximal femur: the coronal plane holds the shaft and neck axes.
    posterior = z.cross(perpendicularPart(a.neck.direction, z)).normalized();
  }
  Eigen::Vector3d anterior = -posterior;
  // The side: medial (towards the head) is the patient's left (-x) for a right femur.
  auto sideOf = [&](const Eigen::Vector3d& y) {
    const Eigen::Vector3d x = y.cross(z);
    return medial0.dot(x) < 0 ? Side::right : Side::left;
  };
  if (a.has_condyles) {
    a.side = sideOf(anterior);
    if (options.side != Side::unknown && options.side != a.side)
      throw InvalidInput(std::string("femur anatomy: the model's condyles make it a ") + sideName(a.side) +
                         " femur, not the " + sideName(options.side) + " one given");
  } else {
    // A proximal femur has no anterior-posterior reference of its own: the side must be given; the frame's y
    // then points anteriorly for that side (its sign is a convention otherwise).
    a.side = options.side;
    if (a.side != Side::unknown && sideOf(anterior) != a.side) anterior = -anterior;
  }
  Eigen::Matrix3d r;
  r.col(0) = anterior.cross(z);
  r.col(1) = anterior;
  r.col(2) = z;
  a.femur_from_anatomical = geometry::Rigid3(r, c);
  a.ccd_deg = a.stemShaftAngleDeg(a.neck.direction);
  a.neck_version_deg = a.versionDeg(a.neck.direction);
  return a;
}

}  // namespace hipnav::plan
