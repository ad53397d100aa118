// The UDP datagram: the documented layout, round trip, and refusal of anything else.
#include "streaming/datagram.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>

namespace hipnav::streaming {
namespace {

using ::testing::HasSubstr;

StreamUpdate sample() {
  StreamUpdate u;
  u.sequence = 0x0102030405060708ULL;
  u.timestamp_s = 3.25;
  u.anchor_from_femur = geometry::Rigid3::fromAxisAngle({0.3, 0.2, 0.1}, {100, -50, 400});
  u.anchor_from_arrow = geometry::Rigid3::fromAxisAngle({-0.3, 0.0, 0.9}, {1, 2, 3});
  u.head = ArrowState::green;
  u.shaft = ArrowState::red;
  u.position_error_mm = 2.5;
  u.stage = 6;
  u.navigating = true;
  return u;
}

TEST(Datagram, TheLayoutIsTheDocumentedOne) {
  const Datagram d = encodeDatagram(sample());
  EXPECT_EQ(std::memcmp(d.data(), "HNAV", 4), 0);
  EXPECT_EQ(d[4], 1);  // version, little-endian
  EXPECT_EQ(d[5], 0);
  EXPECT_EQ(d[6], 124);
  EXPECT_EQ(d[8], 0x08);  // sequence, little-endian
  EXPECT_EQ(d[15], 0x01);
  EXPECT_EQ(d[24], 2);  // head green
  EXPECT_EQ(d[25], 1);  // shaft red
  EXPECT_EQ(d[26], 6);
  EXPECT_EQ(d[27], 0b0001'1011);  // navigating, femur, arrow, position error
  float x = 0;
  std::memcpy(&x, d.data() + 36, 4);
  EXPECT_FLOAT_EQ(x, 100.0f);
}

TEST(Datagram, RoundTrip) {
  const StreamUpdate u = sample();
  const Datagram d = encodeDatagram(u);
  const DecodedDatagram back = decodeDatagram(d.data(), d.size());
  ASSERT_TRUE(back.update) << back.error;
  EXPECT_EQ(back.update->sequence, u.sequence);
  EXPECT_DOUBLE_EQ(back.update->timestamp_s, 3.25);
  EXPECT_EQ(back.update->head, ArrowState::green);
  EXPECT_EQ(back.update->shaft, ArrowState::red);
  EXPECT_TRUE(back.update->navigating);
  EXPECT_FALSE(back.update->anchor_from_drill);
  ASSERT_TRUE(back.update->anchor_from_femur);
  EXPECT_LT((back.update->anchor_from_femur->matrix() - u.anchor_from_femur->matrix()).cwiseAbs().maxCoeff(), 1e-4);
  ASSERT_TRUE(back.update->position_error_mm);
  EXPECT_FALSE(back.update->angle_error_deg);
}

TEST(Datagram, AnythingElseIsRefusedWithTheReason) {
  Datagram d = encodeDatagram(sample());
  EXPECT_THAT(decodeDatagram(d.data(), 3).error, HasSubstr("shorter"));
  EXPECT_THAT(decodeDatagram(d.data(), 100).error, HasSubstr("expected 124"));
  Datagram flipped = d;
  flipped[40] ^= 0x10;
  EXPECT_THAT(decodeDatagram(flipped.data(), flipped.size()).error, HasSubstr("checksum"));
  Datagram v2 = d;
  v2[4] = 2;
  EXPECT_THAT(decodeDatagram(v2.data(), v2.size()).error, HasSubstr("version 2"));
  Datagram magic = d;
  magic[0] = 'X';
  EXPECT_THAT(decodeDatagram(magic.data(), magic.size()).error, HasSubstr("magic"));
}

}  // namespace
}  // namespace hipnav::streaming
