// PixelRun-length binarization and union-find labelling: each pixel is read once, and only the few bright ones are
// looked at twice.
#include "tracking/ir/blobs.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "base/error.h"

namespace hipnav::tracking::ir {

ThresholdRange defaultThreshold(int reflectivity_bits) {
  if (reflectivity_bits == 16) return {250 * 257, 65535};
  return {250, 255};
}

ValidRegion validRegion(const sensors::UnprojectionMap& map) {
  ValidRegion region;
  region.width = map.u.width;
  region.height = map.u.height;
  region.columns.resize(static_cast<size_t>(region.height));
  for (int row = 0; row < region.height; ++row) {
    const double dr = row - map.valid_centre_row;
    const double half_sq = map.valid_radius_px * map.valid_radius_px - dr * dr;
    auto& [begin, end] = region.columns[static_cast<size_t>(row)];
    begin = end = 0;
    if (half_sq < 0) continue;
    const double half = std::sqrt(half_sq);
    begin = std::clamp(static_cast<int>(std::ceil(map.valid_centre_col - half)), 0, region.width);
    end = std::clamp(static_cast<int>(std::floor(map.valid_centre_col + half)) + 1, begin, region.width);
    // Exactly the pixels isValidPixel() accepts (the bounds above can be off by one through rounding).
    while (begin < end && !map.isValidPixel(row, begin)) ++begin;
    while (end > begin && !map.isValidPixel(row, end - 1)) --end;
  }
  return region;
}

ValidRegion wholeImage(int width, int height) {
  ValidRegion region;
  region.width = width;
  region.height = height;
  region.columns.assign(static_cast<size_t>(height), {0, width});
  return region;
}

namespace {

constexpr int kChunk = 32;

// Whether all kChunk values are below `low` (> 0). SSE2 (every x86-64) has no unsigned 16-bit compare or max, but
// its saturating subtraction v - (low - 1) is 0 exactly for v < low.
template <typename T>
bool darkChunk(const T* p, T low) {
#if defined(__SSE2__)
  const __m128i threshold = sizeof(T) == 2 ? _mm_set1_epi16(static_cast<short>(low - 1)) : _mm_set1_epi8(static_cast<char>(low - 1));
  __m128i any = _mm_setzero_si128();
  for (int k = 0; k < kChunk * static_cast<int>(sizeof(T)); k += 16) {
    const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(reinterpret_cast<const char*>(p) + k));
    any = _mm_or_si128(any, sizeof(T) == 2 ? _mm_subs_epu16(v, threshold) : _mm_subs_epu8(v, threshold));
  }
  return _mm_movemask_epi8(_mm_cmpeq_epi8(any, _mm_setzero_si128())) == 0xFFFF;
#else
  T peak = 0;
  for (int k = 0; k < kChunk; ++k) peak = std::max(peak, p[k]);
  return peak < low;
#endif
}

template <typename T>
void binarizeImage(const sensors::Image<T>& image, ThresholdRange range, const ValidRegion& region, std::vector<PixelRun>& runs) {
  if (image.width != region.width || image.height != region.height || image.channels != 1)
    throw InvalidInput("binarize: the image is " + std::to_string(image.width) + "x" + std::to_string(image.height) +
                       "x" + std::to_string(image.channels) + ", the valid region " + std::to_string(region.width) +
                       "x" + std::to_string(region.height));
  runs.clear();
  const T low = static_cast<T>(std::min<int>(range.low, std::numeric_limits<T>::max()));
  const T high = static_cast<T>(std::min<int>(range.high, std::numeric_limits<T>::max()));
  if (range.low > range.high || range.low > std::numeric_limits<T>::max()) return;
  for (int row = 0; row < region.height; ++row) {
    const auto [begin, end] = region.columns[static_cast<size_t>(row)];
    const T* line = image.data.data() + static_cast<size_t>(row) * image.width;
    int col = begin;
    while (col < end) {
      // Skip dark stretches a chunk at a time.
      if (end - col >= kChunk && low > 0 && darkChunk(line + col, low)) {
        col += kChunk;
        continue;
      }
      const int stop = std::min(end, col + kChunk);
      for (; col < stop; ++col) {
        if (line[col] < low || line[col] > high) continue;
        const int start = col;
        while (col < end && line[col] >= low && line[col] <= high) ++col;
        runs.push_back({row, start, col});
        break;
      }
    }
  }
}

struct Moments {
  double n = 0, sc = 0, sr = 0, scc = 0, srr = 0, src = 0;
  int row_min = 1 << 30, row_max = -1, col_min = 1 << 30, col_max = -1;
  bool touches = false;
};

}  // namespace

void binarize(const sensors::ImageU16& image, ThresholdRange range, const ValidRegion& region, std::vector<PixelRun>& runs) {
  binarizeImage(image, range, region, runs);
}
void binarize(const sensors::ImageU8& image, ThresholdRange range, const ValidRegion& region, std::vector<PixelRun>& runs) {
  binarizeImage(image, range, region, runs);
}

double Blob::roundness() const {
  // Eigenvalues of the moment matrix [[mu_cc, mu_rc], [mu_rc, mu_rr]].
  const double mean = 0.5 * (mu_cc + mu_rr);
  const double diff = std::sqrt(0.25 * (mu_cc - mu_rr) * (mu_cc - mu_rr) + mu_rc * mu_rc);
  const double major = mean + diff, minor = mean - diff;
  return major > 0 ? std::sqrt(std::max(0.0, minor) / major) : 1.0;
}

