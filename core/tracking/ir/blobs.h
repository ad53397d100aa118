// IR tracking, steps 1-2: binarize the reflectivity and find the bright blobs. One pass over the pixels: the
// binary image is kept as runs (row, [begin, end)), and blobs are runs joined by union-find (8-connectivity).
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "sensors/frames.h"
#include "sensors/image.h"

namespace hipnav::tracking::ir {

// The binarization range, inclusive. 8-bit reflectivity: [250, 255] (the seed's T). 16-bit active brightness:
// the same fraction of full scale, [64250, 65535] (250 x 257).
struct ThresholdRange {
  std::uint16_t low = 250;
  std::uint16_t high = 255;
};
ThresholdRange defaultThreshold(int reflectivity_bits);

// The pixels a sensor measures: per row, the columns [begin, end) (empty rows: begin == end).
struct ValidRegion {
  int width = 0;
  int height = 0;
  std::vector<std::pair<int, int>> columns;
  bool contains(int row, int col) const {
    return row >= 0 && row < height && col >= columns[static_cast<size_t>(row)].first &&
           col < columns[static_cast<size_t>(row)].second;
  }
};
ValidRegion validRegion(const sensors::UnprojectionMap& map);  // the map's valid circle
ValidRegion wholeImage(int width, int height);

struct PixelRun {
  int row;
  int begin;  // first column
  int end;    // one past the last
};

// Step 1: the runs of pixels with low <= value <= high inside `region`, row by row. Rows of the image outside
// the region's height are ignored; the image must be region.width x region.height (InvalidInput otherwise).
void binarize(const sensors::ImageU16& image, ThresholdRange range, const ValidRegion& region, std::vector<PixelRun>& runs);
void binarize(const sensors::ImageU8& image, ThresholdRange range, const ValidRegion& region, std::vector<PixelRun>& runs);

struct Blob {
  int area = 0;  // pixels
  int row_min = 0, row_max = 0, col_min = 0, col_max = 0;
  double row = 0, col = 0;                 // centroid of the pixels (unweighted)
  double mu_rr = 0, mu_cc = 0, mu_rc = 0;  // central second moments per pixel
  bool touches_border = false;             // some pixel is next to one outside the valid region
  // Minor over major axis of the blob's moment ellipse (1 for a disc).
  double roundness() const;
};

// Step 2: 8-connected components of the runs (runs must be in row order, as binarize() gives them).
void findBlobs(const std::vector<PixelRun>& runs, const ValidRegion& region, std::vector<Blob>& blobs);

// Which blobs can be a marker sphere. The area range comes from the sphere's size seen between two distances.
struct BlobFilter {
  int min_area = 1;
  int max_area = 400;
  double min_roundness = 0.5;  // blobs of 1-3 pixels are always accepted as round
  bool reject_border = true;   // a blob cut by the valid region's edge has a biased centre
  void validate() const;       // throws InvalidInput
};
// focal_px: the sensor's focal length in pixels; distances in mm.
BlobFilter sphereBlobFilter(double sphere_diameter_mm, double focal_px, double min_distance_mm, double max_distance_mm);

struct RejectedBlob {
  Blob blob;
  std::string reason;  // "too small", "too large", "not round", "touches the valid region's edge"
};
// Keeps the blobs that pass; the others go to `rejected` (when given) with the reason.
std::vector<Blob> filterBlobs(const std::vector<Blob>& blobs, const BlobFilter& filter,
                              std::vector<RejectedBlob>* rejected = nullptr);

}  // namespace hipnav::tracking::ir
