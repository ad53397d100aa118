// hl2ss voice input (port 3815; srv/ipc_vi.cpp, viewer/hl2ss.py ipc_vi at 9a70fad2): the client registers its
// phrases, then polls; each poll answers the phrases recognised since the last one. Byte layouts only; the client
// and the emulator's server use them.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace hipnav::devices::hl2ss {

// The workflow's spoken commands (those without arguments): what the window's buttons and the headset's STRING
// commands say.
const std::vector<std::string>& workflowPhrases();

// Registration: u16 count, then per phrase u16 byte length and the phrase in UTF-16LE with a byte-order mark (as
// Python's str.encode('utf-16') writes it; the server keeps the bytes as they come). Throws InvalidInput for
// invalid UTF-8, an empty phrase, more than 65535 phrases or a phrase over 65535 bytes.
std::vector<std::uint8_t> encodeVoiceRegistration(const std::vector<std::string>& phrases_utf8);
// The server side: the phrases (UTF-8, byte-order mark dropped) of a complete registration; throws InvalidInput for
// a short or malformed one. voiceRegistrationSize: the bytes a registration needs once the first `available` are in
// (0 while it cannot tell).
std::vector<std::string> decodeVoiceRegistration(std::span<const std::uint8_t> bytes);
std::size_t voiceRegistrationSize(std::span<const std::uint8_t> available);

constexpr std::uint8_t kVoicePoll = 0x01, kVoiceStop = 0x00;

// One recognised phrase (32 bytes): index u32 into the registered list, confidence u32 (0 high, 1 medium, 2 low, 3
// rejected), duration u64 and start u64 (100 ns; start in UTC FILETIME), raw confidence f64.
struct VoiceResult {
  std::uint32_t index = 0;
  std::uint32_t confidence = 0;
  std::uint64_t duration_ticks = 0;
  std::uint64_t start_ticks = 0;
  double raw_confidence = 0;
  bool operator==(const VoiceResult&) const = default;
};
constexpr std::size_t kVoiceResultBytes = 32;
constexpr std::uint32_t kMaxVoiceResults = 4096;  // more in one poll is refused before reading them
// A poll's answer: u32 count, then the results.
std::vector<std::uint8_t> encodeVoiceResults(const std::vector<VoiceResult>& results);
VoiceResult decodeVoiceResult(std::span<const std::uint8_t> bytes);  // exactly 32 bytes, else InvalidInput

// UTF-8 and UTF-16 (code units, surrogate pairs for what is beyond the BMP); InvalidInput on malformed input.
std::u16string utf16OfUtf8(const std::string& text);
std::string utf8OfUtf16(const std::u16string& text);

}  // namespace hipnav::devices::hl2ss
