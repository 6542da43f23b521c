#include "viewer/stats.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace bev::viewer {
namespace {

constexpr int kNum = 14;
constexpr std::uint16_t kInvalid = 1u << kNum;

TEST(CountClassesTest, CountsOnlyVisibleCells) {
  Label label(GridSpec{});  // 39 200 cells
  for (int col = 0; col < 10; ++col) label.at(0, col) = 1u << 0;            // 10 road
  for (int col = 0; col < 5; ++col) label.at(0, col) |= 1u << 4;            // 5 of them car
  for (int col = 0; col < 20; ++col) label.at(1, col) = kInvalid | 1u << 0;  // hidden road
  label.at(2, 0) = kInvalid;
  const ClassStats stats = CountClasses(label, kNum);
  EXPECT_EQ(stats.total_cells, 39200u);
  EXPECT_EQ(stats.visible_cells, 39200u - 21);
  EXPECT_EQ(stats.positive[0], 10u);
  EXPECT_EQ(stats.positive[4], 5u);
  EXPECT_EQ(stats.positive[13], 0u);
  EXPECT_DOUBLE_EQ(stats.ClassFraction(4), 5.0 / 39179);
  EXPECT_DOUBLE_EQ(stats.VisibleFraction(), 39179.0 / 39200);

  ClassStats total;
  total += stats;
  total += stats;
  EXPECT_EQ(total.labels, 2u);
  EXPECT_EQ(total.visible_cells, 2u * 39179);
  EXPECT_EQ(total.positive[0], 20u);
}

TEST(FormatStatsTableTest, OneLinePerClassWithCounts) {
  Label label(GridSpec{2, 1, 1, 2, 2});  // 4 cells
  label.at(0, 0) = 1u << 1;
  label.at(0, 1) = 1u << 1;
  label.at(1, 0) = 1u << 2;  // invalid bit for 2 classes
  const std::vector<std::string> names = {"road", "car"};
  const std::string table = FormatStatsTable(CountClasses(label, 2), names);
  // 2 of 3 visible cells are car: 66.667 %; 1 of 4 cells invalid: 25 %.
  EXPECT_NE(table.find("car"), std::string::npos) << table;
  EXPECT_NE(table.find("66.667%"), std::string::npos) << table;
  EXPECT_NE(table.find("25.000% of all cells"), std::string::npos) << table;
  EXPECT_NE(table.find("75.000% of all cells"), std::string::npos) << table;
}

}  // namespace
}  // namespace bev::viewer
