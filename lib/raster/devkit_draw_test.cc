#include "raster/devkit_draw.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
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

Cells Square(int lo, int hi) {  // rows and columns lo..hi inclusive
  Cells cells;
  for (int r = lo; r <= hi; ++r)
    for (int c = lo; c <= hi; ++c) cells.insert({r, c});
  return cells;
}

const GridSpec kCanvas{.x_min_m = 0, .z_min_m = 0, .resolution_m = 1, .rows = 12, .cols = 12};

geom::Ring Closed(geom::Ring ring) {
  ring.push_back(ring.front());  // GEOS gives rings closed
  return ring;
}

TEST(FillPolygonsDevkitTest, TiesRoundHalfToEven) {
  // 1.5 -> 2 and 4.5 -> 4 (half to even, not half up): the rounded square is
  // (2, 2)-(4, 4), and fillPoly sets its boundary pixels too: 3 x 3.
  Mask mask(kCanvas, 0);
  FillPolygonsDevkit({Closed({{1.5, 1.5}, {4.5, 1.5}, {4.5, 4.5}, {1.5, 4.5}})}, {}, &mask);
  EXPECT_EQ(SetCells(mask), Square(2, 4));
  // 2.5 -> 2 and 5.5 -> 6: 5 x 5.
  Mask other(kCanvas, 0);
  FillPolygonsDevkit({Closed({{2.5, 2.5}, {5.5, 2.5}, {5.5, 5.5}, {2.5, 5.5}})}, {}, &other);
  EXPECT_EQ(SetCells(other), Square(2, 6));
}

TEST(FillPolygonsDevkitTest, HolesClearWhatIsUnderThem) {
  // Exterior 0..9 (100 pixels), hole 3..6 cleared (16), and a pixel an
  // earlier call set inside the hole is cleared too.
  Mask mask(kCanvas, 0);
  mask.at(4, 4) = 1;
  mask.at(11, 11) = 1;
  FillPolygonsDevkit({Closed({{0, 0}, {9, 0}, {9, 9}, {0, 9}})}, {Closed({{3, 3}, {6, 3}, {6, 6}, {3, 6}})}, &mask);
  Cells expected = Square(0, 9);
  for (const auto& cell : Square(3, 6)) expected.erase(cell);
  expected.insert({11, 11});
  EXPECT_EQ(SetCells(mask), expected);
}

TEST(FillPolygonsDevkitTest, ColumnIsXRowIsY) {
  // A rectangle wide in x: 6 columns, 2 rows.
  Mask mask(kCanvas, 0);
  FillPolygonsDevkit({Closed({{1, 7}, {6, 7}, {6, 8}, {1, 8}})}, {}, &mask);
  Cells expected;
  for (int r = 7; r <= 8; ++r)
    for (int c = 1; c <= 6; ++c) expected.insert({r, c});
  EXPECT_EQ(SetCells(mask), expected);
}

TEST(DrawPolylineDevkitTest, TruncatesTowardZeroThenDrawsTwoPixelsThick) {
  // (1.9, 5.7) -> (1, 5) and (8.99, 5.2) -> (8, 5): the same pixels as OpenCV's
  // own 2-pixel line between the truncated points, and not the rounded ones.
  Mask mask(kCanvas, 0);
  DrawPolylineDevkit({{1.9, 5.7}, {8.99, 5.2}}, &mask);
  Mask expected(kCanvas, 0);
  cv::Mat image(kCanvas.rows, kCanvas.cols, CV_8UC1, expected.data());
  cv::polylines(image, std::vector<std::vector<cv::Point>>{{{1, 5}, {8, 5}}}, false, cv::Scalar(1), 2);
  EXPECT_EQ(SetCells(mask), SetCells(expected));
  // Rounding instead ((2, 6) -> (9, 5)) would draw other pixels.
  Mask rounded(kCanvas, 0);
  cv::Mat rounded_image(kCanvas.rows, kCanvas.cols, CV_8UC1, rounded.data());
  cv::polylines(rounded_image, std::vector<std::vector<cv::Point>>{{{2, 6}, {9, 5}}}, false, cv::Scalar(1), 2);
  EXPECT_NE(SetCells(mask), SetCells(rounded));
  // OpenCV's thickness 2 is a radius-1 brush: the row either side of row 5 too.
  EXPECT_TRUE(mask.at(4, 4) && mask.at(5, 4) && mask.at(6, 4));
  EXPECT_FALSE(mask.at(3, 4) || mask.at(7, 4));
}

}  // namespace
}  // namespace bev::raster
