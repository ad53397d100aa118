// Everything of the registration that uses PCL: the model's descriptors and their cache, and the global
// registration. PCL's headers stay in this file.
#include <pcl/features/fpfh_omp.h>
#include <pcl/features/normal_3d_omp.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_types.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/sample_consensus/method_types.h>
#include <pcl/sample_consensus/model_types.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <Eigen/Geometry>
#include <array>
#include <ctime>
#include <chrono>
#include <random>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <optional>
#include <sstream>

#include "base/error.h"
#include "base/file_io.h"
#include "base/log.h"
#include "base/user_dirs.h"
#include "registration/femur_model.h"
#include "registration/global_registration.h"

namespace hipnav::registration {

using Cloud = pcl::PointCloud<pcl::PointNormal>;
using Descriptors = pcl::PointCloud<pcl::FPFHSignature33>;

struct FemurModel::Features {
  Cloud::Ptr cloud{new Cloud};
  Descriptors::Ptr descriptors{new Descriptors};
  pcl::KdTreeFLANN<pcl::FPFHSignature33> descriptor_tree;  // over `descriptors`, built once by prepare()
};

namespace {

// The clock the time budget runs on: the wall clock (a live session needs the answer in time), or this thread's
// CPU time (a result that does not depend on how loaded the machine is: lockstep sessions, offline tools, tests).
class BudgetClock {
 public:
  explicit BudgetClock(bool thread_cpu) : thread_cpu_(thread_cpu), start_ms_(nowMs()) {}
  double elapsedMs() const { return nowMs() - start_ms_; }

 private:
  double nowMs() const {
    if (thread_cpu_) {
      timespec t{};
      clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
      return static_cast<double>(t.tv_sec) * 1e3 + static_cast<double>(t.tv_nsec) * 1e-6;
    }
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
  }
  bool thread_cpu_;
  double start_ms_;
};

constexpr int kCacheFormat = 1;  // bump when what is cached changes

class Fnv1a {
 public:
  void add(const void* data, std::size_t size) {
    const auto* bytes = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < size; ++i) hash_ = (hash_ ^ bytes[i]) * 1099511628211ull;
  }
  void add(double v) { add(&v, sizeof v); }
  std::uint64_t value() const { return hash_; }

 private:
  std::uint64_t hash_ = 14695981039346656037ull;
};

std::string cacheKey(const model::TriangleMesh& mesh, const FemurModelOptions& o) {
  Fnv1a h;
  const int format = kCacheFormat;
  h.add(&format, sizeof format);
  for (const auto& v : mesh.vertices) h.add(v.data(), sizeof(double) * 3);
  for (const auto& t : mesh.triangles) h.add(t.data(), sizeof(int) * 3);
  for (double v : {o.region.centre_mm.x(), o.region.centre_mm.y(), o.region.centre_mm.z(), o.region.radius_mm, o.icp_spacing_mm,
                   o.feature_voxel_mm, o.feature_radius_mm})
    h.add(v);
  std::ostringstream s;
  s << "femur-" << std::hex << std::setw(16) << std::setfill('0') << h.value();
  return s.str();
}

Cloud::Ptr toCloud(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>* normals) {
  Cloud::Ptr cloud(new Cloud);
  cloud->resize(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    auto& p = (*cloud)[i];
    p.getVector3fMap() = points[i];
    p.getNormalVector3fMap() = normals ? (*normals)[i] : Eigen::Vector3f::Zero();
  }
  return cloud;
}

Cloud::Ptr voxelDownsample(const Cloud::Ptr& in, double voxel_mm) {
  pcl::VoxelGrid<pcl::PointNormal> grid;
  grid.setInputCloud(in);
  const auto v = static_cast<float>(voxel_mm);
  grid.setLeafSize(v, v, v);
  Cloud::Ptr out(new Cloud);
  grid.filter(*out);
  for (auto& p : *out) {  // averaged normals: unit again
    const float n = p.getNormalVector3fMap().norm();
    if (n > 0) p.getNormalVector3fMap() /= n;
  }
  return out;
}

Descriptors::Ptr fpfh(const Cloud::Ptr& cloud, double radius_mm) {
  pcl::FPFHEstimationOMP<pcl::PointNormal, pcl::PointNormal, pcl::FPFHSignature33> estimation(2);
  estimation.setInputCloud(cloud);
  estimation.setInputNormals(cloud);
  estimation.setRadiusSearch(radius_mm);
  Descriptors::Ptr out(new Descriptors);
  estimation.compute(*out);
  return out;
}

// The cache: one binary PCD v0.7 file per model and options, FIELDS x y z normal_x normal_y normal_z fpfh (33
// floats), readable by PCL's tools. Written and read here: PCL's io library links VTK's rendering, which core
// must not (DESIGN.md).
constexpr int kFpfhBins = 33;
constexpr std::size_t kFloatsPerPoint = 6 + kFpfhBins;
const char* const kCacheHeaderFields =
    "FIELDS x y z normal_x normal_y normal_z fpfh\nSIZE 4 4 4 4 4 4 4\nTYPE F F F F F F F\nCOUNT 1 1 1 1 1 1 33\n";

bool readCache(const std::filesystem::path& file, FemurModel::Features& f) {
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) return false;
  auto reject = [&](const std::string& why) {
    log::warning("registration cache " + file.string() + ": " + why + "; computing the descriptors again");
    return false;
  };
  std::ifstream in(file, std::ios::binary);
  std::string line, header;
  std::size_t points = 0;
  while (std::getline(in, line)) {
    if (line.rfind("DATA", 0) == 0) break;
    if (line.rfind("POINTS ", 0) == 0) points = std::strtoull(line.c_str() + 7, nullptr, 10);
    if (line.rfind("FIELDS", 0) == 0 || line.rfind("SIZE", 0) == 0 || line.rfind("TYPE", 0) == 0 || line.rfind("COUNT", 0) == 0)
      header += line + "\n";
  }
  if (line != "DATA binary" || header != kCacheHeaderFields) return reject("not a hipnav descriptor file");
  if (points == 0 || points > 1000000) return reject("bad point count");
  std::vector<float> data(points * kFloatsPerPoint);
  in.read(reinterpret_cast<char*>(data.data()), static_cast<std::streamsize>(data.size() * sizeof(float)));
  if (in.gcount() != static_cast<std::streamsize>(data.size() * sizeof(float)) || in.peek() != EOF) return reject("truncated or too long");
  for (float v : data)
    if (!std::isfinite(v)) return reject("a value is not finite");
  Cloud::Ptr cloud(new Cloud);
  Descriptors::Ptr descriptors(new Descriptors);
  cloud->resize(points);
  descriptors->resize(points);
  for (std::size_t i = 0; i < points; ++i) {
    const float* v = &data[i * kFloatsPerPoint];
    (*cloud)[i].getVector3fMap() = Eigen::Vector3f(v[0], v[1], v[2]);
    (*cloud)[i].getNormalVector3fMap() = Eigen::Vector3f(v[3], v[4], v[5]);
    std::copy(v + 6, v + kFloatsPerPoint, (*descriptors)[i].histogram);
  }
  f.cloud = cloud;
  f.descriptors = descriptors;
  return true;
}

