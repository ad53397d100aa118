// Little-endian reading and writing of the hl2ss wire formats (every field is little-endian; we do not assume the
// host is). A reader never reads past its end: it throws InvalidInput naming what it was reading.
#pragma once

#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <vector>

#include "base/error.h"

namespace hipnav::devices::hl2ss {

class ByteReader {
 public:
  ByteReader(std::span<const std::uint8_t> data, std::string what) : data_(data), what_(std::move(what)) {}
  std::uint8_t u8(const char* field) { return static_cast<std::uint8_t>(take(1, field)[0]); }
  std::uint16_t u16(const char* field) { return static_cast<std::uint16_t>(le(take(2, field), 2)); }
  std::uint32_t u32(const char* field) { return static_cast<std::uint32_t>(le(take(4, field), 4)); }
  std::uint64_t u64(const char* field) { return le(take(8, field), 8); }
  float f32(const char* field) {
    const std::uint32_t bits = u32(field);
    float v;
    std::memcpy(&v, &bits, sizeof v);
    return v;
  }
  double f64(const char* field) {
    const std::uint64_t bits = u64(field);
    double v;
    std::memcpy(&v, &bits, sizeof v);
    return v;
  }
  std::span<const std::uint8_t> bytes(std::size_t n, const char* field) { return take(n, field); }
  std::vector<float> f32s(std::size_t n, const char* field) {
    take(4 * n, field);  // checks the length first
    offset_ -= 4 * n;
    std::vector<float> v(n);
    for (float& x : v) x = f32(field);
    return v;
  }
  std::size_t remaining() const { return data_.size() - offset_; }
  std::size_t offset() const { return offset_; }

 private:
  std::span<const std::uint8_t> take(std::size_t n, const char* field) {
    if (n > remaining())
      throw InvalidInput(what_ + ": " + field + ": " + std::to_string(n) + " bytes at offset " + std::to_string(offset_) + ", only " +
                         std::to_string(remaining()) + " left");
    const auto s = data_.subspan(offset_, n);
    offset_ += n;
    return s;
  }
  static std::uint64_t le(std::span<const std::uint8_t> b, int n) {
    std::uint64_t v = 0;
    for (int i = n - 1; i >= 0; --i) v = (v << 8) | b[static_cast<std::size_t>(i)];
    return v;
  }
  std::span<const std::uint8_t> data_;
  std::size_t offset_ = 0;
  std::string what_;
};

class ByteWriter {
 public:
  void u8(std::uint8_t v) { out_.push_back(v); }
  void u16(std::uint16_t v) { le(v, 2); }
  void u32(std::uint32_t v) { le(v, 4); }
  void u64(std::uint64_t v) { le(v, 8); }
  void f32(float v) {
    std::uint32_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    u32(bits);
  }
  void f64(double v) {
    std::uint64_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    u64(bits);
  }
  void bytes(std::span<const std::uint8_t> b) { out_.insert(out_.end(), b.begin(), b.end()); }
  void f32s(std::span<const float> v) {
    for (float x : v) f32(x);
  }
  std::vector<std::uint8_t>& data() { return out_; }

 private:
  void le(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) out_.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  std::vector<std::uint8_t> out_;
};

}  // namespace hipnav::devices::hl2ss
