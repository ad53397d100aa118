// hipnav-cli serve end to end: the OpenIGTLink project's own example receiver (ReceiveClient.cxx from Debian's
// openigtlink-examples, built by CMake) connected to it, the reference headset paired and commanding, the UDP
// datagrams, bad options, and SIGTERM.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Core>
#include <chrono>
#include <algorithm>
#include <set>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <thread>

#include "support/cli_run.h"
#include "support/process.h"
#include "support/temp_dir.h"

namespace hipnav {
namespace {

using hipnav::testing::cli;
using hipnav::testing::CliRun;
using hipnav::testing::Process;
using hipnav::testing::sourceDir;
using hipnav::testing::TempDir;
using ::testing::HasSubstr;

// Reads serve's output up to its "OpenIGTLink on ADDR:PORT" line; returns the port (0 if it never came).
int servePort(Process& serve) {
  static const std::regex pattern(R"(OpenIGTLink on [0-9.]+:([0-9]+))");
  while (const auto l = serve.line()) {
    std::smatch m;
    if (std::regex_search(*l, m, pattern)) return std::stoi(m[1]);
  }
  return 0;
}

std::map<std::uint64_t, nlohmann::json> readServeLog(const std::filesystem::path& file) {
  std::map<std::uint64_t, nlohmann::json> by_seq;
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);) {
    const nlohmann::json j = nlohmann::json::parse(line);
    by_seq[j["seq"].get<std::uint64_t>()] = j;
  }
  return by_seq;
}

class ServeCli : public ::testing::Test {
 protected:
  // One simulated session (31 s, stereo IR targets on the drill and the femur) and its drill calibration.
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    const CliRun sim = cli("sim " + (sourceDir() / "resources/scenarios/navigate-ir.json").string() + " --out " + rec());
    ASSERT_EQ(sim.exit_code, 0) << sim.output;
    const CliRun calibrate = cli("calibrate drill " + rec() + " " + drillArgs() +
                                 " --pivot-s 0.5:4.5 --spin-s 4.5:7.5 --out " + drill() + " --json");
    ASSERT_EQ(calibrate.exit_code, 0) << calibrate.output;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string rec() { return (*dir_ / "rec").string(); }
  static std::string drill() { return (*dir_ / "drill.json").string(); }
  static std::string drillArgs() {
    return "--drill " + (sourceDir() / "resources/tools/ir_target_drill.json").string() + " --sensor stereo";
  }
  static std::string serveArgs() {
    return std::string(HIPNAV_CLI) + " serve " + rec() + " " + drillArgs() + " --drill-calibration " + drill() +
           " --touch F01,F06,F09,F03 --port 0";
  }
  static TempDir* dir_;
};
TempDir* ServeCli::dir_ = nullptr;

Eigen::Matrix4d rowMajor(const nlohmann::json& values) {
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) m(i / 4, i % 4) = values[i].get<double>();
  return m;
}

