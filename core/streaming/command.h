// Commands the headset sends as STRING messages: "pair CODE" once, then the workflow's commands.
#pragma once

#include <string>
#include <string_view>

namespace hipnav::streaming {

constexpr std::size_t kMaxCommandBytes = 200;

struct ParsedCommand {
  enum class Kind { pair, workflow, invalid };
  Kind kind = Kind::invalid;
  std::string text;   // the command, trimmed (workflow), or the pairing code (pair)
  std::string error;  // for invalid: why
};

// Trims blanks; refuses empty, over-long or non-printable text and verbs the workflow does not know (the
// workflow itself checks the arguments). Never throws.
ParsedCommand parseCommand(std::string_view text);

}  // namespace hipnav::streaming
