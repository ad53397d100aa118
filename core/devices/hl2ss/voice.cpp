// Voice input's byte layouts and the UTF-8/UTF-16 conversion they need.
#include "devices/hl2ss/voice.h"

#include "base/error.h"
#include "devices/hl2ss/bytes.h"

namespace hipnav::devices::hl2ss {
namespace {

constexpr char16_t kByteOrderMark = 0xFEFF;

}  // namespace

const std::vector<std::string>& workflowPhrases() {
  static const std::vector<std::string> phrases = {"placed", "align", "register", "link", "navigate", "next", "back",
                                                   "pivot", "spin", "calibrated", "touch"};
  return phrases;
}

std::u16string utf16OfUtf8(const std::string& text) {
  std::u16string out;
  for (std::size_t i = 0; i < text.size();) {
    const auto byte = [&](std::size_t k) { return static_cast<std::uint8_t>(text[k]); };
    const std::uint8_t lead = byte(i);
    const int extra = lead < 0x80 ? 0 : (lead & 0xE0) == 0xC0 ? 1 : (lead & 0xF0) == 0xE0 ? 2 : (lead & 0xF8) == 0xF0 ? 3 : -1;
    if (extra < 0) throw InvalidInput("not UTF-8 at byte " + std::to_string(i));
    if (i + static_cast<std::size_t>(extra) >= text.size() && extra > 0)
      throw InvalidInput("not UTF-8 at byte " + std::to_string(i) + " (a character cut short)");
    char32_t c = extra == 0 ? lead : lead & (0x3F >> extra);
    for (int k = 1; k <= extra; ++k) {
      const std::uint8_t next = byte(i + static_cast<std::size_t>(k));
      if ((next & 0xC0) != 0x80) throw InvalidInput("not UTF-8 at byte " + std::to_string(i + static_cast<std::size_t>(k)));
      c = (c << 6) | (next & 0x3F);
    }
    static constexpr char32_t kSmallest[] = {0, 0x80, 0x800, 0x10000};
    if (c < kSmallest[extra] || c > 0x10FFFF || (c >= 0xD800 && c <= 0xDFFF))
      throw InvalidInput("not UTF-8 at byte " + std::to_string(i) + " (an overlong form or not a character)");
    if (c >= 0x10000) {
      out.push_back(static_cast<char16_t>(0xD800 + ((c - 0x10000) >> 10)));
      out.push_back(static_cast<char16_t>(0xDC00 + ((c - 0x10000) & 0x3FF)));
    } else {
      out.push_back(static_cast<char16_t>(c));
    }
    i += static_cast<std::size_t>(extra) + 1;
  }
  return out;
}

std::string utf8OfUtf16(const std::u16string& text) {
  std::string out;
  for (std::size_t i = 0; i < text.size(); ++i) {
    char32_t c = text[i];
    if (c >= 0xD800 && c <= 0xDBFF) {
      if (i + 1 >= text.size() || text[i + 1] < 0xDC00 || text[i + 1] > 0xDFFF)
        throw InvalidInput("not UTF-16 at unit " + std::to_string(i) + " (a lone high surrogate)");
      c = 0x10000 + ((c - 0xD800) << 10) + (text[++i] - 0xDC00);
    } else if (c >= 0xDC00 && c <= 0xDFFF) {
      throw InvalidInput("not UTF-16 at unit " + std::to_string(i) + " (a lone low surrogate)");
    }
    if (c < 0x80) {
      out.push_back(static_cast<char>(c));
    } else if (c < 0x800) {
      out.push_back(static_cast<char>(0xC0 | (c >> 6)));
      out.push_back(static_cast<char>(0x80 | (c & 0x3F)));
    } else if (c < 0x10000) {
      out.push_back(static_cast<char>(0xE0 | (c >> 12)));
      out.push_back(static_cast<char>(0x80 | ((c >> 6) & 0x3F)));
      out.push_back(static_cast<char>(0x80 | (c & 0x3F)));
    } else {
      out.push_back(static_cast<char>(0xF0 | (c >> 18)));
      out.push_back(static_cast<char>(0x80 | ((c >> 12) & 0x3F)));
      out.push_back(static_cast<char>(0x80 | ((c >> 6) & 0x3F)));
      out.push_back(static_cast<char>(0x80 | (c & 0x3F)));
    }
  }
  return out;
}

std::vector<std::uint8_t> encodeVoiceRegistration(const std::vector<std::string>& phrases) {
  if (phrases.empty() || phrases.size() > 0xFFFF) throw InvalidInput("hl2ss voice: 1 to 65535 phrases, not " + std::to_string(phrases.size()));
  ByteWriter w;
  w.u16(static_cast<std::uint16_t>(phrases.size()));
  for (const std::string& phrase : phrases) {
    if (phrase.empty()) throw InvalidInput("hl2ss voice: an empty phrase (the server skips it, and the indices would shift)");
    const std::u16string units = kByteOrderMark + utf16OfUtf8(phrase);
    if (units.size() * 2 > 0xFFFF) throw InvalidInput("hl2ss voice: the phrase '" + phrase.substr(0, 40) + "...' is over 65535 bytes");
    w.u16(static_cast<std::uint16_t>(units.size() * 2));
    for (char16_t u : units) w.u16(u);
  }
  return std::move(w.data());
}

std::size_t voiceRegistrationSize(std::span<const std::uint8_t> available) {
  if (available.size() < 2) return 0;
  ByteReader r(available, "hl2ss voice registration");
  const std::uint16_t count = r.u16("count");
  std::size_t need = 2;
  for (std::uint16_t i = 0; i < count; ++i) {
    if (available.size() < need + 2) return 0;
    const std::uint16_t length = r.u16("length");
    need += 2 + length;
    if (available.size() < need) return 0;
    r.bytes(length, "phrase");
  }
  return need;
}

std::vector<std::string> decodeVoiceRegistration(std::span<const std::uint8_t> bytes) {
  ByteReader r(bytes, "hl2ss voice registration");
  const std::uint16_t count = r.u16("count");
  std::vector<std::string> phrases;
  for (std::uint16_t i = 0; i < count; ++i) {
    const std::uint16_t length = r.u16("length");
    if (length % 2 != 0) throw InvalidInput("hl2ss voice registration: phrase " + std::to_string(i) + ": an odd byte length " + std::to_string(length));
    ByteReader text(r.bytes(length, "phrase"), "hl2ss voice phrase");
    std::u16string units;
    for (std::uint16_t k = 0; k < length / 2; ++k) units.push_back(static_cast<char16_t>(text.u16("unit")));
    if (!units.empty() && units.front() == kByteOrderMark) units.erase(0, 1);
    if (units.empty()) continue;  // the server skips empty phrases
    phrases.push_back(utf8OfUtf16(units));
  }
  if (r.remaining() != 0) throw InvalidInput("hl2ss voice registration: " + std::to_string(r.remaining()) + " bytes after its phrases");
  return phrases;
}

std::vector<std::uint8_t> encodeVoiceResults(const std::vector<VoiceResult>& results) {
  ByteWriter w;
  w.u32(static_cast<std::uint32_t>(results.size()));
  for (const VoiceResult& v : results) {
    w.u32(v.index);
    w.u32(v.confidence);
    w.u64(v.duration_ticks);
    w.u64(v.start_ticks);
    w.f64(v.raw_confidence);
  }
  return std::move(w.data());
}

VoiceResult decodeVoiceResult(std::span<const std::uint8_t> bytes) {
  if (bytes.size() != kVoiceResultBytes)
    throw InvalidInput("hl2ss voice result: " + std::to_string(bytes.size()) + " bytes, not 32");
  ByteReader r(bytes, "hl2ss voice result");
  VoiceResult v;
  v.index = r.u32("index");
  v.confidence = r.u32("confidence");
  v.duration_ticks = r.u64("duration");
  v.start_ticks = r.u64("start");
  v.raw_confidence = r.f64("raw confidence");
  return v;
}

}  // namespace hipnav::devices::hl2ss
