// Whole-file writes: atomic, into folders made on the way, with errors that name the file or folder.
#include <gtest/gtest.h>

#include "base/error.h"
#include "base/file_io.h"
#include "support/temp_dir.h"

namespace hipnav {
namespace {

TEST(FileIo, AnOutputFileInAFolderNotYetMadeIsWritten) {
  testing::TempDir dir;
  const std::filesystem::path file = dir / "study/2026/study.csv";
  writeFileAtomically(file, "trial,study\n");
  EXPECT_EQ(readFileContent(file), "trial,study\n");
  EXPECT_FALSE(std::filesystem::exists(file.string() + ".tmp"));
}

TEST(FileIo, AFolderThatIsAFileIsNamed) {
  testing::TempDir dir;
  writeFileAtomically(dir / "plain", "x");
  try {
    writeFileAtomically(dir / "plain/inside.csv", "y");
    FAIL() << "wrote below a file";
  } catch (const FileError& e) {
    EXPECT_EQ(e.file(), (dir / "plain").string());
  }
}

}  // namespace
}  // namespace hipnav
