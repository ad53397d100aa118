// hl2ss voice input's bytes against hand-written ones (the layouts of srv/ipc_vi.cpp and viewer/hl2ss.py ipc_vi at
// 9a70fad2), and the UTF-8/UTF-16 conversion they rest on.
#include "devices/hl2ss/voice.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "base/error.h"
#include "hl2ss_test_bytes.h"

namespace hipnav::devices::hl2ss {
namespace {

using test::Bytes;
using test::le;
using ::testing::HasSubstr;

// What Python's ipc_vi.start(['pivot', 'Größe']) sends: str.encode('utf-16') writes a byte-order mark first.
Bytes pythonRegistration() {
  Bytes b;
  le(b, 2, 2);
  le(b, 12, 2);
  for (std::uint16_t u : std::initializer_list<std::uint16_t>{0xFEFF, 'p', 'i', 'v', 'o', 't'}) le(b, u, 2);
  le(b, 12, 2);
  for (std::uint16_t u : std::initializer_list<std::uint16_t>{0xFEFF, 'G', 'r', 0x00F6, 0x00DF, 'e'}) le(b, u, 2);
  return b;
}

TEST(Hl2ssVoice, TheRegistrationIsWhatPythonSends) {
  EXPECT_EQ(encodeVoiceRegistration({"pivot", "Gr\xC3\xB6\xC3\x9F" "e"}), pythonRegistration());
  EXPECT_EQ(decodeVoiceRegistration(pythonRegistration()), (std::vector<std::string>{"pivot", "Gr\xC3\xB6\xC3\x9F" "e"}));
  // Read as it arrives: the size is known once each length is in.
  const Bytes all = pythonRegistration();
  for (std::size_t n = 0; n < all.size(); ++n) EXPECT_EQ(voiceRegistrationSize(std::span(all).first(n)), 0u) << n;
  EXPECT_EQ(voiceRegistrationSize(all), all.size());
}

TEST(Hl2ssVoice, BadRegistrationsAreRefusedWithTheReason) {
  Bytes odd = pythonRegistration();
  odd[2] = 11;  // an odd byte length
  EXPECT_THROW(decodeVoiceRegistration(odd), InvalidInput);
  Bytes extra = pythonRegistration();
  extra.push_back(0);
  try {
    decodeVoiceRegistration(extra);
    ADD_FAILURE();
  } catch (const InvalidInput& e) {
    EXPECT_THAT(e.what(), HasSubstr("1 bytes after its phrases"));
  }
  const Bytes whole = pythonRegistration();
  EXPECT_THROW(decodeVoiceRegistration(std::span(whole).first(7)), InvalidInput);
  EXPECT_THROW(encodeVoiceRegistration({}), InvalidInput);
  EXPECT_THROW(encodeVoiceRegistration({""}), InvalidInput);
  EXPECT_THROW(encodeVoiceRegistration({"\xC3"}), InvalidInput);  // UTF-8 cut short
}

TEST(Hl2ssVoice, AResultIsThirtyTwoBytes) {
  Bytes b;
  le(b, 1, 4);  // count
  le(b, 7, 4);
  le(b, 1, 4);
  le(b, 4'500'000, 8);
  le(b, 133'000'000'000'000'000ull, 8);
  double raw = 0.75;
  std::uint64_t bits;
  std::memcpy(&bits, &raw, 8);
  le(b, bits, 8);
  const VoiceResult v{7, 1, 4'500'000, 133'000'000'000'000'000ull, 0.75};
  EXPECT_EQ(encodeVoiceResults({v}), b);
  EXPECT_EQ(decodeVoiceResult(std::span(b).subspan(4)), v);
  EXPECT_THROW(decodeVoiceResult(std::span(b).subspan(5)), InvalidInput);
}

TEST(Hl2ssVoice, Utf16RoundTripsAndRefusesMalformedText) {
  for (const std::string text : {"", "touch", "\xE2\x82\xAC", "\xF0\x9F\x98\x80 ok"}) EXPECT_EQ(utf8OfUtf16(utf16OfUtf8(text)), text);
  EXPECT_EQ(utf16OfUtf8("\xF0\x9F\x98\x80"), std::u16string(u"\U0001F600"));  // a surrogate pair
  for (const std::string bad : {"\x80", "\xC0\xAF", "\xED\xA0\x80", "\xF4\x90\x80\x80", "\xE2\x82"}) EXPECT_THROW(utf16OfUtf8(bad), InvalidInput) << bad.size();
  EXPECT_THROW(utf8OfUtf16(std::u16string(1, char16_t(0xD800))), InvalidInput);
  EXPECT_THROW(utf8OfUtf16(std::u16string(1, char16_t(0xDC00))), InvalidInput);
}

}  // namespace
}  // namespace hipnav::devices::hl2ss
