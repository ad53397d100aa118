// The user's folders follow the XDG base directory rules, never the current directory.
#include <gtest/gtest.h>

#include "base/user_dirs.h"
#include "support/scoped_environment.h"

namespace hipnav {
namespace {

using testing::ScopedEnvironment;

TEST(UserDirs, TheXdgVariablesNameTheFolders) {
  ScopedEnvironment data("XDG_DATA_HOME", "/srv/alice/data");
  ScopedEnvironment cache("XDG_CACHE_HOME", "/srv/alice/cache");
  EXPECT_EQ(user_dirs::data(), "/srv/alice/data/hipnav");
  EXPECT_EQ(user_dirs::cache(), "/srv/alice/cache/hipnav");
  EXPECT_EQ(user_dirs::plans(), "/srv/alice/data/hipnav/plans");
  EXPECT_EQ(user_dirs::recordings(), "/srv/alice/data/hipnav/recordings");
  EXPECT_EQ(user_dirs::studies(), "/srv/alice/data/hipnav/studies");
}

TEST(UserDirs, UnsetEmptyOrRelativeVariablesFallBackToTheHomeFolder) {
  ScopedEnvironment home("HOME", "/home/bob");
  {
    ScopedEnvironment data("XDG_DATA_HOME", std::nullopt);
    ScopedEnvironment cache("XDG_CACHE_HOME", "");
    EXPECT_EQ(user_dirs::data(), "/home/bob/.local/share/hipnav");
    EXPECT_EQ(user_dirs::cache(), "/home/bob/.cache/hipnav");
  }
  ScopedEnvironment relative("XDG_DATA_HOME", "data");  // the specification: relative paths are invalid, ignored
  EXPECT_EQ(user_dirs::data(), "/home/bob/.local/share/hipnav");
}

TEST(UserDirs, WithoutAHomeFolderTheTemporaryFolderNotTheCurrentOne) {
  ScopedEnvironment home("HOME", std::nullopt);
  ScopedEnvironment data("XDG_DATA_HOME", std::nullopt);
  EXPECT_TRUE(user_dirs::data().is_absolute());
  EXPECT_EQ(user_dirs::data(), std::filesystem::temp_directory_path() / ".local/share/hipnav");
}

}  // namespace
}  // namespace hipnav
