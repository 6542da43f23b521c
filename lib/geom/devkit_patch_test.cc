#include "geom/devkit_patch.h"

#include <gtest/gtest.h>

#include <cmath>

namespace bev::geom {
namespace {

const double kHalf = std::sqrt(0.5);

TEST(BevfusionPatchTest, ExactNinetyDegreeMountHandComputed) {
  // Ego at (600, 1200) without rotation; the LiDAR turned +90 degrees about z,
  // 0.5 m ahead: lidar2global's translation is (600.5, 1200) exactly in
  // float32, its x axis points along world y, so the heading is 90 degrees.
  const DevkitPatch patch =
      BevfusionPatch({{1, 0, 0, 0}, {600, 1200, 0}}, {{kHalf, 0, 0, kHalf}, {0.5, 0, 1.75}}, 100, 200);
  EXPECT_EQ(patch.center_x, 600.5);
  EXPECT_EQ(patch.center_y, 1200.0);
  EXPECT_EQ(patch.angle_deg, 90.0);
}

TEST(BevfusionPatchTest, GenericHeadingAndFloat32Translation) {
  // Ego yawed by 30 degrees, LiDAR at (1, 0) in the ego frame: the centre is
  // ego + R(30) (1, 0) rounded to float32 (ulp 6.1e-5 m at 1e3 m).
  const double yaw = 30 * M_PI / 180;
  const DevkitPatch patch = BevfusionPatch({{std::cos(yaw / 2), 0, 0, std::sin(yaw / 2)}, {1000.123, -2000.456, 0}},
                                           {{1, 0, 0, 0}, {1, 0, 0}}, 100, 200);
  EXPECT_NEAR(patch.center_x, 1000.123 + std::cos(yaw), 1.2e-4);
  EXPECT_NEAR(patch.center_y, -2000.456 + std::sin(yaw), 2.5e-4);
  EXPECT_EQ(patch.center_x, static_cast<double>(static_cast<float>(patch.center_x)));
  EXPECT_NEAR(patch.angle_deg, 30.0, 1e-5);
}

DevkitPatch Origin() { return {.center_x = 0, .center_y = 0, .angle_deg = 0, .size_m = 100, .canvas_px = 200}; }

Polygon2 Rect(double x0, double y0, double x1, double y1) { return {{{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}, {}}; }

// Bounding box of a set of rings.
std::array<double, 4> Bounds(const std::vector<Ring>& rings) {
  std::array<double, 4> b{1e9, 1e9, -1e9, -1e9};
  for (const Ring& r : rings)
    for (const Point2& p : r) {
      b[0] = std::min(b[0], p.x());
      b[1] = std::min(b[1], p.y());
      b[2] = std::max(b[2], p.x());
      b[3] = std::max(b[3], p.y());
    }
  return b;
}

TEST(DevkitMapLayerTest, CanvasIsTwiceTheLocalCoordinatePlusFifty) {
  // u = 2 (x + 50), v = 2 (y + 50); a rectangle across the patch edge x = 50
  // is cut there (u = 200); one wholly outside is not visited.
  const DevkitMapLayer layer = DevkitMapLayer::Polygons(
      {Rect(10, -20, 20, -10), Rect(40, 0, 70, 5), Rect(60, 60, 70, 70)}, /*keep_invalid=*/false);
  std::vector<std::array<double, 4>> seen;
  EXPECT_EQ(layer.ForEachPolygon(Origin(), [&](const DevkitMapLayer::CanvasPolygons& p) {
    EXPECT_TRUE(p.holes.empty());
    seen.push_back(Bounds(p.exteriors));
  }), 0);
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_EQ(seen[0], (std::array<double, 4>{120, 60, 140, 80}));
  EXPECT_EQ(seen[1], (std::array<double, 4>{180, 100, 200, 110}));
}

TEST(DevkitMapLayerTest, RotatedPatchMapsWorldIntoTheHeadingFrame) {
  // Heading 90 degrees at (100, 200): a world point 10 m along +y (the
  // heading) is local (10, 0), u = 120; 10 m along -x is local (0, 10), v = 120.
  DevkitPatch patch = Origin();
  patch.center_x = 100;
  patch.center_y = 200;
  patch.angle_deg = 90;
  const DevkitMapLayer layer = DevkitMapLayer::Polygons({Rect(89, 209, 91, 211)}, false);
  int visits = 0;
  layer.ForEachPolygon(patch, [&](const DevkitMapLayer::CanvasPolygons& p) {
    ++visits;
    // World x in [89, 91], y in [209, 211] -> local x = y - 200 in [9, 11],
    // local y = 100 - x in [9, 11].
    const auto b = Bounds(p.exteriors);
    EXPECT_NEAR(b[0], 118, 1e-9);
    EXPECT_NEAR(b[1], 118, 1e-9);
    EXPECT_NEAR(b[2], 122, 1e-9);
    EXPECT_NEAR(b[3], 122, 1e-9);
  });
  EXPECT_EQ(visits, 1);
}

TEST(DevkitMapLayerTest, InvalidPolygonsOnlyWhereKept) {
  // A ring touching itself at (5, 5): invalid for GEOS, but GEOS can still
  // intersect it. drivable_area keeps it, other layers drop it.
  const Polygon2 self_touching{{{0, 0}, {10, 0}, {5, 5}, {10, 10}, {0, 10}, {5, 5}}, {}};
  int kept = 0, dropped = 0;
  DevkitMapLayer::Polygons({self_touching}, true).ForEachPolygon(Origin(), [&](const auto&) { ++kept; });
  DevkitMapLayer::Polygons({self_touching}, false).ForEachPolygon(Origin(), [&](const auto&) { ++dropped; });
  EXPECT_EQ(kept, 1);
  EXPECT_EQ(dropped, 0);
}

TEST(DevkitMapLayerTest, LineLeavingAndReenteringGivesTwoParts) {
  // Up from y = 40 to 70 (out at y = 50), across, back down to 40: two parts,
  // each from the edge v = 200 down to v = 180. A one-node line is left out.
  const DevkitMapLayer layer =
      DevkitMapLayer::Lines({{{-30, 40}, {-30, 70}, {30, 70}, {30, 40}}, {{0, 0}}});
  EXPECT_EQ(layer.size(), 1);
  std::vector<std::vector<Point2>> parts;
  layer.ForEachLinePart(Origin(), [&](const std::vector<Point2>& part) { parts.push_back(part); });
  ASSERT_EQ(parts.size(), 2u);
  for (const auto& part : parts) {
    ASSERT_EQ(part.size(), 2u);
    const double v_lo = std::min(part[0].y(), part[1].y()), v_hi = std::max(part[0].y(), part[1].y());
    EXPECT_EQ(v_lo, 180);
    EXPECT_EQ(v_hi, 200);
  }
  EXPECT_NE(parts[0][0].x(), parts[1][0].x());
}

}  // namespace
}  // namespace bev::geom