void writeCache(const std::filesystem::path& file, const FemurModel::Features& f) {
  std::ostringstream out;
  const std::size_t n = f.cloud->size();
  out << "# .PCD v0.7 - hipnav femur descriptors (FPFH, mm)\nVERSION 0.7\n" << kCacheHeaderFields << "WIDTH " << n
      << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << n << "\nDATA binary\n";
  std::vector<float> data(n * kFloatsPerPoint);
  for (std::size_t i = 0; i < n; ++i) {
    float* v = &data[i * kFloatsPerPoint];
    const auto& p = (*f.cloud)[i];
    const float values[6] = {p.x, p.y, p.z, p.normal_x, p.normal_y, p.normal_z};
    std::copy(values, values + 6, v);
    std::copy((*f.descriptors)[i].histogram, (*f.descriptors)[i].histogram + kFpfhBins, v + 6);
  }
  out.write(reinterpret_cast<const char*>(data.data()), static_cast<std::streamsize>(data.size() * sizeof(float)));
  try {
    std::error_code ec;
    std::filesystem::create_directories(file.parent_path(), ec);
    writeFileAtomically(file, out.str());
  } catch (const Error& e) {
    log::warning(std::string("registration cache: ") + e.what() + "; the descriptors will be computed next time too");
  }
}

double meshArea(const model::TriangleMesh& mesh) {
  double area = 0;
  for (const auto& t : mesh.triangles)
    area += 0.5 * (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]).norm();
  return area;
}

