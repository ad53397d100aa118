// The app as `make demo` starts it: under Xvfb for long enough to register the femur and navigate, quit cleanly,
// and its screenshot shows the femur and the guidance arrow.
#include <gtest/gtest.h>

#include <QImage>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "support/temp_dir.h"

namespace {

struct AppRun {
  int exit_code = -1;
  std::string output;
};

AppRun runApp(const std::string& arguments) {
  AppRun r;
  FILE* pipe = popen((std::string(HIPNAV_APP) + " " + arguments + " 2>&1").c_str(), "r");
  if (!pipe) return r;
  char buffer[4096];
  std::size_t n;
  while ((n = fread(buffer, 1, sizeof buffer, pipe)) > 0) r.output.append(buffer, n);
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

TEST(AppSmoke, TheDemoNavigatesAndShowsTheFemurAndTheArrow) {
  hipnav::testing::TempDir dir;
  const std::string png = (dir / "window.png").string();
  // The demo scenario registers the femur at about 16 s and holds the drill on the plan from about 24 s. In
  // lockstep the window quits once it has shown 26 s of the session, however long the machine's load made that.
  const AppRun r = runApp("--lockstep --quit-after 26 --screenshot " + png);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("render loop"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("stage 6 navigate"), std::string::npos) << r.output;
  const QImage image(QString::fromStdString(png));
  ASSERT_FALSE(image.isNull()) << r.output;
  int bone = 0, green = 0;
  for (int y = 0; y < image.height(); y += 2)
    for (int x = 0; x < image.width(); x += 2) {
      const QColor c = image.pixelColor(x, y);
      if (c.red() > 150 && c.red() > c.blue() + 25 && std::abs(c.red() - c.green()) < 30) ++bone;  // the femur's bone colour
      if (c.green() > 120 && c.green() > 2 * c.red() && c.green() > 2 * c.blue()) ++green;        // the green arrow
    }
  EXPECT_GT(bone, 2000) << "the femur is drawn";
  EXPECT_GT(green, 100) << "the arrow is drawn, green on the plan";
}

// A recording of the demo scenario (as `make demo` records it) replays to navigation in the window: the recording
// carries the operator's touch order, and the window gives the rest of the workflow's commands itself.
TEST(AppSmoke, ARecordingOfTheDemoReplaysToNavigation) {
  hipnav::testing::TempDir dir;
  const std::string rec = (dir / "rec").string();
  const std::string sim = std::string(HIPNAV_CLI) + " sim " + HIPNAV_SOURCE_DIR + "/resources/scenarios/navigate-ir.json --duration 21 --out " + rec +
                          " > /dev/null 2>&1";
  ASSERT_EQ(std::system(sim.c_str()), 0);
  const AppRun r = runApp("--source " + rec + " --quit-after 21");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("stage 6 navigate"), std::string::npos) << r.output;
}

TEST(AppSmoke, BadArgumentsAreRefusedWithTheReason) {
  const AppRun r = runApp("--quit-after soon");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("--quit-after"), std::string::npos) << r.output;
  const AppRun t = runApp("--tab nowhere");
  EXPECT_EQ(t.exit_code, 2);
  EXPECT_NE(t.output.find("--tab"), std::string::npos) << t.output;
}

TEST(AppSmoke, AMissingSourceIsAnErrorNamingItAndTheAppEndsWithFailure) {
  const AppRun r = runApp("--source /nonexistent/session.hnrec --quit-after 4");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("/nonexistent"), std::string::npos) << r.output;
}

}  // namespace
