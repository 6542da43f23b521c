#include "geom/polyline.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace bev::geom {
namespace {

const Rect kView{0, 0, 10, 5};

void ExpectPoints(const std::vector<Point2>& got, const std::vector<Point2>& want, double tol = 1e-12) {
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_NEAR(got[i].x(), want[i].x(), tol) << "point " << i;
    EXPECT_NEAR(got[i].y(), want[i].y(), tol) << "point " << i;
  }
}

TEST(ClipPolylineTest, ALineCrossingTheEdgeIsCutExactlyAtTheEdge) {
  // (2, 1) -> (14, 4): slope 1/4, so it meets x = 10 at y = 1 + 8/4 = 3.
  const std::vector<Point2> line = {{2, 1}, {14, 4}};
  const auto parts = ClipPolylineToRect(line, false, kView);
  ASSERT_EQ(parts.size(), 1u);
  EXPECT_FALSE(parts[0].closed);
  ExpectPoints(parts[0].points, {{2, 1}, {10, 3}});
  EXPECT_EQ(parts[0].points[1].x(), 10.0) << "the cut coordinate is the edge's, bit for bit";
}

TEST(ClipPolylineTest, LeavingAndReEnteringGivesTwoParts) {
  // Up through y = 5 and back down: (1,1) -> (5,8) meets y = 5 at x = 1 + 4 * 4/7;
  // (5,8) -> (9,1) meets it at x = 5 + 4 * 3/7.
  const std::vector<Point2> line = {{1, 1}, {5, 8}, {9, 1}};
  const auto parts = ClipPolylineToRect(line, false, kView);
  ASSERT_EQ(parts.size(), 2u);
  ExpectPoints(parts[0].points, {{1, 1}, {1 + 16.0 / 7, 5}});
  ExpectPoints(parts[1].points, {{5 + 12.0 / 7, 5}, {9, 1}});
  EXPECT_EQ(parts[0].points[1].y(), 5.0);
  EXPECT_EQ(parts[1].points[0].y(), 5.0);
}

TEST(ClipPolylineTest, VerticesInsideAreKeptAndOutsideRunsDropped) {
  // Inside, out through x = 0, along outside, back in through y = 0.
  const std::vector<Point2> line = {{3, 2}, {1, 2}, {-4, 2}, {-4, -3}, {6, -3}, {6, 2}, {8, 2}};
  const auto parts = ClipPolylineToRect(line, false, kView);
  ASSERT_EQ(parts.size(), 2u);
  ExpectPoints(parts[0].points, {{3, 2}, {1, 2}, {0, 2}});
  ExpectPoints(parts[1].points, {{6, 0}, {6, 2}, {8, 2}});
}

TEST(ClipPolylineTest, ARingInsideStaysClosedAndACutRingJoinsAcrossItsStart) {
  const std::vector<Point2> inside = {{1, 1}, {3, 1}, {3, 2}, {1, 2}};
  auto parts = ClipPolylineToRect(inside, true, kView);
  ASSERT_EQ(parts.size(), 1u);
  EXPECT_TRUE(parts[0].closed);
  ExpectPoints(parts[0].points, inside);
  // A square over x = 10 whose first vertex is inside: one open part from
  // the re-entry round through vertex 0 to the exit.
  const std::vector<Point2> cut = {{8, 1}, {12, 1}, {12, 3}, {8, 3}};
  parts = ClipPolylineToRect(cut, true, kView);
  ASSERT_EQ(parts.size(), 1u);
  EXPECT_FALSE(parts[0].closed);
  ExpectPoints(parts[0].points, {{10, 3}, {8, 3}, {8, 1}, {10, 1}});
  // Its first vertex outside: the same part, no join needed.
  const std::vector<Point2> cut2 = {{12, 1}, {12, 3}, {8, 3}, {8, 1}};
  parts = ClipPolylineToRect(cut2, true, kView);
  ASSERT_EQ(parts.size(), 1u);
  ExpectPoints(parts[0].points, {{10, 3}, {8, 3}, {8, 1}, {10, 1}});
}

TEST(ClipPolylineTest, OutsideOrTouchingAtAPointGivesNothing) {
  const std::vector<Point2> outside = {{11, 1}, {15, 4}};
  EXPECT_TRUE(ClipPolylineToRect(outside, false, kView).empty());
  const std::vector<Point2> touch = {{8, 7}, {12, 3}};  // through the corner (10, 5)
  EXPECT_TRUE(ClipPolylineToRect(touch, false, kView).empty());
  const std::vector<Point2> bad = {{1, 1}, {NAN, 2}};
  EXPECT_TRUE(ClipPolylineToRect(bad, false, kView).empty());
}

TEST(ResamplePolylineTest, EqualSpacingKeepsTheEnds) {
  // An L of length 3 + 4 = 7 in 8 points: one every metre, round the corner.
  const auto points = ResamplePolyline({{{0, 0}, {3, 0}, {3, 4}}, false}, 8);
  ExpectPoints(points, {{0, 0}, {1, 0}, {2, 0}, {3, 0}, {3, 1}, {3, 2}, {3, 3}, {3, 4}});
  // Off the vertices: 5 points along a 2 m + 1 m line: every 0.75 m.
  const auto odd = ResamplePolyline({{{0, 0}, {2, 0}, {2, 1}}, false}, 5);
  ExpectPoints(odd, {{0, 0}, {0.75, 0}, {1.5, 0}, {2, 0.25}, {2, 1}});
  // A closed unit square walked back to its start.
  const auto ring = ResamplePolyline({{{0, 0}, {1, 0}, {1, 1}, {0, 1}}, true}, 9);
  ExpectPoints(ring, {{0, 0}, {0.5, 0}, {1, 0}, {1, 0.5}, {1, 1}, {0.5, 1}, {0, 1}, {0, 0.5}, {0, 0}});
}

TEST(UnionOutlinesTest, OverlapsMergeAndDisjointPolygonsStayApart) {
  const auto rect = [](double x0, double y0, double x1, double y1) {
    return Polygon2{{{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}, {}};
  };
  Polygon2 holed = rect(10, 0, 14, 4);
  holed.holes.push_back({{11, 1}, {13, 1}, {13, 3}, {11, 3}});
  const std::vector<Polygon2> polygons = {rect(0, 0, 2, 2), rect(5, 5, 6, 6), rect(1, 0, 3, 2), holed};
  const auto outlines = UnionOutlines(polygons);
  ASSERT_EQ(outlines.size(), 3u);
  // Identify the parts by their members; perimeters by hand.
  int seen = 0;
  for (const UnionOutline& o : outlines) {
    double perimeter = 0;
    for (const Ring& r : o.rings) perimeter += PolylineLength({r, true});
    if (o.members == std::vector<int>{0, 2}) {
      EXPECT_EQ(o.rings.size(), 1u);
      EXPECT_NEAR(perimeter, 10.0, 1e-12);  // [0, 3] x [0, 2]
      seen |= 1;
    } else if (o.members == std::vector<int>{1}) {
      EXPECT_NEAR(perimeter, 4.0, 1e-12);
      seen |= 2;
    } else if (o.members == std::vector<int>{3}) {
      EXPECT_EQ(o.rings.size(), 2u);  // exterior and hole
      EXPECT_NEAR(perimeter, 16.0 + 8.0, 1e-12);
      seen |= 4;
    }
  }
  EXPECT_EQ(seen, 7);
}

}  // namespace
}  // namespace bev::geom