// The table under the phantom: a plane holding enough of the ROI with (almost) nothing behind it as the camera
// sees it. A plane cut through the curved bone can hold as many points, but has bone on both sides; it is set
// aside and the search repeated.
std::optional<Plane> findTable(const Cloud& cloud, const GlobalOptions& o) {
  Cloud::Ptr search(new Cloud(cloud));
  for (int attempt = 0; attempt < 4 && search->size() >= 30; ++attempt) {
    pcl::SACSegmentation<pcl::PointNormal> seg;
    seg.setModelType(pcl::SACMODEL_PLANE);
    seg.setMethodType(pcl::SAC_RANSAC);
    seg.setDistanceThreshold(o.plane_fit_mm);
    seg.setMaxIterations(500);
    pcl::PointIndices inliers;
    pcl::ModelCoefficients coefficients;
    seg.setInputCloud(search);
    seg.segment(inliers, coefficients);
    if (coefficients.values.size() != 4 || double(inliers.indices.size()) < o.min_plane_share * double(cloud.size())) return std::nullopt;
    Plane plane;
    plane.normal = Eigen::Vector3f(coefficients.values[0], coefficients.values[1], coefficients.values[2]);
    const float n = plane.normal.norm();
    plane.normal /= n;
    plane.d = -coefficients.values[3] / n;
    if (plane.d < 0) {  // the camera (the origin) on the negative side: n.x < d for the points it sees in front
      plane.normal = -plane.normal;
      plane.d = -plane.d;
    }
    int behind = 0, off = 0;
    for (const auto& p : cloud) {
      const float s = plane.normal.dot(p.getVector3fMap()) - plane.d;  // > 0: beyond the plane, away from the camera
      if (std::abs(s) <= 2 * o.plane_fit_mm) continue;
      ++off;
      behind += s > 0;
    }
    log::debug("global registration: plane candidate n=(" + std::to_string(plane.normal.x()) + ", " + std::to_string(plane.normal.y()) +
               ", " + std::to_string(plane.normal.z()) + ") d=" + std::to_string(plane.d) + " holds " +
               std::to_string(inliers.indices.size()) + " of " + std::to_string(cloud.size()) + ", " + std::to_string(behind) + "/" +
               std::to_string(off) + " behind it");
    if (off == 0 || behind <= off / 20) return plane;
    Cloud::Ptr rest(new Cloud);
    std::vector<bool> used(search->size(), false);
    for (int i : inliers.indices) used[static_cast<size_t>(i)] = true;
    for (size_t i = 0; i < search->size(); ++i)
      if (!used[i]) rest->push_back((*search)[i]);
    search = rest;
  }
  return std::nullopt;
}

// The share of the model's surface (at `cam_from_femur`, within the region the scene was cropped to) that lies in
// front of a point the camera sees along about the same ray, by more than `margin_mm`: where the pose puts bone,
// the camera saw through to something behind it. Rays are binned by direction (x/z, y/z: no intrinsics needed);
// a bin keeps its nearest scene point, so a bin holding both bone and table is judged by the bone. Self-occlusion
// of the model is no violation (the hidden side lies behind what is seen).
double seeThroughShare(const std::vector<Eigen::Vector3f>& scene, const SurfaceModel& model, const geometry::Rigid3& cam_from_femur,
                       double margin_mm) {
  if (scene.empty()) return 0;
  constexpr float kBin = 0.004f;  // rad: about 3 mm at 700 mm, one sample of the stride-2 crop at a 525 px focal length
  Eigen::Vector3f lo = scene.front(), hi = scene.front();
  float umin = INFINITY, vmin = INFINITY, umax = -INFINITY, vmax = -INFINITY;
  for (const auto& p : scene) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
    umin = std::min(umin, p.x() / p.z());
    umax = std::max(umax, p.x() / p.z());
    vmin = std::min(vmin, p.y() / p.z());
    vmax = std::max(vmax, p.y() / p.z());
  }
  const int cols = static_cast<int>((umax - umin) / kBin) + 1, rows = static_cast<int>((vmax - vmin) / kBin) + 1;
  if (cols > 2000 || rows > 2000) return 0;
  std::vector<float> nearest(static_cast<std::size_t>(cols) * rows, INFINITY);
  auto bin = [&](const Eigen::Vector3f& p) -> long {
    if (!(p.z() > 0)) return -1;
    const int c = static_cast<int>((p.x() / p.z() - umin) / kBin), r = static_cast<int>((p.y() / p.z() - vmin) / kBin);
    if (c < 0 || r < 0 || c >= cols || r >= rows) return -1;
    return long(r) * cols + c;
  };
  for (const auto& p : scene) {
    const long b = bin(p);
    if (b >= 0) nearest[static_cast<std::size_t>(b)] = std::min(nearest[static_cast<std::size_t>(b)], p.z());
  }
  // The scene came from a sphere about the ROI's centre: judge only the model inside it (a bone nearer than the
  // sphere's front was cropped away, not seen through).
  const Eigen::Vector3f centre = 0.5f * (lo + hi);
  float radius = 0;
  for (const auto& p : scene) radius = std::max(radius, (p - centre).norm());
  radius -= 5;
  const Eigen::Matrix3f R = cam_from_femur.rotation().toRotationMatrix().cast<float>();
  const Eigen::Vector3f t = cam_from_femur.translation().cast<float>();
  std::vector<Eigen::Vector3f> in_cam(model.points.size());
  std::vector<float> model_nearest(nearest.size(), INFINITY);  // the model's own z-buffer: what of it the camera would see
  for (std::size_t i = 0; i < model.points.size(); ++i) {
    in_cam[i] = R * model.points[i] + t;
    const long b = bin(in_cam[i]);
    if (b >= 0) model_nearest[static_cast<std::size_t>(b)] = std::min(model_nearest[static_cast<std::size_t>(b)], in_cam[i].z());
  }
  // The scene's nearest point over a bin's 3 x 3 neighbourhood: a model point near a silhouette (where a bin may
  // hold only what lies beyond the edge) is judged against the edge itself.
  std::vector<float> near3(nearest.size(), INFINITY);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      float z = INFINITY;
      for (int dr = -1; dr <= 1; ++dr)
        for (int dc = -1; dc <= 1; ++dc)
          if (r + dr >= 0 && r + dr < rows && c + dc >= 0 && c + dc < cols) z = std::min(z, nearest[std::size_t(r + dr) * cols + (c + dc)]);
      near3[std::size_t(r) * cols + c] = z;
    }
  const auto margin = static_cast<float>(margin_mm);
  int judged = 0, through = 0;
  for (std::size_t i = 0; i < in_cam.size(); ++i) {
    const Eigen::Vector3f& p = in_cam[i];
    if ((p - centre).norm() > radius) continue;
    const long b = bin(p);
    if (b < 0 || !std::isfinite(nearest[static_cast<std::size_t>(b)])) continue;
    if (p.z() > model_nearest[static_cast<std::size_t>(b)] + 3.0f) continue;  // hidden behind the model's own surface
    if (-(R * model.normals[i]).dot(p.normalized()) < 0.5f) continue;       // seen at a grazing angle: a silhouette
    ++judged;
    through += p.z() < near3[static_cast<std::size_t>(b)] - margin;
  }
  return judged == 0 ? 0.0 : double(through) / judged;
}