// The OpenIGTLink example receiver prints each message; we parse what it printed and compare it with what serve
// says it published (its --out log, keyed by the sequence number in the GuidanceState STRING).
TEST_F(ServeCli, TheOpenIgtlinkExampleReceiverGetsTheTransformsAndTheState) {
  ASSERT_STRNE(HIPNAV_IGTL_RECEIVE_CLIENT, "")
      << "ReceiveClient.cxx not found at configure time: install openigtlink-examples (scripts/install-deps.sh)";
  TempDir work;
  const std::filesystem::path log = work / "serve.jsonl";
  Process serve(serveArgs() + " --auto-operate --speed 3 --wait-clients 1 --exit-at-end --out " + log.string());
  const int port = servePort(serve);
  ASSERT_GT(port, 0) << serve.rest();
  Process receiver(std::string(HIPNAV_IGTL_RECEIVE_CLIENT) + " 127.0.0.1 " + std::to_string(port));
  std::vector<std::string> lines;
  while (const auto l = receiver.line()) lines.push_back(*l);  // ends when serve closes the connection
  EXPECT_EQ(receiver.wait(), 0);
  const std::string serve_output = serve.rest();
  ASSERT_EQ(serve.wait(), 0) << serve_output;
  EXPECT_THAT(serve_output, HasSubstr("femur registered to its IR target"));
  const std::map<std::uint64_t, nlohmann::json> published = readServeLog(log);
  ASSERT_GT(published.size(), 100u);

  // Walk the receiver's output: TRANSFORM matrices, TDATA elements (name + matrix), then the state STRING.
  // igtl::PrintMatrix: a "=============" line, then four rows "a, b, c, d".
  auto matrixAt = [&](std::size_t i) {
    Eigen::Matrix4d m;
    if (lines.at(i).rfind("=====", 0) != 0) return std::optional<Eigen::Matrix4d>();
    for (int r = 0; r < 4; ++r) {
      std::string text = lines.at(i + 1 + static_cast<std::size_t>(r));
      std::replace(text.begin(), text.end(), ',', ' ');
      std::istringstream row(text);
      for (int c = 0; c < 4; ++c) row >> m(r, c);
      if (!row) return std::optional<Eigen::Matrix4d>();
    }
    return std::optional<Eigen::Matrix4d>(m);
  };
  std::vector<Eigen::Matrix4d> transforms;
  std::vector<std::pair<std::string, Eigen::Matrix4d>> elements;
  int states = 0, polydata = 0, transforms_checked = 0, elements_checked = 0, navigating_states = 0;
  std::set<std::string> names;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string& l = lines[i];
    if (l == "Receiving : POLYDATA") ++polydata;
    if (l == "Receiving TRANSFORM data type.") {
      const auto m = matrixAt(i + 1);
      ASSERT_TRUE(m) << "unparsable matrix after line " << i;
      transforms.push_back(*m);
    }
    if (l.rfind(" Name       : ", 0) == 0) {
      const std::string name = l.substr(14);
      ASSERT_EQ(lines.at(i + 2), " Matrix : ");
      const auto m = matrixAt(i + 3);
      ASSERT_TRUE(m);
      elements.emplace_back(name, *m);
    }
    if (l.rfind("Encoding: 3; String: {", 0) == 0) {
      const nlohmann::json state = nlohmann::json::parse(l.substr(l.find('{')));
      if (!state.contains("seq")) {  // the connect reply
        transforms.clear();
        elements.clear();
        continue;
      }
      ++states;
      const auto it = published.find(state["seq"].get<std::uint64_t>());
      ASSERT_NE(it, published.end()) << l;
      const nlohmann::json& p = it->second;
      EXPECT_EQ(state["head"], p["head"]);
      EXPECT_EQ(state["shaft"], p["shaft"]);
      EXPECT_EQ(state["position_error_mm"], p["position_error_mm"]);
      EXPECT_EQ(state["angle_error_deg"], p["angle_error_deg"]);
      EXPECT_EQ(state["stage"], p["stage"]);
      if (state["navigating"].get<bool>()) ++navigating_states;
      // The TRANSFORMs before it are the present poses in the order FemurToAnchor, DrillToAnchor, ArrowToAnchor.
      std::vector<std::string> present;
      for (const char* name : {"FemurToAnchor", "DrillToAnchor", "ArrowToAnchor"})
        if (!p[name].is_null()) present.push_back(name);
      EXPECT_EQ(transforms.size(), present.size()) << "seq " << state["seq"];
      for (std::size_t k = 0; k < std::min(transforms.size(), present.size()); ++k) {
        const Eigen::Matrix4d expected = rowMajor(p[present[k]]);
        EXPECT_LT((transforms[k] - expected).cwiseAbs().maxCoeff(), 0.01 * (1 + expected.cwiseAbs().maxCoeff()))
            << present[k] << " seq " << state["seq"];
        ++transforms_checked;
      }
      EXPECT_EQ(elements.size(), present.size());
      for (std::size_t k = 0; k < std::min(elements.size(), present.size()); ++k) {
        EXPECT_EQ(elements[k].first, present[k]);
        names.insert(elements[k].first);
        const Eigen::Matrix4d expected = rowMajor(p[present[k]]);
        EXPECT_LT((elements[k].second - expected).cwiseAbs().maxCoeff(), 0.01 * (1 + expected.cwiseAbs().maxCoeff()));
        ++elements_checked;
      }
      transforms.clear();
      elements.clear();
    }
  }
  EXPECT_EQ(polydata, 2);  // the femur model and the arrow
  EXPECT_EQ(states, static_cast<int>(published.size()));  // every update reached it (one client, never stalled)
  EXPECT_GT(navigating_states, 50);
  EXPECT_GT(transforms_checked, 100);
  EXPECT_GT(elements_checked, 100);
  EXPECT_EQ(names, (std::set<std::string>{"FemurToAnchor", "DrillToAnchor", "ArrowToAnchor"}));
}

