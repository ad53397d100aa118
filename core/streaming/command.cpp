// Checks on the headset's command strings before they reach the workflow.
#include "streaming/command.h"

#include <array>

namespace hipnav::streaming {

ParsedCommand parseCommand(std::string_view text) {
  ParsedCommand out;
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos) {
    out.error = "empty command";
    return out;
  }
  text = text.substr(first, text.find_last_not_of(" \t\r\n") - first + 1);
  if (text.size() > kMaxCommandBytes) {
    out.error = "command of " + std::to_string(text.size()) + " bytes (at most " + std::to_string(kMaxCommandBytes) + ")";
    return out;
  }
  for (const char c : text)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) {
      out.error = "command with a non-printable character";
      return out;
    }
  const std::string_view verb = text.substr(0, text.find(' '));
  if (verb == "pair") {
    std::string_view code = text.substr(verb.size());
    code.remove_prefix(std::min(code.find_first_not_of(' '), code.size()));
    if (code.empty() || code.find(' ') != std::string_view::npos) {
      out.error = "expected 'pair CODE'";
      return out;
    }
    out.kind = ParsedCommand::Kind::pair;
    out.text = std::string(code);
    return out;
  }
  static constexpr std::array<std::string_view, 10> kVerbs = {"placed", "align",    "select_roi", "register", "touch",
                                                              "link",   "navigate", "next",       "back",     "status"};
  for (const std::string_view known : kVerbs)
    if (verb == known) {
      out.kind = ParsedCommand::Kind::workflow;
      out.text = std::string(text);
      return out;
    }
  out.error = "unknown command '" + std::string(verb) +
              "' (placed, align, select_roi X Y Z R, register, touch, link, navigate, next, back, status, pair CODE)";
  return out;
}

}  // namespace hipnav::streaming
