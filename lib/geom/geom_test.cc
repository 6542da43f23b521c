#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <thread>
#include <vector>

#include "geom/bev_frame.h"
#include "geom/polygon_index.h"

namespace bev::geom {
namespace {

double RingArea(const Ring& ring) {
  double twice = 0;
  for (std::size_t i = 0; i < ring.size(); ++i) {
    const Point2& a = ring[i];
    const Point2& b = ring[(i + 1) % ring.size()];
    twice += a.x() * b.y() - b.x() * a.y();
  }
  return std::abs(twice) / 2;
}

double Area(const std::vector<Polygon2>& parts) {
  double area = 0;
  for (const Polygon2& p : parts) {
    area += RingArea(p.exterior);
    for (const Ring& h : p.holes) area -= RingArea(h);
  }
  return area;
}

Rigid3 Pose(const Eigen::Matrix3d& world_from_camera_rotation, const Eigen::Vector3d& t) {
  Rigid3 pose = Rigid3::Identity();
  pose.linear() = world_from_camera_rotation;
  pose.translation() = t;
  return pose;
}

// A camera looking along world +x: camera x (right) = world -y, camera y
// (down) = world -z, camera z (forward) = world +x.
Eigen::Matrix3d LookingAlongWorldX() {
  Eigen::Matrix3d r;
  r.col(0) = Eigen::Vector3d(0, -1, 0);
  r.col(1) = Eigen::Vector3d(0, 0, -1);
  r.col(2) = Eigen::Vector3d(1, 0, 0);
  return r;
}

TEST(BevFrameTest, AffineMapsCameraBevToWorldForLevelCamera) {
  const Rigid3 world_from_camera = Pose(LookingAlongWorldX(), {10, 20, 1.5});
  const Affine2 world_from_bev = WorldFromBevAffine(world_from_camera);
  // 2 m right and 5 m ahead: 5 m along +x, 2 m toward -y.
  const Point2 w = world_from_bev(Point2(2, 5));
  EXPECT_NEAR(w.x(), 15.0, 1e-12);
  EXPECT_NEAR(w.y(), 18.0, 1e-12);
  const Point2 back = BevFromWorldAffine(world_from_camera)(w);
  EXPECT_NEAR(back.x(), 2.0, 1e-12);
  EXPECT_NEAR(back.y(), 5.0, 1e-12);
}

TEST(BevFrameTest, AffineKeepsPitchLikeTheReference) {
  // Pitched down by theta about camera x: forward gains a -z component, so the
  // projected forward step on the ground shrinks to cos(theta).
  const double theta = 0.1;
  const Eigen::Matrix3d pitch =
      Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Rigid3 world_from_camera = Pose(LookingAlongWorldX() * pitch, {0, 0, 1.5});
  const Point2 w = WorldFromBevAffine(world_from_camera)(Point2(0, 10));
  EXPECT_NEAR(w.x(), 10 * std::cos(theta), 1e-12);
  EXPECT_NEAR(w.y(), 0.0, 1e-12);
}

TEST(BevFrameTest, AffineForCameraLookingAlongWorldY) {
  const Eigen::Matrix3d yaw90 =
      Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Rigid3 world_from_camera = Pose(yaw90 * LookingAlongWorldX(), {10, 20, 1.5});
  // Looking along +y, right is +x.
  const Point2 w = WorldFromBevAffine(world_from_camera)(Point2(2, 5));
  EXPECT_NEAR(w.x(), 12.0, 1e-12);
  EXPECT_NEAR(w.y(), 25.0, 1e-12);
}

TEST(BevFrameTest, RotatedBoxFootprintCorners) {
  const Eigen::Matrix3d yaw30 =
      Eigen::AngleAxisd(std::numbers::pi / 6, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const auto corners = BoxFootprint({1, 2, 0.5}, yaw30, /*length=*/4, /*width=*/2, /*height=*/1);
  // centre + R * (+-2, +-1), cos 30 = 0.8660254037844386, sin 30 = 0.5.
  const double c = 0.8660254037844386, s = 0.5;
  const double expected[4][2] = {{1 + 2 * c - 1 * s, 2 + 2 * s + 1 * c},
                                 {1 + 2 * c + 1 * s, 2 + 2 * s - 1 * c},
                                 {1 - 2 * c + 1 * s, 2 - 2 * s - 1 * c},
                                 {1 - 2 * c - 1 * s, 2 - 2 * s + 1 * c}};
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(corners[i].x(), expected[i][0], 1e-12) << i;
    EXPECT_NEAR(corners[i].y(), expected[i][1], 1e-12) << i;
  }
  const auto top = BoxFaceCorners({1, 2, 0.5}, yaw30, 4, 2, 1, BoxFace::kTop);
  const auto bottom = BoxFaceCorners({1, 2, 0.5}, yaw30, 4, 2, 1, BoxFace::kBottom);
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(top[i].z(), 1.0, 1e-12);
    EXPECT_NEAR(bottom[i].z(), 0.0, 1e-12);
  }
}

const Polygon2 kL = {{{0, 0}, {4, 0}, {4, 1}, {1, 1}, {1, 3}, {0, 3}}, {}};
const Polygon2 kU = {{{0, 0}, {3, 0}, {3, 3}, {2, 3}, {2, 1}, {1, 1}, {1, 3}, {0, 3}}, {}};
const Polygon2 kHoled = {{{0, 0}, {4, 0}, {4, 4}, {0, 4}}, {{{1, 1}, {3, 1}, {3, 3}, {1, 3}}}};

TEST(ClipTest, LShapeClippedToRectangleHasAnalyticArea) {
  // Inside [0.5, 5] x [-1, 2]: the foot [0.5, 4] x [0, 1] plus [0.5, 1] x [1, 2].
  const auto parts = ClipPolygonToRect(kL, 0.5, -1, 5, 2);
  ASSERT_EQ(parts.size(), 1u);
  EXPECT_NEAR(Area(parts), 3.5 + 0.5, 1e-12);
}

TEST(ClipTest, UShapeCutAcrossBothArmsGivesTwoParts) {
  const auto parts = ClipPolygonToRect(kU, -1, 2, 4, 4);
  ASSERT_EQ(parts.size(), 2u);
  EXPECT_NEAR(RingArea(parts[0].exterior), 1.0, 1e-12);
  EXPECT_NEAR(RingArea(parts[1].exterior), 1.0, 1e-12);
}

TEST(ClipTest, HoleSurvivesWhenInsideTheWindowAndIsCutOtherwise) {
  const auto whole = ClipPolygonToRect(kHoled, -1, -1, 5, 5);
  ASSERT_EQ(whole.size(), 1u);
  EXPECT_EQ(whole[0].holes.size(), 1u);
  EXPECT_NEAR(Area(whole), 16 - 4, 1e-12);
  const auto half = ClipPolygonToRect(kHoled, 0, 0, 2, 4);
  EXPECT_NEAR(Area(half), 8 - 2, 1e-12);
}

TEST(ClipTest, RotatedQuadWindow) {
  // A diamond |x - 2| + |y - 2| <= 2 inside the 4 x 4 square: area 8.
  const Polygon2 square = {{{0, 0}, {4, 0}, {4, 4}, {0, 4}}, {}};
  const auto parts =
      ClipPolygonToQuad(square, Quad{Point2(2, 0), Point2(4, 2), Point2(2, 4), Point2(0, 2)});
  EXPECT_NEAR(Area(parts), 8.0, 1e-12);
}

TEST(ClipTest, WindowThatOnlyTouchesGivesNothing) {
  // The window shares the edge x = 4 with the L: a line, no area.
  EXPECT_TRUE(ClipPolygonToRect(kL, 4, 0, 6, 1).empty());
}

TEST(ClipTest, InvalidPolygonClipsToNothing) {
  const Polygon2 bowtie = {{{0, 0}, {2, 2}, {2, 0}, {0, 2}}, {}};
  EXPECT_TRUE(ClipPolygonToRect(bowtie, -1, -1, 3, 3).empty());
}

std::vector<IndexedPolygon> SomePolygons() {
  auto shifted = [](const Polygon2& p, double dx) {
    Polygon2 out = p;
    for (Point2& v : out.exterior) v.x() += dx;
    for (Ring& h : out.holes)
      for (Point2& v : h) v.x() += dx;
    return out;
  };
  const Polygon2 bowtie = {{{0, 0}, {2, 2}, {2, 0}, {0, 2}}, {}};
  return {
      {kL, 0, true},                      // id 0
      {shifted(kU, 10), 0, true},         // id 1, far right
      {bowtie, 0, true},                  // id 2, GEOS rejects it
      {shifted(kHoled, 1), 0, false},     // id 3, the reader rejected it
      {shifted(kHoled, 0.5), 1, true},    // id 4, another class
      {{{{0, 0}, {1, 0}}, {}}, 0, true},  // id 5, degenerate: 2 vertices
  };
}

TEST(PolygonIndexTest, QueryReturnsEnvelopeHitsAndCountsInvalidOnes) {
  const auto polygons = SomePolygons();
  const PolygonIndex index(polygons);
  EXPECT_EQ(index.num_invalid(), 3);
  EXPECT_FALSE(index.valid(2));
  EXPECT_FALSE(index.valid(3));
  EXPECT_FALSE(index.valid(5));
  const Quad near_origin = {Point2(3, -1), Point2(3, 2), Point2(-1, 2), Point2(-1, -1)};
  const PolygonQuery q0 = index.Query(0, near_origin);
  EXPECT_EQ(q0.ids, std::vector<int>{0});
  EXPECT_EQ(q0.num_invalid, 3);  // bowtie, the flagged square and the sliver
  const PolygonQuery q1 = index.Query(1, near_origin);
  EXPECT_EQ(q1.ids, std::vector<int>{4});
  EXPECT_EQ(q1.num_invalid, 0);
  const Quad far_right = {Point2(14, 0), Point2(14, 4), Point2(9, 4), Point2(9, 0)};
  EXPECT_EQ(index.Query(0, far_right).ids, std::vector<int>{1});
  EXPECT_TRUE(index.Query(7, far_right).ids.empty());
  EXPECT_NEAR(Area(index.ClipToQuad(0, near_origin)), 3 + 1 * 1,
              1e-12);  // foot [0,3]x[0,1] + [0,1]x[1,2]
}

TEST(PolygonIndexTest, ConcurrentQueriesAgreeWithSerialOnes) {
  std::vector<IndexedPolygon> polygons;
  for (int i = 0; i < 300; ++i) {
    const double x = (i % 20) * 3.0, y = (i / 20) * 3.0;
    polygons.push_back(
        {{{{x, y}, {x + 2.5, y}, {x + 2.5, y + 2.5}, {x, y + 2.5}}, {}}, i % 3, true});
  }
  const PolygonIndex index(polygons);
  auto work = [&index](int seed) {
    double total = 0;
    for (int k = 0; k < 200; ++k) {
      const double x = (seed * 7 + k * 3) % 50, y = (seed * 5 + k) % 40;
      const Quad window = {Point2(x + 6, y), Point2(x + 6, y + 5), Point2(x, y + 5), Point2(x, y)};
      for (int c = 0; c < 3; ++c)
        for (int id : index.Query(c, window).ids) total += Area(index.ClipToQuad(id, window));
    }
    return total;
  };
  std::vector<double> serial(8), parallel(8);
  for (int t = 0; t < 8; ++t) serial[t] = work(t);
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t) threads.emplace_back([&, t] { parallel[t] = work(t); });
  for (std::thread& th : threads) th.join();
  for (int t = 0; t < 8; ++t) {
    EXPECT_GT(serial[t], 0);
    EXPECT_EQ(serial[t], parallel[t]);
  }
}

}  // namespace
}  // namespace bev::geom
