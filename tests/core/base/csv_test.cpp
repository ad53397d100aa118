// CSV cells: quoting, trimming only outside quotes, and the writer's quoting read back unchanged.
#include "base/csv.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "base/error.h"

namespace hipnav {
namespace {

using ::testing::ElementsAre;

TEST(Csv, SplitsQuotedCellsAndTrimsOnlyOutsideQuotes) {
  EXPECT_THAT(splitCsvLine(" a , b ,c", "f.csv:1"), ElementsAre("a", "b", "c"));
  EXPECT_THAT(splitCsvLine("\" a \",\"x,y\",\"say \"\"hi\"\"\",", "f.csv:1"), ElementsAre(" a ", "x,y", "say \"hi\"", ""));
  EXPECT_THAT(splitCsvLine("  \"q\"  ,", "f.csv:1"), ElementsAre("q", ""));
  EXPECT_THROW(splitCsvLine("\"open", "f.csv:1"), FormatError);
}

TEST(Csv, WritesCellsThatReadBackTheSame) {
  for (const std::string& text : {std::string("plain"), std::string(""), std::string("a,b"), std::string("say \"hi\""),
                                  std::string(" padded "), std::string("#not a comment"), std::string("tab\t")}) {
    const auto cells = splitCsvLine(csvCell(text) + "," + csvCell(text), "f.csv:1");
    ASSERT_EQ(cells.size(), 2u) << text;
    EXPECT_EQ(cells[0], text);
  }
  EXPECT_EQ(csvCell("plain"), "plain");
  EXPECT_EQ(csvCell("#1"), "\"#1\"");
}

}  // namespace
}  // namespace hipnav
