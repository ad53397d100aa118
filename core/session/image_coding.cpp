#include "session/image_coding.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cstring>
#include <type_traits>
#include <vector>

#include "base/error.h"

namespace hipnav::session::detail {
namespace {

struct ImageSize {
  int width, height, channels;
  std::size_t count() const { return static_cast<std::size_t>(width) * height * channels; }
};

void putSize(int width, int height, int channels, ByteWriter& out) {
  out.put<std::int32_t>(width);
  out.put<std::int32_t>(height);
  out.put<std::int32_t>(channels);
}

ImageSize getSize(ByteReader& in, std::size_t bytes_per_value) {
  ImageSize s{in.get<std::int32_t>(), in.get<std::int32_t>(), in.get<std::int32_t>()};
  if (s.width < 0 || s.height < 0 || s.width > kMaxImageSide || s.height > kMaxImageSide || s.channels < 1 || s.channels > kMaxChannels)
    throw DecodeError("image size " + std::to_string(s.width) + "x" + std::to_string(s.height) + "x" + std::to_string(s.channels) +
                      " is out of range");
  if (s.count() * bytes_per_value > kMaxImageBytes) throw DecodeError("image is over 32 MiB");
  return s;
}

}  // namespace

}  // namespace hipnav::session::detail

namespace hipnav::session {

const char* imageCodingName(ImageCoding coding) {
  switch (coding) {
    case ImageCoding::raw: return "raw";
    case ImageCoding::delta16: return "delta16";
    case ImageCoding::jpeg: return "jpeg";
  }
  return "raw";
}

std::optional<ImageCoding> imageCodingNamed(const std::string& name) {
  for (const ImageCoding c : {ImageCoding::raw, ImageCoding::delta16, ImageCoding::jpeg})
    if (name == imageCodingName(c)) return c;
  return std::nullopt;
}

}  // namespace hipnav::session

