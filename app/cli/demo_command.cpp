// hipnav-cli demo: the workstation's main job on the built-in simulated operating room. It shows the demo plan and
// its femur model, then records a navigation session (resources/scenarios/navigate-ir.json: the drill is pivoted
// and spun in a divot, touches four fiducials, approaches the planned entry, holds and drills), calibrates the
// drill from the recording, runs the navigation chain on it and compares the guidance with the truth.
#include <iostream>

#include "base/user_dirs.h"
#include "commands.h"

namespace hipnav::cli {

void addDemoCommand(CLI::App& app, Action& action) {
  static std::string out;
  CLI::App* demo = app.add_subcommand(
      "demo", "Run the built-in demo: show plans/demo.plan.json, record and navigate a simulated session");
  demo->add_option("--out", out, "Folder for the recording and its results, replaced if it holds an earlier demo (default: "
                   "$XDG_DATA_HOME/hipnav/recordings/demo, i.e. ~/.local/share/hipnav/recordings/demo)");
  demo->callback([&action] {
    action = [] {
      if (out.empty()) out = (user_dirs::recordings() / "demo").string();
      const std::filesystem::path plan_file = planDir() / "demo.plan.json";
      std::cout << "hipnav demo: the built-in plan on the default femur\n\n";
      printMeshInfo(resourceDir() / "models" / "femur_right_mm.stl", 1.0, std::cout);
      std::cout << '\n';
      if (const int rc = runPlanShow(plan_file, false, std::cout); rc != kExitOk) return rc;
      // Only a folder made by an earlier demo is replaced: it holds nothing but what the demo writes.
      const std::filesystem::path folder(out);
      std::error_code ec;
      if (std::filesystem::exists(folder / "truth.jsonl", ec))
        for (const char* name : {"truth.jsonl", "session.hnrec", "drill_calibration.json", "guidance.jsonl"})
          std::filesystem::remove(folder / name, ec);
      const std::string ir_drill = (resourceDir() / "tools/ir_target_drill.json").string();
      std::cout << "\n1. Record the simulated session (resources/scenarios/navigate-ir.json)\n";
      if (const int rc = runSim((resourceDir() / "scenarios/navigate-ir.json").string(), out, 0); rc != kExitOk) return rc;
      std::cout << "\n2. Calibrate the drill from its pivot (0.5-4.5 s) and spin (4.5-7.5 s)\n";
      DrillCalibrationOptions calibration;
      calibration.recording = out;
      calibration.drill = ir_drill;
      calibration.sensor = "stereo";
      calibration.pivot_window = "0.5:4.5";
      calibration.spin_window = "4.5:7.5";
      calibration.out = (folder / "drill_calibration.json").string();
      if (const int rc = runDrillCalibration(calibration); rc != kExitOk) return rc;
      std::cout << "\n3. Navigate: register the femur by the touched fiducials, then guide the drill\n";
      NavigateOptions navigate;
      navigate.recording = out;
      navigate.plan = plan_file.string();
      navigate.out = (folder / "guidance.jsonl").string();
      navigate.drill_calibration = calibration.out;
      navigate.drill = ir_drill;
      navigate.sensor = "stereo";
      navigate.touch = "F01,F06,F09,F03";
      if (const int rc = runNavigate(navigate); rc != kExitOk) return rc;
      std::cout << "\n4. The guidance against the simulator's truth\n";
      NavEvalOptions eval;
      eval.recording = out;
      eval.guidance = navigate.out;
      eval.plan = plan_file.string();
      return runNavEval(eval);
    };
  });
}

}  // namespace hipnav::cli
