// The femur model prepared for registration: a dense surface for ICP (surface_icp.h) and, for the global
// registration, a voxel-downsampled cloud with normals and FPFH descriptors. The descriptors are the slow part;
// they are cached on disk per model content and options (binary PCD files) so a second start is quick.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "model/mesh.h"
#include "registration/surface_icp.h"

namespace hipnav::registration {

struct FemurModelOptions {
  ModelRegion region;               // the part of the femur the depth camera can see (0 radius: all of it)
  double icp_spacing_mm = 1.5;      // dense surface samples for ICP
  double grid_cell_mm = 1.0;
  double grid_band_mm = 6.0;        // the grid answers within this distance of the surface
  double feature_voxel_mm = 3.0;    // the global registration's clouds
  double normal_radius_mm = 7.5;    // scene normals (the model's come from the mesh)
  double feature_radius_mm = 15.0;  // FPFH
  void validate() const;            // throws InvalidInput
};

class FemurModel {
 public:
  struct Features;  // PCL's clouds, kept out of this header
  // Throws InvalidInput for bad options or a region without surface. With a cache folder, descriptors computed
  // before for the same mesh and options are read back instead of computed (a damaged cache file is recomputed).
  static std::shared_ptr<const FemurModel> prepare(const model::TriangleMesh& mesh, const FemurModelOptions& options,
                                                   const std::filesystem::path& cache_dir = {});
  ~FemurModel();

  const SurfaceModel& surface() const { return surface_; }
  const FemurModelOptions& options() const { return options_; }
  const Features& features() const { return *features_; }
  std::size_t featurePointCount() const;
  // The sphere that bounds the prepared surface (femur frame): the end of the camera's view cone for obstacles.
  const ModelRegion& bounds() const { return bounds_; }
  bool featuresFromCache() const { return from_cache_; }
  const std::filesystem::path& cacheFile() const { return cache_file_; }

 private:
  FemurModel() = default;
  SurfaceModel surface_;
  FemurModelOptions options_;
  std::unique_ptr<Features> features_;
  ModelRegion bounds_;
  bool from_cache_ = false;
  std::filesystem::path cache_file_;
};

// The default cache folder: $XDG_CACHE_HOME/hipnav/registration or ~/.cache/hipnav/registration.
std::filesystem::path defaultRegistrationCache();

}  // namespace hipnav::registration