// The share of the model's surface beyond the table plane (away from the camera) by more than `margin_mm`.
double belowTableShare(const SurfaceModel& model, const geometry::Rigid3& cam_from_femur, const Plane& table, double margin_mm) {
  const Eigen::Matrix3f R = cam_from_femur.rotation().toRotationMatrix().cast<float>();
  const Eigen::Vector3f t = cam_from_femur.translation().cast<float>();
  int below = 0;
  for (const auto& m : model.points) below += table.normal.dot(R * m + t) - table.d > margin_mm;
  return model.points.empty() ? 0.0 : double(below) / double(model.points.size());
}

// The refined poses' checks against the view, besides the constraint: why the pose is refused, or empty.
struct Verdict {
  std::string why;
  double see_through = 0, below_table = 0;
};
Verdict judge(const IcpResult& r, const std::vector<Eigen::Vector3f>& scene_with_table, const FemurModel& model,
              const std::optional<Plane>& table, const GlobalOptions& o) {
  Verdict v;
  auto num = [](double x, int n) { return std::to_string(x).substr(0, static_cast<std::size_t>(n)); };
  if (r.termination == IcpTermination::too_few_correspondences) return {"the refinement lost its correspondences"};
  if (r.fitness < o.min_fitness) return {"fitness " + num(r.fitness, 4) + " below " + num(o.min_fitness, 4)};
  if (r.rmse_mm > o.max_rmse_mm) return {"RMS " + num(r.rmse_mm, 4) + " mm above " + num(o.max_rmse_mm, 4) + " mm"};
  v.see_through = seeThroughShare(scene_with_table, model.surface(), r.cam_from_femur, o.see_through_margin_mm);
  v.below_table = table ? belowTableShare(model.surface(), r.cam_from_femur, *table, o.below_table_margin_mm) : 0;
  if (v.see_through > o.max_see_through)
    v.why = "the pose puts bone where the camera sees through (" + num(100 * v.see_through, 4) + " % of the model in view)";
  else if (v.below_table > o.max_below_table)
    v.why = "the pose puts bone inside the table (" + num(100 * v.below_table, 4) + " % of the model)";
  else if (r.constraint < o.min_constraint_if_unique)
    v.why = "an ambiguous view (constraint " + num(r.constraint, 5) + "): too little besides the head";
  return v;
}

// How well a refined pose explains the scene: its fitness, less a tenth of its RMS in mm.
double quality(const IcpResult& r) { return r.fitness - 0.1 * r.rmse_mm; }

