// Everything of the registration that uses PCL: the model's descriptors and their cache, and the global
// registration. PCL's headers stay in this file.
#include <pcl/features/fpfh_omp.h>
#include <pcl/features/normal_3d_omp.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_types.h>
#include <pcl/registration/sample_consensus_prerejective.h>
#include <pcl/sample_consensus/method_types.h>
#include <pcl/sample_consensus/model_types.h>
#include <pcl/segmentation/sac_segmentation.h>

#include <chrono>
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
#include "registration/femur_model.h"
#include "registration/global_registration.h"

namespace hipnav::registration {

using Cloud = pcl::PointCloud<pcl::PointNormal>;
using Descriptors = pcl::PointCloud<pcl::FPFHSignature33>;

struct FemurModel::Features {
  Cloud::Ptr cloud{new Cloud};
  Descriptors::Ptr descriptors{new Descriptors};
};

namespace {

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
  return m;
}

std::filesystem::path defaultRegistrationCache() {
  if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg) return std::filesystem::path(xdg) / "hipnav/registration";
  if (const char* home = std::getenv("HOME"); home && *home) return std::filesystem::path(home) / ".cache/hipnav/registration";
  return std::filesystem::temp_directory_path() / "hipnav-registration";
}

void GlobalOptions::validate() const {
  if (max_iterations < 100 || attempts < 1 || correspondence_randomness < 1 || !(similarity > 0 && similarity < 1) ||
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

  pcl::SampleConsensusPrerejective<pcl::PointNormal, pcl::PointNormal, pcl::FPFHSignature33> align;
  align.setInputSource(valid);
  align.setSourceFeatures(descriptors);
  align.setInputTarget(model.features().cloud);
  align.setTargetFeatures(model.features().descriptors);
  align.setNumberOfSamples(3);
  align.setCorrespondenceRandomness(o.correspondence_randomness);
  align.setSimilarityThreshold(static_cast<float>(o.similarity));
  align.setMaxCorrespondenceDistance(1.5 * mo.feature_voxel_mm);
  align.setInlierFraction(static_cast<float>(o.inlier_fraction));
  // Several short searches rather than one long one: PCL's search has no early exit, and a search that settled on
  // a wrong hypothesis is better restarted than continued. The first that passes the success test is taken.
  const int attempts = std::max(1, o.attempts);
  align.setMaximumIterations(std::max(100, o.max_iterations / attempts));
  std::string why = "no pose explains enough of the scene (descriptor RANSAC found no hypothesis)";
  for (int attempt = 0; attempt < attempts; ++attempt) {
    std::srand(o.seed + static_cast<unsigned>(attempt));  // PCL's sampler draws from rand(): reproducible
    Cloud aligned;
    align.align(aligned);
    if (!align.hasConverged()) continue;
    result.coarse_fitness = double(align.getInliers().size()) / double(valid->size());
    const Eigen::Matrix4d femur_from_cam = align.getFinalTransformation().cast<double>();
    const geometry::Rigid3 coarse = geometry::Rigid3::fromMatrix(femur_from_cam, 1e-3).inverse();
    result.refined = alignSurface(scene, model.surface(), coarse, o.refine);
    result.cam_from_femur = result.refined.cam_from_femur;
    log::debug("global registration: attempt " + std::to_string(attempt + 1) + ", " + std::to_string(valid->size()) + " scene points" +
               (result.table ? " (table removed)" : "") + ", coarse fitness " + std::to_string(result.coarse_fitness) +
               ", refined fitness " + std::to_string(result.refined.fitness) + ", RMS " + std::to_string(result.refined.rmse_mm) + " mm");
    if (result.refined.termination == IcpTermination::too_few_correspondences)
      why = "the refinement lost its correspondences";
    else if (result.refined.fitness < o.min_fitness)
      why = "fitness " + std::to_string(result.refined.fitness).substr(0, 4) + " below " + std::to_string(o.min_fitness).substr(0, 4);
    else if (result.refined.rmse_mm > o.max_rmse_mm)
      why = "RMS " + std::to_string(result.refined.rmse_mm).substr(0, 4) + " mm above " + std::to_string(o.max_rmse_mm).substr(0, 4) + " mm";
    else if (result.refined.constraint < o.min_constraint)
      why = "an ambiguous view (constraint " + std::to_string(result.refined.constraint).substr(0, 5) + "): too little besides the head";
    else
      break;
    if (attempt + 1 == attempts) return finish(why);
  }
  if (!align.hasConverged()) return finish(why);
  result.success = true;
  return finish("");
}

}  // namespace hipnav::registration
