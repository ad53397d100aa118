// Test frames of every type with seeded random content, and exact (bit-for-bit) comparison.
#pragma once

#include <gtest/gtest.h>

#include <random>

#include "sensors/frames.h"

namespace hipnav::testing {

inline sensors::PinholeIntrinsics testIntrinsics(int width, int height) {
  sensors::PinholeIntrinsics k;
  k.width = width;
  k.height = height;
  k.fx = k.fy = 525.0;
  k.cx = (width - 1) / 2.0;
  k.cy = (height - 1) / 2.0;
  k.distortion = {0.01, -0.002, 0.0001, 0.0002, 0.0};
  return k;
}

template <typename T>
sensors::Image<T> randomImage(std::mt19937_64& rng, int w, int h, int c, int max_value) {
  sensors::Image<T> image(w, h, c);
  std::uniform_int_distribution<int> value(0, max_value);
  for (auto& v : image.data) v = static_cast<T>(value(rng));
  return image;
}

inline geometry::Rigid3 randomTestPose(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  return geometry::Rigid3(Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)), Eigen::Vector3d(n(rng), n(rng), n(rng)) * 100);
}

// A frame of the given kind; images are small unless `full_size`.
inline sensors::Frame makeFrame(sensors::StreamKind kind, std::uint64_t sequence, std::int64_t host_time_ns,
                                std::mt19937_64& rng,
                                std::shared_ptr<const sensors::UnprojectionMap> map = nullptr) {
  using namespace sensors;
  const FrameHeader header{sequence, host_time_ns + 1234, host_time_ns};
  switch (kind) {
    case StreamKind::tof: {
      TofFrame f;
      f.header = header;
      f.sensor = hololens1ShortThrow();
      f.sensor.width = 48;
      f.sensor.height = 45;
      if (sequence % 3 == 1) f.sensor.depth_step_mm = 4;  // a video-coded depth's steps are recorded too
      if (!map) map = std::make_shared<UnprojectionMap>(pinholeUnprojectionMap(testIntrinsics(48, 45), 20));
      f.unprojection = map;
      f.reflectivity = randomImage<std::uint16_t>(rng, 48, 45, 1, 255);
      f.depth_mm = randomImage<std::uint16_t>(rng, 48, 45, 1, 4000);
      return f;
    }
    case StreamKind::stereo_ir: {
      StereoIrFrame f;
      f.header = header;
      f.left = randomImage<std::uint8_t>(rng, 64, 48, 1, 255);
      f.right = randomImage<std::uint8_t>(rng, 64, 48, 1, 255);
      f.left_intrinsics = f.right_intrinsics = testIntrinsics(64, 48);
      f.right_from_left = randomTestPose(rng);
      return f;
    }
    case StreamKind::depth: {
      DepthFrame f;
      f.header = header;
      f.depth_mm = randomImage<std::uint16_t>(rng, 64, 48, 1, 3000);
      f.intrinsics = testIntrinsics(64, 48);
      return f;
    }
    case StreamKind::color: {
      ColorFrame f;
      f.header = header;
      f.rgb = randomImage<std::uint8_t>(rng, 64, 48, 3, 255);
      f.intrinsics = testIntrinsics(64, 48);
      return f;
    }
    case StreamKind::robot: {
      RobotState f;
      f.header = header;
      std::normal_distribution<double> q(0, 1);
      for (int i = 0; i < 7; ++i) f.joint_positions_rad.push_back(q(rng));
      f.base_from_ee = randomTestPose(rng);
      return f;
    }
    case StreamKind::digitizer: {
      DigitizerSample f;
      f.header = header;
      std::normal_distribution<double> p(0, 100);
      f.tip_mm = {p(rng), p(rng), p(rng)};
      f.button = sequence % 2 == 0;
      return f;
    }
    case StreamKind::pose: {
      PoseRecord f;
      f.header = header;
      f.dst = "tof";
      f.src = "ir_target";
      f.dst_from_src = randomTestPose(rng);
      f.status = "ok";
      f.quality = 0.123456789;
      return f;
    }
    case StreamKind::event: {
      EventRecord f;
      f.header = header;
      f.type = "guidance";
      f.json = R"({"head":"green","shaft":"red","position_error_mm":1.25})";
      return f;
    }
  }
  return EventRecord{};
}

inline bool samePose(const geometry::Rigid3& a, const geometry::Rigid3& b) {
  return a.rotation().coeffs() == b.rotation().coeffs() && a.translation() == b.translation();
}

// Every field equal, bit for bit.
inline void expectSameFrame(const sensors::Frame& a, const sensors::Frame& b) {
  using namespace sensors;
  ASSERT_EQ(a.index(), b.index());
  EXPECT_EQ(headerOf(a), headerOf(b));
  if (const auto* x = std::get_if<TofFrame>(&a)) {
    const auto& y = std::get<TofFrame>(b);
    EXPECT_EQ(x->sensor, y.sensor);
    EXPECT_EQ(x->reflectivity, y.reflectivity);
    EXPECT_EQ(x->depth_mm, y.depth_mm);
    ASSERT_TRUE(x->unprojection && y.unprojection);
    EXPECT_EQ(*x->unprojection, *y.unprojection);
  } else if (const auto* s = std::get_if<StereoIrFrame>(&a)) {
    const auto& t = std::get<StereoIrFrame>(b);
    EXPECT_EQ(s->left, t.left);
    EXPECT_EQ(s->right, t.right);
    EXPECT_EQ(s->left_intrinsics, t.left_intrinsics);
    EXPECT_EQ(s->right_intrinsics, t.right_intrinsics);
    EXPECT_TRUE(samePose(s->right_from_left, t.right_from_left));
  } else if (const auto* d = std::get_if<DepthFrame>(&a)) {
    EXPECT_EQ(d->depth_mm, std::get<DepthFrame>(b).depth_mm);
    EXPECT_EQ(d->intrinsics, std::get<DepthFrame>(b).intrinsics);
  } else if (const auto* c = std::get_if<ColorFrame>(&a)) {
    EXPECT_EQ(c->rgb, std::get<ColorFrame>(b).rgb);
    EXPECT_EQ(c->intrinsics, std::get<ColorFrame>(b).intrinsics);
  } else if (const auto* r = std::get_if<RobotState>(&a)) {
    EXPECT_EQ(r->joint_positions_rad, std::get<RobotState>(b).joint_positions_rad);
    EXPECT_TRUE(samePose(r->base_from_ee, std::get<RobotState>(b).base_from_ee));
  } else if (const auto* g = std::get_if<DigitizerSample>(&a)) {
    EXPECT_EQ(g->tip_mm, std::get<DigitizerSample>(b).tip_mm);
    EXPECT_EQ(g->button, std::get<DigitizerSample>(b).button);
  } else if (const auto* p = std::get_if<PoseRecord>(&a)) {
    const auto& q = std::get<PoseRecord>(b);
    EXPECT_EQ(p->dst, q.dst);
    EXPECT_EQ(p->src, q.src);
    EXPECT_TRUE(samePose(p->dst_from_src, q.dst_from_src));
    EXPECT_EQ(p->status, q.status);
    EXPECT_EQ(p->quality, q.quality);
  } else if (const auto* e = std::get_if<EventRecord>(&a)) {
    EXPECT_EQ(e->type, std::get<EventRecord>(b).type);
    EXPECT_EQ(e->json, std::get<EventRecord>(b).json);
  }
}

}  // namespace hipnav::testing