// The poses about a refined one: ICP restarted from it turned about the scene's centroid (3 axes x +-15, 30, 60
// deg). A restart that settles elsewhere and passes the same checks is a rival: `better` if it explains the scene
// clearly better (quality() higher by 0.02: a sample consensus hypothesis slid along the bone), `as_good` if about as
// well (fitness within 0.02, RMS within 10 %: a view of little more than the spherical head turns about its centre
// without fitting worse).
struct Neighbourhood {
  std::optional<IcpResult> better;
  bool as_good = false;
  bool out_of_time = false;  // the deadline came first: not searched whole
};
constexpr int kNeighbourhoodRestarts = 18;
Neighbourhood searchNeighbourhood(const std::vector<Eigen::Vector3f>& scene, const std::vector<Eigen::Vector3f>& scene_with_table,
                                  const FemurModel& model, const IcpResult& found, const std::optional<Plane>& table, const GlobalOptions& o,
                                  const BudgetClock& clock, double budget_ms) {
  Neighbourhood n;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : scene) centroid += p.cast<double>();
  centroid /= double(scene.size());
  const Eigen::Vector3d bone_centre = found.cam_from_femur * model.bounds().centre_mm;
  constexpr double kDeg = 3.14159265358979323846 / 180;
  for (int axis = 0; axis < 3; ++axis)
    for (double deg : {-60.0, -30.0, -15.0, 15.0, 30.0, 60.0}) {
      if (clock.elapsedMs() > budget_ms) {
        n.out_of_time = true;
        return n;
      }
      const geometry::Rigid3 turn = geometry::Rigid3::translation(centroid) *
                                    geometry::Rigid3::fromAxisAngle(deg * kDeg * Eigen::Vector3d::Unit(axis)) *
                                    geometry::Rigid3::translation(-centroid);
      const IcpResult r = alignSurface(scene, model.surface(), turn * found.cam_from_femur, o.refine);
      if (r.termination == IcpTermination::too_few_correspondences || r.fitness < o.min_fitness || r.rmse_mm > o.max_rmse_mm) continue;
      if (quality(r) < quality(found) - 0.02) continue;  // clearly worse
      const geometry::Rigid3 step = found.cam_from_femur.inverse() * r.cam_from_femur;
      if (step.rotationAngle() < 2 * kDeg && (r.cam_from_femur * model.bounds().centre_mm - bone_centre).norm() < 2) continue;  // back
      if (!judge(r, scene_with_table, model, table, o).why.empty()) continue;
      log::debug("global registration: a rival pose " + std::to_string(step.rotationAngle() / kDeg) + " deg away (fitness " +
                 std::to_string(r.fitness) + ", RMS " + std::to_string(r.rmse_mm) + " mm)");
      if (quality(r) > quality(found) + 0.02) {
        if (!n.better || quality(r) > quality(*n.better)) n.better = r;
      } else if (r.fitness >= found.fitness - 0.02 && r.rmse_mm <= 1.1 * found.rmse_mm) {
        n.as_good = true;
      }
    }
  return n;
}

}  // namespace

void FemurModelOptions::validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(icp_spacing_mm) || !positive(grid_cell_mm) || !positive(grid_band_mm) || !positive(feature_voxel_mm) ||
      !positive(normal_radius_mm) || !positive(feature_radius_mm))
    throw InvalidInput("femur model: spacings and radii must be positive");
  if (icp_spacing_mm < 0.3 || feature_voxel_mm < 1) throw InvalidInput("femur model: samples closer than 0.3 mm (voxels under 1 mm) are too many");
  if (!region.centre_mm.allFinite() || !(region.radius_mm >= 0)) throw InvalidInput("femur model: bad region");
}

FemurModel::~FemurModel() = default;

std::size_t FemurModel::featurePointCount() const { return features_->cloud->size(); }

std::shared_ptr<const FemurModel> FemurModel::prepare(const model::TriangleMesh& mesh, const FemurModelOptions& o,
                                                      const std::filesystem::path& cache_dir) {
  o.validate();
  std::shared_ptr<FemurModel> m(new FemurModel);
  m->options_ = o;
  const double area = meshArea(mesh);
  if (!(area > 0)) throw InvalidInput("femur model: the mesh has no area");
  const auto count = static_cast<std::size_t>(std::min(2e6, area / (o.icp_spacing_mm * o.icp_spacing_mm)));
  const model::SurfaceSamples samples = model::sampleSurface(mesh, count, 7);
  // The mesh may wind inwards; the normals must point out of the bone (towards a camera that sees it).
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const auto& p : samples.points) centroid += p;
  centroid /= double(samples.points.size());
  double outward = 0;
  for (std::size_t i = 0; i < samples.points.size(); ++i) outward += samples.normals[i].dot(samples.points[i] - centroid);
  const float sign = outward >= 0 ? 1.0f : -1.0f;
  for (std::size_t i = 0; i < samples.points.size(); ++i) {
    if (o.region.radius_mm > 0 && (samples.points[i] - o.region.centre_mm).norm() > o.region.radius_mm) continue;
    m->surface_.points.push_back(samples.points[i].cast<float>());
    m->surface_.normals.push_back(sign * samples.normals[i].cast<float>());
  }
  if (m->surface_.points.size() < 100) throw InvalidInput("femur model: the region holds almost no surface");
  m->surface_.grid = ClosestPointGrid(m->surface_.points, o.grid_cell_mm, o.grid_band_mm);
  // Bounds: the smallest sphere about the surface's centroid that holds it.
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : m->surface_.points) c += p.cast<double>();
  c /= double(m->surface_.points.size());
  double r = 0;
  for (const auto& p : m->surface_.points) r = std::max(r, (p.cast<double>() - c).norm());
  m->bounds_ = {c, r};

  m->features_ = std::make_unique<Features>();
  if (!cache_dir.empty()) {
    m->cache_file_ = cache_dir / (cacheKey(mesh, o) + ".pcd");
    m->from_cache_ = readCache(m->cache_file_, *m->features_);
  }
  if (!m->from_cache_) {
    m->features_->cloud = voxelDownsample(toCloud(m->surface_.points, &m->surface_.normals), o.feature_voxel_mm);
    m->features_->descriptors = fpfh(m->features_->cloud, o.feature_radius_mm);
    if (!cache_dir.empty()) writeCache(m->cache_file_, *m->features_);
  }
  m->features_->descriptor_tree.setInputCloud(m->features_->descriptors);
  return m;
}

