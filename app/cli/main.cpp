// hipnav-cli: the headless workstation. Exit codes: 0 ok, 1 run-time failure, 2 bad input or usage.
#include <iostream>

#include "base/error.h"
#include "base/log.h"
#include "base/version.h"
#include "commands.h"

int main(int argc, char** argv) {
  using namespace hipnav;
  CLI::App app{"hipnav-cli: navigation workstation for AR-guided hip resurfacing (headless)"};
  app.set_version_flag("--version", std::string("hipnav-cli ") + version() + " (plan format 1)");
  app.require_subcommand(1);
  bool verbose = false;
  app.add_flag("-v,--verbose", verbose, "Print debug messages");

  cli::Action action;
  cli::addPlanCommands(app, action);
  cli::addModelCommands(app, action);
  cli::addRecordingCommands(app, action);
  cli::addSimCommand(app, action);
  cli::addIrCommands(app, action);
  cli::addCalibrateCommands(app, action);
  cli::addNavigateCommands(app, action);
  cli::addReviewCommands(app, action);
  cli::addRegisterCommands(app, action);
  cli::addServeCommand(app, action);
  cli::addHl2ssCommands(app, action);
  cli::addOpenni2Commands(app, action);
  cli::addDemoCommand(app, action);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return cli::kExitBadInput;
  }
  log::setMinimumLevel(verbose ? log::Level::debug : log::Level::info);
  log::setSink([verbose](log::Level level, std::string_view message) {
    if (level >= log::Level::warning || verbose) std::cerr << log::levelName(level) << ": " << message << '\n';
  });

  try {
    return action ? action() : cli::kExitBadInput;
  } catch (const Error& e) {
    std::cerr << "error: " << e.what() << '\n';
    return cli::kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "internal error: " << e.what() << '\n';
    return cli::kExitFailure;
  }
}
