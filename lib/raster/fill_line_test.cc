#include "raster/fill_line.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <utility>

namespace bev::raster {
namespace {

using Cells = std::set<std::pair<int, int>>;  // (row, col)

Cells SetCells(const Mask& mask) {
  Cells cells;
  for (int r = 0; r < mask.spec().rows; ++r)
    for (int c = 0; c < mask.spec().cols; ++c)
      if (mask.at(r, c)) cells.insert({r, c});
  return cells;
}

// 1 m cells over x, z in [0, 10): centres at k + 0.5.
const GridSpec kGrid{.x_min_m = 0, .z_min_m = 0, .resolution_m = 1, .rows = 10, .cols = 10};

TEST(OrPolylineTest, DiagonalSegmentHandComputed) {
  // From (0.5, 0.5) to (4.5, 4.5), width 1: centres within 0.5 of the
  // diagonal are the diagonal centres themselves ((k + .5, k + .5)); the
  // neighbours (k + 1.5, k + .5) are 1/sqrt(2) = 0.707 away.
  Mask mask(kGrid, 0);
  OrPolyline<std::uint8_t>({{0.5, 0.5}, {4.5, 4.5}}, 1.0, 1, &mask);
  EXPECT_EQ(SetCells(mask), (Cells{{0, 0}, {1, 1}, {2, 2}, {3, 3}, {4, 4}}));
  // Width 1.5 (half 0.75 > 0.707) adds the off-diagonal neighbours between
  // the ends; beyond the ends the nearest point is an end point: (5.5, 4.5)
  // is 1 from (4.5, 4.5), out.
  Mask wide(kGrid, 0);
  OrPolyline<std::uint8_t>({{0.5, 0.5}, {4.5, 4.5}}, 1.5, 1, &wide);
  Cells expected;
  for (int k = 0; k <= 4; ++k) expected.insert({k, k});
  for (int k = 0; k < 4; ++k) {
    expected.insert({k, k + 1});
    expected.insert({k + 1, k});
  }
  EXPECT_EQ(SetCells(wide), expected);
}

TEST(OrPolylineTest, SharpTurnCoversBothLegsAndTheCorner) {
  // Along x at z = 2.5 from x = 1 to 7.2, then sharply back to (1.5, 5.2).
  Mask mask(kGrid, 0);
  OrPolyline<std::uint8_t>({{1.0, 2.5}, {7.2, 2.5}, {1.5, 5.2}}, 0.8, 1, &mask);
  // Independent brute force over centres with the textbook point-segment distance.
  const auto distance = [](double px, double pz, double ax, double az, double bx, double bz) {
    const double vx = bx - ax, vz = bz - az;
    double t = ((px - ax) * vx + (pz - az) * vz) / (vx * vx + vz * vz);
    t = std::max(0.0, std::min(1.0, t));
    return std::hypot(ax + t * vx - px, az + t * vz - pz);
  };
  Cells expected;
  for (int r = 0; r < 10; ++r)
    for (int c = 0; c < 10; ++c) {
      const double x = c + 0.5, z = r + 0.5;
      if (std::min(distance(x, z, 1.0, 2.5, 7.2, 2.5), distance(x, z, 7.2, 2.5, 1.5, 5.2)) <= 0.4)
        expected.insert({r, c});
    }
  EXPECT_EQ(SetCells(mask), expected);
  // By hand: the first leg's row 2 from x 1.5 to 6.5 (the centre (0.5, 2.5) is 0.5 from its start).
  for (int c = 1; c <= 6; ++c) EXPECT_TRUE(mask.at(2, c)) << c;
  EXPECT_FALSE(mask.at(2, 0));
  EXPECT_FALSE(mask.at(2, 8));  // (8.5, 2.5) is 1.3 from the corner
}

TEST(OrPolylineTest, ALineLeavingTheGridIsCutThere) {
  Mask mask(kGrid, 0);
  OrPolyline<std::uint8_t>({{-30.0, 4.5}, {5.5, 4.5}}, 1.0, 1, &mask);
  Cells expected;
  for (int c = 0; c <= 5; ++c) expected.insert({4, c});
  EXPECT_EQ(SetCells(mask), expected);
  Mask far(kGrid, 0);
  OrPolyline<std::uint8_t>({{1e300, 1e300}, {2e300, 1.0}}, 1.0, 1, &far);  // far but finite
  EXPECT_TRUE(SetCells(far).empty());
  OrPolyline<std::uint8_t>({{1.0, NAN}, {2.0, 3.0}}, 1.0, 1, &far);
  EXPECT_TRUE(SetCells(far).empty());
}

TEST(OrPolylineTest, LongStraightLineCountsLengthTimesWidthOverCellArea) {
  // 0.1 m cells, a 40 m line at 17 degrees, 1 m wide: ~ 40 x 1 / 0.01 cells.
  const GridSpec grid{.x_min_m = -25, .z_min_m = -25, .resolution_m = 0.1, .rows = 500, .cols = 500};
  Grid<std::uint64_t> label(grid, 0);
  const double a = 17 * M_PI / 180;
  OrPolyline<std::uint64_t>({{-20 * std::cos(a), -20 * std::sin(a)}, {20 * std::cos(a), 20 * std::sin(a)}},
                            1.0, std::uint64_t{1} << 40, &label);
  long count = 0;
  for (std::size_t i = 0; i < label.size(); ++i) count += label.data()[i] == (std::uint64_t{1} << 40);
  // The rectangle plus two half discs at the ends: 40 x 1 + pi x 0.25 m^2.
  const double expected = (40.0 * 1.0 + M_PI * 0.25) / 0.01;
  EXPECT_NEAR(count, expected, 0.01 * expected);
}

}  // namespace
}  // namespace bev::raster