std::filesystem::path defaultRegistrationCache() { return user_dirs::cache() / "registration"; }

void GlobalOptions::validate() const {
  if (iterations_per_attempt < 100 || attempts < 1 || min_rounds < 1 || !(time_budget_ms > 0) || !(max_see_through >= 0) || !(see_through_margin_mm > 0) ||
      !(max_below_table >= 0) || !(below_table_margin_mm > 0) || !(min_constraint_if_unique >= 0 && min_constraint_if_unique <= min_constraint) || correspondence_randomness < 1 || correspondence_randomness > 16 || !(similarity > 0 && similarity < 1) ||
      !(inlier_fraction > 0 && inlier_fraction <= 1) || !(plane_distance_mm > 0) || !(plane_fit_mm > 0) || !(min_fitness > 0 && min_fitness <= 1) ||
      !(max_rmse_mm > 0) || !(min_constraint >= 0))
    throw InvalidInput("global registration: bad options");
}

std::vector<Eigen::Vector3f> withoutPlane(const std::vector<Eigen::Vector3f>& points, const Plane& plane, double distance_mm) {
  std::vector<Eigen::Vector3f> out;
  out.reserve(points.size());
  const auto d = static_cast<float>(distance_mm);
  for (const auto& p : points)
    if (plane.distance(p) > d) out.push_back(p);
  return out;
}