// The reference headset: pairs with the printed code, commands, and prints one JSON line per update.
TEST_F(ServeCli, TheHeadlessHeadsetPairsCommandsAndPrintsUpdates) {
  Process serve(serveArgs() + " --pairing-code 2468 --wait-clients 1 --duration 60");
  const int port = servePort(serve);
  ASSERT_GT(port, 0) << serve.rest();
  const std::string headset = std::string(HIPNAV_HEADSET) + " --headless --count 20";
  const std::string address = " 127.0.0.1:" + std::to_string(port);
  // A wrong code: watching only, its command is refused. (The address after repeated --command options.)
  Process watcher(headset + " --pair 1111 --command register" + address);
  Process paired(headset + " --pair 2468 --command navigate --command register" + address);
  const std::string watcher_output = watcher.rest();
  EXPECT_EQ(watcher.wait(), 0) << watcher_output;
  const std::string paired_output = paired.rest();
  EXPECT_EQ(paired.wait(), 0) << paired_output;
  serve.signal(SIGINT);
  const std::string serve_output = serve.rest();
  EXPECT_EQ(serve.wait(), 0) << serve_output;

  EXPECT_THAT(watcher_output, HasSubstr(R"("command":"pair","message":"wrong pairing code")"));
  EXPECT_THAT(watcher_output, HasSubstr("not paired"));
  EXPECT_THAT(paired_output, HasSubstr(R"("accepted":true,"command":"pair")"));
  EXPECT_THAT(paired_output, HasSubstr(R"({"accepted":true,"command":"register")"));
  EXPECT_THAT(serve_output, HasSubstr("headset register: accepted"));
  // A command the workflow refuses comes back refused, with the workflow's reason.
  EXPECT_THAT(paired_output, HasSubstr(R"({"accepted":false,"command":"navigate","message":")"));
  EXPECT_THAT(serve_output, HasSubstr("headset navigate: refused"));
  EXPECT_EQ(serve_output.find("headset register: refused"), std::string::npos) << serve_output;
  // Twenty JSON lines with increasing sequence numbers and the state's fields.
  std::istringstream in(paired_output);
  int updates = 0;
  std::uint64_t last = 0;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] != '{') continue;
    const nlohmann::json j = nlohmann::json::parse(line);
    ++updates;
    EXPECT_GT(j["seq"].get<std::uint64_t>(), last);
    last = j["seq"].get<std::uint64_t>();
    for (const char* key : {"t_s", "stage", "head", "shaft", "position_error_mm", "angle_error_deg", "FemurToAnchor", "DrillToAnchor"})
      EXPECT_TRUE(j.contains(key)) << key;
    EXPECT_EQ(j["stage_name"], "register_femur");
  }
  EXPECT_EQ(updates, 20);
  EXPECT_THAT(paired_output, HasSubstr("2 models"));
}