void findBlobs(const std::vector<PixelRun>& runs, const ValidRegion& region, std::vector<Blob>& blobs) {
  blobs.clear();
  std::vector<int> parent(runs.size());
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int i) {
    while (parent[static_cast<size_t>(i)] != i) {
      parent[static_cast<size_t>(i)] = parent[static_cast<size_t>(parent[static_cast<size_t>(i)])];
      i = parent[static_cast<size_t>(i)];
    }
    return i;
  };
  // Join each run with the runs of the row above that touch it, diagonals included.
  size_t prev_begin = 0, prev_end = 0;  // the previous row's runs
  for (size_t i = 0; i < runs.size();) {
    const int row = runs[i].row;
    size_t j = i;
    while (j < runs.size() && runs[j].row == row) ++j;
    const bool above = prev_end > prev_begin && runs[prev_begin].row == row - 1;
    size_t p = prev_begin;
    for (size_t k = i; k < j && above; ++k) {
      while (p < prev_end && runs[p].end < runs[k].begin) ++p;  // ends left of k's diagonal neighbour
      for (size_t q = p; q < prev_end && runs[q].begin <= runs[k].end; ++q) {
        const int a = find(static_cast<int>(k)), b = find(static_cast<int>(q));
        if (a != b) parent[static_cast<size_t>(std::max(a, b))] = std::min(a, b);
      }
    }
    prev_begin = i;
    prev_end = j;
    i = j;
  }
  // Accumulate moments per component in closed form per run.
  std::vector<int> blob_of(runs.size(), -1);
  std::vector<Moments> moments;
  for (size_t i = 0; i < runs.size(); ++i) {
    const int root = find(static_cast<int>(i));
    int& b = blob_of[static_cast<size_t>(root)];
    if (b < 0) {
      b = static_cast<int>(moments.size());
      moments.emplace_back();
    }
    Moments& m = moments[static_cast<size_t>(b)];
    const PixelRun& r = runs[i];
    const double n = r.end - r.begin, first = r.begin, last = r.end - 1.0;
    const double sum_c = n * (first + last) / 2;
    const double sum_cc = (last * (last + 1) * (2 * last + 1) - (first - 1) * first * (2 * first - 1)) / 6;
    m.n += n;
    m.sc += sum_c;
    m.sr += n * r.row;
    m.scc += sum_cc;
    m.srr += n * r.row * r.row;
    m.src += sum_c * r.row;
    m.row_min = std::min(m.row_min, r.row);
    m.row_max = std::max(m.row_max, r.row);
    m.col_min = std::min(m.col_min, r.begin);
    m.col_max = std::max(m.col_max, r.end - 1);
    // Next to the edge of the valid region: left, right, or a neighbour row (diagonals too) not covering it.
    if (!m.touches) {
      const auto [b0, e0] = region.columns[static_cast<size_t>(r.row)];
      bool touches = r.begin <= b0 || r.end >= e0;
      for (int dr : {-1, 1}) {
        const int nr = r.row + dr;
        if (nr < 0 || nr >= region.height) {
          touches = true;
          continue;
        }
        const auto [b1, e1] = region.columns[static_cast<size_t>(nr)];
        if (r.begin - 1 < b1 || r.end + 1 > e1) touches = true;
      }
      m.touches = touches;
    }
  }
  blobs.reserve(moments.size());
  for (const Moments& m : moments) {
    Blob blob;
    blob.area = static_cast<int>(m.n);
    blob.row_min = m.row_min;
    blob.row_max = m.row_max;
    blob.col_min = m.col_min;
    blob.col_max = m.col_max;
    blob.col = m.sc / m.n;
    blob.row = m.sr / m.n;
    blob.mu_cc = m.scc / m.n - blob.col * blob.col;
    blob.mu_rr = m.srr / m.n - blob.row * blob.row;
    blob.mu_rc = m.src / m.n - blob.col * blob.row;
    blob.touches_border = m.touches;
    blobs.push_back(blob);
  }
}

void BlobFilter::validate() const {
  if (min_area < 1 || max_area < min_area) throw InvalidInput("blob filter: need 1 <= min_area <= max_area");
  if (!(min_roundness >= 0 && min_roundness <= 1)) throw InvalidInput("blob filter: min_roundness must be in [0, 1]");
}

BlobFilter sphereBlobFilter(double diameter_mm, double focal_px, double min_distance_mm, double max_distance_mm) {
  if (!(diameter_mm > 0 && focal_px > 0 && min_distance_mm > 0 && max_distance_mm >= min_distance_mm))
    throw InvalidInput("sphere blob filter: sizes and distances must be positive, min <= max");
  constexpr double kPi = 3.14159265358979323846;
  const double r_far = 0.5 * diameter_mm * focal_px / max_distance_mm;
  const double r_near = 0.5 * diameter_mm * focal_px / min_distance_mm;
  BlobFilter filter;
  // Saturation covers somewhat less than the silhouette (edge pixels mix with the background), and a little
  // more on a bright background: generous factors either way.
  filter.min_area = std::max(1, static_cast<int>(std::floor(0.3 * kPi * r_far * r_far)));
  filter.max_area = std::max(filter.min_area, static_cast<int>(std::ceil(2.0 * kPi * (r_near + 1) * (r_near + 1))));
  return filter;
}

std::vector<Blob> filterBlobs(const std::vector<Blob>& blobs, const BlobFilter& filter, std::vector<RejectedBlob>* rejected) {
  std::vector<Blob> kept;
  for (const Blob& b : blobs) {
    const char* reason = nullptr;
    if (b.area < filter.min_area) reason = "too small";
    else if (b.area > filter.max_area) reason = "too large";
    else if (b.area > 3 && b.roundness() < filter.min_roundness) reason = "not round";
    else if (filter.reject_border && b.touches_border) reason = "touches the valid region's edge";
    if (!reason) kept.push_back(b);
    else if (rejected) rejected->push_back({b, reason});
  }
  return kept;
}

}  // namespace hipnav::tracking::ir