GlobalResult registerGlobally(const std::vector<Eigen::Vector3f>& scene_in, const FemurModel& model, const GlobalOptions& o) {
  o.validate();
  const auto start = std::chrono::steady_clock::now();
  const BudgetClock clock(o.budget_on_thread_cpu);  // the budget's: from the start, features included
  GlobalResult result;
  auto finish = [&](const std::string& reason) {
    result.reason = reason;
    result.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    return result;
  };
  const FemurModelOptions& mo = model.options();
  std::vector<Eigen::Vector3f> scene = scene_in;
  if (scene.size() < 100) return finish("too few points in the region of interest (" + std::to_string(scene.size()) + ")");

  Cloud::Ptr cloud = voxelDownsample(toCloud(scene, nullptr), mo.feature_voxel_mm);
  if (o.remove_dominant_plane && cloud->size() >= 100) {
    if (const std::optional<Plane> table = findTable(*cloud, o)) {
      result.table = table;
      scene = withoutPlane(scene, *table, o.plane_distance_mm);
      cloud = voxelDownsample(toCloud(scene, nullptr), mo.feature_voxel_mm);
    }
  }
  result.scene_points = static_cast<int>(cloud->size());
  if (cloud->size() < 30) return finish("too few points besides the table (" + std::to_string(cloud->size()) + ")");

  pcl::NormalEstimationOMP<pcl::PointNormal, pcl::PointNormal> normals(2);
  normals.setInputCloud(cloud);
  normals.setRadiusSearch(mo.normal_radius_mm);
  normals.setViewPoint(0, 0, 0);  // towards the camera: the outward normal of the surface it sees
  normals.compute(*cloud);
  Cloud::Ptr valid(new Cloud);
  for (const auto& p : *cloud)
    if (std::isfinite(p.normal_x)) valid->push_back(p);
  const Descriptors::Ptr descriptors = fpfh(valid, mo.feature_radius_mm);

  // Each scene point's most similar model descriptors (the sample draws one of them).
  const int k = o.correspondence_randomness;
  std::vector<int> scene_index;                 // into `valid`, points with a finite descriptor
  std::vector<std::array<int, 16>> similar;     // their k most similar model points
  {
    std::vector<int> idx(static_cast<std::size_t>(k));
    std::vector<float> d2(static_cast<std::size_t>(k));
    for (std::size_t i = 0; i < valid->size(); ++i) {
      const auto& h = (*descriptors)[i].histogram;
      if (!std::all_of(h, h + kFpfhBins, [](float v) { return std::isfinite(v); })) continue;
      if (model.features().descriptor_tree.nearestKSearch((*descriptors)[i], k, idx, d2) != k) continue;
      std::array<int, 16> a{};
      std::copy(idx.begin(), idx.end(), a.begin());
      scene_index.push_back(static_cast<int>(i));
      similar.push_back(a);
    }
  }
  if (scene_index.size() < 3) return finish("too few scene points with descriptors (" + std::to_string(scene_index.size()) + ")");

  // The sample consensus (after PCL's SampleConsensusPrerejective, with an early stop and a clock): three scene
  // points, each paired with one of its most similar model points, are kept only if their triangles agree in edge
  // lengths (`similarity`); the rigid fit of the three then scores the whole scene: a point counts when the
  // model's closest surface point (the ICP grid) is within 1.5 voxels and faces the same way, weighted
  // 1 - (d / 1.5 voxels)^2. Rounds of `iterations_per_attempt` samples: the best hypothesis of a round, unlike any
  // tried before, is refined and tested; the first that passes is taken. No round starts (and a round stops) when
  // the time budget would be overrun.
  const Cloud& mcloud = *model.features().cloud;
  const SurfaceModel& surface = model.surface();
  const float tau = static_cast<float>(1.5 * mo.feature_voxel_mm);
  const float min_edge = static_cast<float>(3 * mo.feature_voxel_mm);
  const auto sim = static_cast<float>(o.similarity);
  std::mt19937 rng(o.seed);
  std::uniform_int_distribution<std::size_t> pick_scene(0, scene_index.size() - 1);
  std::uniform_int_distribution<int> pick_similar(0, k - 1);
  auto score = [&](const Eigen::Matrix3f& R, const Eigen::Vector3f& t, int* inliers) {
    float total = 0;
    int count = 0;
    for (const auto& p : *valid) {
      const Eigen::Vector3f q = R * p.getVector3fMap() + t;
      const int i = surface.grid.lookup(q);
      if (i < 0) continue;
      const float d = (q - surface.points[static_cast<std::size_t>(i)]).norm();
      if (d > tau || (R * p.getNormalVector3fMap()).dot(surface.normals[static_cast<std::size_t>(i)]) < 0.3f) continue;
      ++count;
      total += 1 - (d / tau) * (d / tau);
    }
    if (inliers) *inliers = count;
    return total;
  };
  struct Tried {
    Eigen::Matrix3f R;
    Eigen::Vector3f centre;  // the model's bounding-sphere centre in the camera frame
  };
  std::vector<Tried> tried;
  const Eigen::Vector3f bounds_centre = model.bounds().centre_mm.cast<float>();
  auto isTried = [&](const Eigen::Matrix3f& R_fc, const Eigen::Vector3f& t_fc) {
    const Eigen::Matrix3f R = R_fc.transpose();          // cam_from_femur
    const Eigen::Vector3f c = R * (bounds_centre - t_fc);
    for (const auto& x : tried) {
      const float cos_angle = std::clamp(((x.R.transpose() * R).trace() - 1) / 2, -1.0f, 1.0f);
      if ((x.centre - c).norm() < 10 && cos_angle > std::cos(10.0f * 3.14159265f / 180)) return true;
    }
    return false;
  };
  auto elapsedMs = [&] { return clock.elapsedMs(); };
  std::string why = "no pose explains enough of the scene (no sample consensus hypothesis)";
  double slowest_check_ms = 10;  // a round's refinement and test
  double slowest_icp_ms = 1;
  // What must fit in the budget after a round: its test, and the search about the best pose (a second one, after a
  // better pose was found, gets what is left; cut short, it refuses).
  auto reserveMs = [&] { return slowest_check_ms + kNeighbourhoodRestarts * slowest_icp_ms; };
  bool passed = false;
  std::optional<IcpResult> best_pass;
  for (int attempt = 0; attempt < o.attempts && !passed; ++attempt) {
    if (elapsedMs() + reserveMs() > o.time_budget_ms) break;
    ++result.attempts;
    float best = -1;
    int best_inliers = 0;
    Eigen::Matrix3f best_R;
    Eigen::Vector3f best_t;
    for (int it = 0; it < o.iterations_per_attempt; ++it) {
      if ((it & 127) == 127 && elapsedMs() + reserveMs() > o.time_budget_ms) break;
      std::array<std::size_t, 3> s3{pick_scene(rng), pick_scene(rng), pick_scene(rng)};
      Eigen::Matrix3f src, dst;
      bool ok = true;
      for (int j = 0; j < 3 && ok; ++j) {
        const int si = scene_index[s3[static_cast<std::size_t>(j)]];
        src.col(j) = (*valid)[static_cast<std::size_t>(si)].getVector3fMap();
        dst.col(j) = mcloud[static_cast<std::size_t>(similar[s3[static_cast<std::size_t>(j)]][static_cast<std::size_t>(pick_similar(rng))])].getVector3fMap();
      }
      for (int a = 0; a < 3 && ok; ++a) {
        const int b = (a + 1) % 3;
        const float ds = (src.col(a) - src.col(b)).norm(), dm = (dst.col(a) - dst.col(b)).norm();
        ok = ds >= min_edge && std::min(ds, dm) >= sim * std::max(ds, dm);
      }
      if (!ok) continue;
      const Eigen::Matrix4f T = Eigen::umeyama(src, dst, false);  // femur_from_cam
      const Eigen::Matrix3f R = T.topLeftCorner<3, 3>();
      const Eigen::Vector3f t = T.topRightCorner<3, 1>();
      int inliers = 0;
      const float sc = score(R, t, &inliers);
      if (sc <= best || double(inliers) < o.inlier_fraction * double(valid->size()) || isTried(R, t)) continue;
      best = sc;
      best_inliers = inliers;
      best_R = R;
      best_t = t;
    }
    if (best < 0) continue;
    const double check_start = clock.elapsedMs();
    result.coarse_fitness = double(best_inliers) / double(valid->size());
    Eigen::Matrix4d femur_from_cam = Eigen::Matrix4d::Identity();
    femur_from_cam.topLeftCorner<3, 3>() = best_R.cast<double>();
    femur_from_cam.topRightCorner<3, 1>() = best_t.cast<double>();
    const geometry::Rigid3 coarse = geometry::Rigid3::fromMatrix(femur_from_cam, 1e-3).inverse();
    tried.push_back({best_R.transpose(), best_R.transpose() * (bounds_centre - best_t)});
    result.refined = alignSurface(scene, surface, coarse, o.refine);
    slowest_icp_ms = std::max(slowest_icp_ms, clock.elapsedMs() - check_start);
    result.cam_from_femur = result.refined.cam_from_femur;
    tried.push_back({result.cam_from_femur.rotation().toRotationMatrix().cast<float>(),  // nor the refined pose
                     (result.cam_from_femur * model.bounds().centre_mm).cast<float>()});
    const Verdict v = judge(result.refined, scene_in, model, result.table, o);
    log::debug("global registration: round " + std::to_string(attempt + 1) + ", " + std::to_string(valid->size()) + " scene points" +
               (result.table ? " (table removed)" : "") + ", coarse fitness " + std::to_string(result.coarse_fitness) +
               ", refined fitness " + std::to_string(result.refined.fitness) + ", RMS " + std::to_string(result.refined.rmse_mm) +
               " mm, see-through " + std::to_string(v.see_through) + ", below table " + std::to_string(v.below_table) + ", " +
               std::to_string(elapsedMs()) + " ms: " + (v.why.empty() ? "passes" : v.why));
    if (v.why.empty()) {
      if (!best_pass || quality(result.refined) > quality(*best_pass)) best_pass = result.refined;
    } else {
      why = v.why;
    }
    passed = best_pass && result.attempts >= o.min_rounds;
    slowest_check_ms = std::max(slowest_check_ms, clock.elapsedMs() - check_start);
  }
  if (!best_pass) {
    result.see_through = judge(result.refined, scene_in, model, result.table, o).see_through;
    return finish(why);
  }
  // The neighbourhood of the best: a clearly better fit replaces it (and is searched about in turn); an as-good
  // rival elsewhere means the view does not pin the pose (the head alone, or a flat stretch of fits): refused.
  IcpResult chosen = *best_pass;
  for (int step = 0; step < 2; ++step) {
    const Neighbourhood n = searchNeighbourhood(scene, scene_in, model, chosen, result.table, o,
                                                clock, o.time_budget_ms);
    result.rival_searched = true;
    if (n.out_of_time) {
      result.refined = chosen;
      result.cam_from_femur = chosen.cam_from_femur;
      return finish("out of time before the poses about the best were searched");
    }
    if (n.better) {
      chosen = *n.better;
      continue;
    }
    if (n.as_good) {
      result.refined = chosen;
      result.cam_from_femur = chosen.cam_from_femur;
      return finish("an ambiguous view (constraint " + std::to_string(chosen.constraint).substr(0, 5) +
                    ", a rival pose fits as well): the view does not pin the pose");
    }
    break;
  }
  result.refined = chosen;
  result.cam_from_femur = chosen.cam_from_femur;
  const Verdict v = judge(chosen, scene_in, model, result.table, o);
  result.see_through = v.see_through;
  result.below_table = v.below_table;
  if (!v.why.empty()) return finish(v.why);
  passed = true;
  if (!passed) return finish(why);
  result.success = true;
  return finish("");
}

}  // namespace hipnav::registration
