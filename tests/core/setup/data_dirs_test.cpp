// The shipped data is found by one rule (setup/data_dirs.h), never from the current directory, and is never the
// default place of a user's save. The installed layout is tested by tests/install (a real install).
#include <gtest/gtest.h>

#include "base/error.h"
#include "base/user_dirs.h"
#include "setup/data_dirs.h"
#include "support/scoped_environment.h"
#include "support/temp_dir.h"

namespace hipnav {
namespace {

using testing::ScopedEnvironment;
using testing::TempDir;

const std::filesystem::path kSource = HIPNAV_SOURCE_DIR;

TEST(DataDirs, AProgramInTheBuildFolderReadsTheCheckoutWhateverTheCurrentDirectory) {
  ScopedEnvironment resources("HIPNAV_RESOURCE_DIR", std::nullopt);
  ScopedEnvironment plans("HIPNAV_PLAN_DIR", std::nullopt);
  TempDir elsewhere;
  std::filesystem::create_directories(elsewhere / "resources");  // a decoy in the current directory
  const std::filesystem::path before = std::filesystem::current_path();
  std::filesystem::current_path(elsewhere.path());
  EXPECT_EQ(setup::resourceDir(), kSource / "resources");
  EXPECT_EQ(setup::planDir(), kSource / "plans");
  EXPECT_EQ(setup::dataDirOrigin(), "the source checkout: " + kSource.string());
  std::filesystem::current_path(before);
}

TEST(DataDirs, TheEnvironmentOverridesAndAMissingFolderIsNamed) {
  TempDir own;
  ScopedEnvironment resources("HIPNAV_RESOURCE_DIR", own.path().string());
  EXPECT_EQ(setup::resourceDir(), own.path());
  ScopedEnvironment missing("HIPNAV_PLAN_DIR", (own / "no-such-folder").string());
  try {
    setup::planDir();
    FAIL() << "a missing HIPNAV_PLAN_DIR was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("HIPNAV_PLAN_DIR=" + (own / "no-such-folder").string() + ": not a folder"),
              std::string::npos) << e.what();
  }
}

TEST(DataDirs, AShippedPlanIsSavedToTheUsersPlansAnyOtherFileInPlace) {
  ScopedEnvironment resources("HIPNAV_RESOURCE_DIR", std::nullopt);
  ScopedEnvironment plans("HIPNAV_PLAN_DIR", std::nullopt);
  ScopedEnvironment data("XDG_DATA_HOME", "/srv/alice/data");
  const std::filesystem::path shipped = kSource / "plans/demo.plan.json";
  EXPECT_TRUE(setup::isShippedData(shipped));
  EXPECT_TRUE(setup::isShippedData(kSource / "resources/models/femur_right_mm.stl"));
  EXPECT_TRUE(setup::isShippedData(kSource / "plans/../plans/demo.plan.json"));
  EXPECT_EQ(setup::userSaveLocation(shipped), "/srv/alice/data/hipnav/plans/demo.plan.json");
  TempDir own;
  EXPECT_FALSE(setup::isShippedData(own / "my.plan.json"));
  EXPECT_EQ(setup::userSaveLocation(own / "my.plan.json"), own / "my.plan.json");
  EXPECT_FALSE(setup::isShippedData(kSource / "plans-of-mine/a.plan.json"));  // a sibling with the same prefix
}

}  // namespace
}  // namespace hipnav