namespace hipnav::session::detail {

namespace {

// The left neighbour of the same channel; a row's first value from the one above, the very first from 0. (MED, the
// JPEG-LS predictor, stored the simulator's depth 8 % larger and ToF no smaller: the noise dominates.)
template <typename T>
T predicted(const T* p, std::size_t i, std::size_t row, std::size_t channels) {
  return i % row >= channels ? p[i - channels] : i >= row ? p[i - row] : T(0);
}

// Residuals modulo 2^bits, zigzagged (0, -1, 1, -2, ... -> 0, 1, 2, 3, ...: a small residual of either sign has
// zero high bytes), as byte planes (lowest first).
template <typename T>
T zigzag(T residual) {
  using S = std::make_signed_t<T>;
  const S r = static_cast<S>(residual);
  return static_cast<T>((static_cast<T>(r) << 1) ^ static_cast<T>(r >> (8 * sizeof(T) - 1)));
}
template <typename T>
T unzigzag(T z) {
  return static_cast<T>((z >> 1) ^ static_cast<T>(-static_cast<T>(z & 1)));
}

template <typename T>
std::vector<std::uint8_t> residualPlanes(const T* p, std::size_t n, std::size_t row, std::size_t channels) {
  std::vector<std::uint8_t> planes(sizeof(T) * n);
  for (std::size_t i = 0; i < n; ++i) {
    const T residual = zigzag(static_cast<T>(p[i] - predicted(p, i, row, channels)));
    for (std::size_t b = 0; b < sizeof(T); ++b) planes[b * n + i] = static_cast<std::uint8_t>(residual >> (8 * b));
  }
  return planes;
}

template <typename T>
void fromResidualPlanes(const std::vector<std::uint8_t>& planes, T* p, std::size_t n, std::size_t row, std::size_t channels) {
  for (std::size_t i = 0; i < n; ++i) {
    T z = 0;
    for (std::size_t b = 0; b < sizeof(T); ++b) z = static_cast<T>(z | (T(planes[b * n + i]) << (8 * b)));
    p[i] = static_cast<T>(predicted(p, i, row, channels) + unzigzag(z));
  }
}

}  // namespace

void putDelta16(const sensors::ImageU16& image, ByteWriter& out) {
  putSize(image.width, image.height, image.channels, out);
  const auto planes = residualPlanes(image.data.data(), image.data.size(), std::size_t(image.width) * image.channels, std::size_t(image.channels));
  out.bytes(planes.data(), planes.size());
}

sensors::ImageU16 getDelta16(ByteReader& in) {
  const ImageSize s = getSize(in, 2);
  const std::size_t n = s.count();
  if (2 * n > in.remaining()) throw DecodeError("image data is truncated");
  std::vector<std::uint8_t> planes(2 * n);
  in.bytes(planes.data(), planes.size());
  sensors::ImageU16 image(s.width, s.height, s.channels);
  fromResidualPlanes(planes, image.data.data(), n, std::size_t(s.width) * s.channels, std::size_t(s.channels));
  return image;
}

void putDelta32(const sensors::ImageF32& image, ByteWriter& out) {
  putSize(image.width, image.height, image.channels, out);
  std::vector<std::uint32_t> bits(image.data.size());
  std::memcpy(bits.data(), image.data.data(), bits.size() * 4);
  const auto planes = residualPlanes(bits.data(), bits.size(), std::size_t(image.width) * image.channels, std::size_t(image.channels));
  out.bytes(planes.data(), planes.size());
}

sensors::ImageF32 getDelta32(ByteReader& in) {
  const ImageSize s = getSize(in, 4);
  const std::size_t n = s.count();
  if (4 * n > in.remaining()) throw DecodeError("image data is truncated");
  std::vector<std::uint8_t> planes(4 * n);
  in.bytes(planes.data(), planes.size());
  std::vector<std::uint32_t> bits(n);
  fromResidualPlanes(planes, bits.data(), n, std::size_t(s.width) * s.channels, std::size_t(s.channels));
  sensors::ImageF32 image(s.width, s.height, s.channels);
  std::memcpy(image.data.data(), bits.data(), n * 4);
  return image;
}

void putJpeg(const sensors::ImageU8& image, int quality, ByteWriter& out) {
  putSize(image.width, image.height, image.channels, out);
  if (image.channels != 1 && image.channels != 3) throw InvalidInput("recording: JPEG takes 1 or 3 channels, not " + std::to_string(image.channels));
  std::vector<std::uint8_t> jpeg;
  if (!image.empty()) {
    const cv::Mat wrapped(image.height, image.width, image.channels == 3 ? CV_8UC3 : CV_8UC1, const_cast<std::uint8_t*>(image.data.data()));
    cv::Mat bgr;
    if (image.channels == 3) cv::cvtColor(wrapped, bgr, cv::COLOR_RGB2BGR);  // OpenCV's order; the JPEG is true colour
    if (!cv::imencode(".jpg", image.channels == 3 ? bgr : wrapped, jpeg, {cv::IMWRITE_JPEG_QUALITY, quality}))
      throw InvalidInput("recording: JPEG encoding failed");
  }
  out.put(static_cast<std::uint32_t>(jpeg.size()));
  out.bytes(jpeg.data(), jpeg.size());
}

sensors::ImageU8 getJpeg(ByteReader& in) {
  const ImageSize s = getSize(in, 1);
  const auto length = in.get<std::uint32_t>();
  if (length > kMaxJpegBytes || length > in.remaining()) throw DecodeError("JPEG data is truncated");
  std::vector<std::uint8_t> jpeg(length);
  in.bytes(jpeg.data(), length);
  sensors::ImageU8 image(s.width, s.height, s.channels);
  if (s.count() == 0) {
    if (length != 0) throw DecodeError("JPEG data for an empty image");
    return image;
  }
  if (s.channels != 1 && s.channels != 3) throw DecodeError("JPEG image with " + std::to_string(s.channels) + " channels");
  cv::Mat decoded;
  try {
    decoded = cv::imdecode(jpeg, s.channels == 3 ? cv::IMREAD_COLOR : cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception&) {
    decoded.release();
  }
  if (decoded.empty() || decoded.cols != s.width || decoded.rows != s.height)
    throw DecodeError("JPEG data does not decode to the stated " + std::to_string(s.width) + "x" + std::to_string(s.height) + " image");
  cv::Mat out(s.height, s.width, s.channels == 3 ? CV_8UC3 : CV_8UC1, image.data.data());
  if (s.channels == 3) cv::cvtColor(decoded, out, cv::COLOR_BGR2RGB);
  else decoded.copyTo(out);
  return image;
}

}  // namespace hipnav::session::detail
