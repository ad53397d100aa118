// Shared by navigate and serve: the navigator of a recording, and the timed command scripts.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "navigation/navigator.h"
#include "plan/plan.h"
#include "session/recording.h"

namespace hipnav::cli {

struct TimedCommand {
  double t_s;
  std::string text;
};
// "T_S COMMAND ..." per line; '#' starts a comment. Throws FileError / FormatError naming the line.
std::vector<TimedCommand> readCommands(const std::string& file);

// The navigator for a recording with navigate's options (drill calibration optional: without it the drill is not
// tracked and the navigate stage cannot be reached). Throws hipnav::Error for bad files or options.
std::unique_ptr<navigation::Navigator> makeNavigator(const NavigateOptions& options, const plan::Plan& plan,
                                                     const session::RecordingReader& reader);

}  // namespace hipnav::cli