// OpenIGTLink protocol 3 beside protocol 1 on one server: the headset that speaks 3 gets header version 2 with the
// metadata a v3 receiver reads, while libOpenIGTLink's own example receiver (version 1) still parses every message.
TEST_F(ServeCli, AProtocol3HeadsetAndAProtocol1ReceiverAreEachAnsweredInTheirOwn) {
  ASSERT_STRNE(HIPNAV_IGTL_RECEIVE_CLIENT, "") << "install openigtlink-examples (scripts/install-deps.sh)";
  Process serve(serveArgs() + " --auto-operate --speed 3 --wait-clients 2 --exit-at-end");
  const int port = servePort(serve);
  ASSERT_GT(port, 0) << serve.rest();
  Process receiver(std::string(HIPNAV_IGTL_RECEIVE_CLIENT) + " 127.0.0.1 " + std::to_string(port));
  Process headset(std::string(HIPNAV_HEADSET) + " --headless --openigtlink 3 --count 300 --timeout 60 127.0.0.1:" + std::to_string(port));
  const std::string headset_output = headset.rest();
  EXPECT_EQ(headset.wait(), 0) << headset_output;
  int receiver_matrices = 0;
  while (const auto l = receiver.line()) receiver_matrices += l->rfind("=====", 0) == 0;
  EXPECT_EQ(receiver.wait(), 0);
  const std::string serve_output = serve.rest();
  EXPECT_EQ(serve.wait(), 0) << serve_output;
  EXPECT_GT(receiver_matrices, 100);
  std::istringstream in(headset_output);
  int updates = 0, with_femur = 0;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] != '{') continue;
    const nlohmann::json j = nlohmann::json::parse(line);
    ++updates;
    EXPECT_EQ(j["header_version"], 2) << line;
    EXPECT_EQ(j["metadata"]["GuidanceState"]["MRMLNodeName"], "GuidanceState") << line;
    EXPECT_EQ(j["metadata"]["GuidanceState"]["GuidanceHead"], j["head"]) << line;
    if (j["metadata"].contains("FemurToAnchor")) {
      ++with_femur;
      EXPECT_EQ(j["metadata"]["FemurToAnchor"]["TransformStatus"], "OK") << line;
    }
  }
  EXPECT_EQ(updates, 300);
  EXPECT_GT(with_femur, 0);  // once the femur is registered (half way)
}

// Pixels of the headset's view by what they show: the femur's bone colour (warm: red over blue), the arrow's green.
struct ViewPixels {
  int bone = 0, green = 0;
};
ViewPixels countViewPixels(const std::filesystem::path& png) {
  const cv::Mat image = cv::imread(png.string(), cv::IMREAD_COLOR);  // B G R
  ViewPixels n;
  for (int r = 0; r < image.rows; ++r)
    for (int c = 0; c < image.cols; ++c) {
      const cv::Vec3b p = image.at<cv::Vec3b>(r, c);
      const int b = p[0], g = p[1], red = p[2];
      n.bone += red > 60 && red - b > 15 && std::abs(red - g) < 40;
      n.green += g > red + 40 && g > b + 40;
    }
  return n;
}

// The window mode under a virtual display: it renders what the stream carries and writes the view as the wearer has
// it (not framed again for the picture): once the femur is registered and the drill navigates, the femur and the
// arrow are in view.
TEST_F(ServeCli, TheHeadsetWindowRendersTheStream) {
  TempDir work;
  const std::filesystem::path png = work / "view.png";
  Process serve(serveArgs() + " --auto-operate --speed 3 --wait-clients 1 --duration 60");
  const int port = servePort(serve);
  ASSERT_GT(port, 0) << serve.rest();
  // 400 updates at 3x: past the registration (15.7 s) unless the machine is very slow; where the replay is then
  // depends on the load, so the picture is judged by what the viewer says it drew.
  Process viewer("xvfb-run -a " + std::string(HIPNAV_HEADSET) + " --screenshot " + png.string() +
                 " --count 400 127.0.0.1:" + std::to_string(port));
  const std::string output = viewer.rest();
  EXPECT_EQ(viewer.wait(), 0) << output;
  serve.signal(SIGTERM);
  EXPECT_EQ(serve.wait(), 0) << serve.rest();
  EXPECT_THAT(output, HasSubstr("updates; view written to"));
  std::ifstream in(png, std::ios::binary);
  std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  ASSERT_GT(bytes.size(), 8u);
  EXPECT_EQ(bytes.substr(1, 3), "PNG");
  EXPECT_GT(bytes.size(), 5000u);  // a rendered 960x720 frame (its content is not compared with a baseline)
  const ViewPixels seen = countViewPixels(png);
  if (output.find("femur shown") != std::string::npos) EXPECT_GT(seen.bone, 2000) << "the femur in view";
  else EXPECT_EQ(seen.bone, 0) << output;
  if (output.find("head green") != std::string::npos) EXPECT_GT(seen.green, 30) << "the arrow's head, green";
  std::cout << "headset view: " << seen.bone << " bone and " << seen.green << " green pixels\n";
}

