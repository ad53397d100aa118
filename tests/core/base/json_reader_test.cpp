// JSON field access: messages name the file and the dotted field path.
#include "base/json_reader.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "base/error.h"
#include "base/log.h"
#include "support/temp_dir.h"

namespace hipnav {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

TEST(JsonObjectReader, ReadsTypedFieldsAndTracksUnreadKeys) {
  const nlohmann::json j = {{"a", 1.5}, {"n", 3}, {"s", "x"}, {"v", {1, 2, 3}}, {"o", {{"k", 2}}}, {"typo", 0}};
  const JsonObjectReader r(j, "f.json");
  EXPECT_EQ(r.number("a"), 1.5);
  EXPECT_EQ(r.number("missing", 7.0), 7.0);
  EXPECT_EQ(r.integer("n"), 3);
  EXPECT_EQ(r.string("s"), "x");
  EXPECT_EQ(r.vector3("v"), Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(r.object("o").number("k"), 2);
  EXPECT_THAT(r.unreadKeys(), ElementsAre("typo"));
}

TEST(JsonObjectReader, ErrorsNameTheFieldPath) {
  const nlohmann::json j = {{"outer", {{"inner", {1, "two", 3}}}}};
  const JsonObjectReader r(j, "f.json");
  try {
    r.object("outer").vector3("inner");
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_EQ(e.field(), "outer.inner[1]");
    EXPECT_EQ(std::string(e.what()), "f.json: outer.inner[1]: expected a number, got string");
  }
  EXPECT_THROW(r.number("nothing"), FormatError);
  EXPECT_THROW(r.integer("outer"), FormatError);
}

TEST(ReadJsonFile, ReportsUnreadableAndInvalidFiles) {
  hipnav::testing::TempDir dir;
  EXPECT_THROW(readJsonFile(dir / "none.json"), FileError);
  hipnav::testing::writeFile(dir / "bad.json", "{\"a\": }");
  try {
    readJsonFile(dir / "bad.json");
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_THAT(e.what(), HasSubstr("line 1, column 7"));
    EXPECT_THAT(e.what(), ::testing::Not(HasSubstr("[json.exception")));
  }
}

TEST(ParseJsonText, RefusesAKeyGivenTwiceInOneObject) {
  // nlohmann alone would keep the last value silently.
  try {
    parseJsonText("{\"plan\": {\"entry\": 1, \"entry\": 2}}", "p.json");
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_THAT(e.what(), HasSubstr("p.json: entry: this key is given twice"));
  }
  // The same key in sibling objects is fine.
  EXPECT_EQ(parseJsonText("[{\"a\": 1}, {\"a\": 2}, {\"b\": {\"a\": 3}}]", "p.json").size(), 3u);
}

TEST(WriteJsonFile, WritesAtomicallyAndRoundTrips) {
  hipnav::testing::TempDir dir;
  const nlohmann::json j = {{"x", 0.1}, {"y", 1e-300}, {"z", 123456789.123456789}};
  writeJsonFile(dir / "out.json", j);
  EXPECT_EQ(readJsonFile(dir / "out.json"), j);
  EXPECT_FALSE(std::filesystem::exists(dir / "out.json.tmp"));
  writeJsonFile(dir / "out.json.d/inner.json", j);  // a missing folder is made on the way
  EXPECT_EQ(readJsonFile(dir / "out.json.d/inner.json"), j);
  EXPECT_THROW(writeJsonFile(dir / "out.json/inner.json", j), FileError);  // below a file
}

TEST(Log, SinkReceivesMessagesAtOrAboveTheMinimumLevel) {
  std::vector<std::string> seen;
  log::setSink([&](log::Level level, std::string_view message) {
    seen.push_back(std::string(log::levelName(level)) + ":" + std::string(message));
  });
  log::setMinimumLevel(log::Level::warning);
  log::info("hidden");
  log::warning("shown");
  log::error("also shown");
  log::setMinimumLevel(log::Level::info);
  log::setSink(nullptr);
  EXPECT_THAT(seen, ElementsAre("warning:shown", "error:also shown"));
}

}  // namespace
}  // namespace hipnav