TEST_F(ServeCli, DatagramsReachTheirDestination) {
  // A free UDP port for the headset to listen on.
  const int probe = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(probe, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  socklen_t len = sizeof a;
  getsockname(probe, reinterpret_cast<sockaddr*>(&a), &len);
  const int udp_port = ntohs(a.sin_port);
  ::close(probe);
  Process listener(std::string(HIPNAV_HEADSET) + " --headless --udp " + std::to_string(udp_port) + " --count 10 --timeout 60");
  // The sender starts once the listener has bound its port (a datagram before that would be lost).
  bool listening = false;
  while (const auto l = listener.line())
    if ((listening = l->find("listening on UDP port") != std::string::npos)) break;
  ASSERT_TRUE(listening) << listener.output();
  Process serve(serveArgs() + " --udp 127.0.0.1:" + std::to_string(udp_port) + " --duration 30");
  const std::string output = listener.rest();
  EXPECT_EQ(listener.wait(), 0) << output;
  serve.signal(SIGTERM);
  EXPECT_EQ(serve.wait(), 0) << serve.rest();
  std::istringstream in(output);
  int datagrams = 0;
  for (std::string line; std::getline(in, line);)
    if (!line.empty() && line[0] == '{') {
      const nlohmann::json j = nlohmann::json::parse(line);
      EXPECT_EQ(j["seq"].get<int>(), ++datagrams);
    }
  EXPECT_EQ(datagrams, 10);
}

// With nothing but the recording and the drill: serve operates the workflow itself (as the window does) and takes
// the recorded operator's touch order, so the stream reaches green guidance; --manual leaves it in stage 4.
TEST_F(ServeCli, ARecordingIsServedToGreenGuidanceWithoutAnyCommandGiven) {
  TempDir work;
  const std::string base = std::string("serve ") + rec() + " " + drillArgs() + " --drill-calibration " + drill() +
                           " --port 0 --exit-at-end --out ";
  auto states = [](const std::filesystem::path& file) {
    int green = 0, stage6 = 0;
    std::ifstream in(file);
    for (std::string line; std::getline(in, line);) {
      const nlohmann::json j = nlohmann::json::parse(line);
      green += j["head"] == "green" && j["shaft"] == "green";
      stage6 += j["stage"] == 6;
    }
    return std::pair(green, stage6);
  };
  const CliRun automatic = cli(base + (work / "auto.jsonl").string() + " --speed 2");
  ASSERT_EQ(automatic.exit_code, 0) << automatic.output;
  const auto [green, stage6] = states(work / "auto.jsonl");
  EXPECT_GT(green, 5) << automatic.output;  // reached at all (how many: the publication rate on the wall clock)
  EXPECT_GT(stage6, 100);
  const CliRun manual = cli(base + (work / "manual.jsonl").string() + " --speed 4 --manual");
  ASSERT_EQ(manual.exit_code, 0) << manual.output;
  EXPECT_EQ(states(work / "manual.jsonl"), std::pair(0, 0)) << manual.output;
  EXPECT_THAT(cli(base + (work / "x.jsonl").string() + " --manual --auto-operate").output, HasSubstr("--manual and --auto-operate contradict each other"));
}

TEST_F(ServeCli, SigtermEndsItCleanly) {
  Process serve(serveArgs() + " --duration 60");
  ASSERT_GT(servePort(serve), 0) << serve.rest();
  const auto before = std::chrono::steady_clock::now();
  serve.signal(SIGTERM);
  const std::string output = serve.rest();
  EXPECT_EQ(serve.wait(), 0) << output;
  EXPECT_LT(std::chrono::steady_clock::now() - before, std::chrono::seconds(30));  // well before --duration 60
  EXPECT_THAT(output, HasSubstr("updates published"));
}

TEST(ServeCliOptions, BadOptionsAreRefusedWithTheReason) {
  CliRun r = cli("serve --plan x.json");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("give a recording DIR, --sim SCENARIO or --source hl2ss:HOST"));
  r = cli("serve --sim " + (sourceDir() / "resources/scenarios/navigate-ir.json").string() + " --sensor tof --duration 1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("--sensor does not apply to --sim"));
  TempDir dir;
  const std::string rec = (dir / "rec").string();
  ASSERT_EQ(cli("sim " + (sourceDir() / "resources/scenarios/navigate-ir.json").string() + " --duration 1 --out " + rec).exit_code, 0);
  r = cli("serve " + rec + " --lockstep --port 0 --duration 1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("--lockstep applies to --sim only"));
  r = cli("serve " + rec + " --port 0 --bind 0.0.0.0 --duration 1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("give the headsets' addresses with --allow"));
  r = cli("serve " + rec + " --port 0 --udp nowhere --duration 1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("--udp: 'nowhere' is not HOST:PORT"));
  r = cli("serve " + rec + " --port 0 --allow 10.0.0.300 --duration 1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("--allow: '10.0.0.300'"));
  r = cli("serve " + rec + " --port 0 --pairing-code 'a b' --duration 1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.output, HasSubstr("--pairing-code"));
}

// --sim runs the simulator live (here in lockstep, so the stream is the same on a loaded machine): the stream
// carries what the live session sees, ages to not tracked once the scenario ends, and the run ends by itself with
// --exit-at-end.
TEST(ServeCliLive, TheSimulatorRunsLiveAndTheStreamTurnsNotTrackedWhenItEnds) {
  hipnav::testing::TempDir dir;
  // The navigate-ir scenario cut to 10 s: the femur target tracked, the drill calibrated in the session at 7.4 s
  // (pivot, spin, calibrated) and tracked from then on, nothing registered yet.
  nlohmann::json scenario = nlohmann::json::parse(std::ifstream(std::string(HIPNAV_SOURCE_DIR) + "/resources/scenarios/navigate-ir.json"));
  scenario["duration_s"] = 10;
  for (auto& t : scenario["ir_targets"]) t["definition"] = std::string(HIPNAV_SOURCE_DIR) + "/resources/tools/" +
                                                            std::filesystem::path(t["definition"].get<std::string>()).filename().string();
  scenario["rig_calibration"] = std::string(HIPNAV_SOURCE_DIR) + "/resources/rig/lab-stereo.json";
  const std::string file = (dir / "short.json").string();
  std::ofstream(file) << scenario.dump();
  const std::string out = (dir / "updates.jsonl").string();
  const CliRun r = cli("serve --sim " + file + " --lockstep --port 0 --exit-at-end --duration 300 --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, ::testing::HasSubstr("simulator: navigate-ir (drill: calibrated in the session) (rig: lab-stereo.json) in lockstep"));
  EXPECT_THAT(r.output, ::testing::HasSubstr("voice calibrated: accepted (drill calibrated on 'ir_target_drill'"));
  std::ifstream in(out);
  std::vector<nlohmann::json> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(nlohmann::json::parse(line));
  // Every refreshed state at 60 Hz of simulated time for 10 s, then a few on the wall clock until the poses are stale.
  ASSERT_GT(lines.size(), 590u) << r.output;
  EXPECT_LT(lines.size(), 900u) << r.output;
  double t_before = -1;
  for (const auto& l : lines) {
    EXPECT_GE(l["t_s"].get<double>(), t_before) << "published in the session's time order";
    t_before = l["t_s"].get<double>();
  }
  int with_drill = 0, drill_before_calibrated = 0;
  for (const auto& l : lines) {
    EXPECT_EQ(l["stage"], 4);
    EXPECT_NE(l["head"], "green");  // not registered: never green
    with_drill += !l["DrillToAnchor"].is_null();
    drill_before_calibrated += !l["DrillToAnchor"].is_null() && l["t_s"].get<double>() < 7.3;
  }
  EXPECT_GT(with_drill, 100) << "the drill's target is tracked live once calibrated";
  EXPECT_EQ(drill_before_calibrated, 0) << "an uncalibrated drill is not shown";
  EXPECT_TRUE(lines.back()["DrillToAnchor"].is_null()) << "after the end the poses are stale";
}

}  // namespace
}  // namespace hipnav
