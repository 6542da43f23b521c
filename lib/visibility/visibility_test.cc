#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <utility>
#include <vector>

#include "testing/testing.h"
#include "visibility/field_of_view.h"
#include "visibility/lidar_trace.h"
#include "visibility/roddick_occlusion.h"

namespace bev::visibility {
namespace {

TraceOptions GroundTrace() {
  TraceOptions options;
  options.rule = VisibilityRule::kGroundTrace;
  return options;
}

std::vector<std::pair<int, int>> Trace(double x0, double y0, double x1, double y1, int size) {
  std::vector<std::pair<int, int>> cells;
  TraceRay(x0, y0, x1, y1, size, [&](int row, int col) { cells.emplace_back(row, col); });
  return cells;
}

TEST(TraceRayTest, VisitsCrossedCellsInOrder) {
  // x = 0.2 + 3.5 t, y = 0.3 + 1.8 t crosses x = 1 (t .229), y = 1 (.389),
  // x = 2 (.514), x = 3 (.800), y = 2 (.944).
  const std::vector<std::pair<int, int>> expected = {{0, 0}, {0, 1}, {1, 1},
                                                     {1, 2}, {1, 3}, {2, 3}};
  EXPECT_EQ(Trace(0.2, 0.3, 3.7, 2.1, 8), expected);
  std::vector<std::pair<int, int>> reversed(expected.rbegin(), expected.rend());
  EXPECT_EQ(Trace(3.7, 2.1, 0.2, 0.3, 8), reversed);
}

TEST(TraceRayTest, StopsAtTheGridEdge) {
  const std::vector<std::pair<int, int>> expected = {{2, 1}, {2, 2}, {2, 3}};
  EXPECT_EQ(Trace(1.5, 2.5, 100.5, 2.5, 4), expected);
  EXPECT_TRUE(Trace(-1.5, 2.5, 3.5, 2.5, 4).empty());  // starts outside
}

TEST(TraceRayTest, SinglePointVisitsItsCell) {
  const std::vector<std::pair<int, int>> expected = {{3, 2}};
  EXPECT_EQ(Trace(2.5, 3.5, 2.5, 3.5, 8), expected);
}

// The run-based mask must equal testing every cell by the formula.
TEST(FieldOfViewTest, EqualsPerCellTestForManyCameras) {
  const GridSpec spec;
  for (double fu : {300.0, 1266.0, 2000.0})
    for (double cu : {-100.0, 0.0, 816.0, 1600.0})
      for (CellPoint point : {CellPoint::kCenter, CellPoint::kCorner}) {
        const Mask mask = FieldOfViewMask(spec, fu, cu, 1600, point);
        const double off = point == CellPoint::kCenter ? 0.5 : 0.0;
        for (int r = 0; r < spec.rows; ++r)
          for (int c = 0; c < spec.cols; ++c) {
            const double x = -25 + (c + off) * 0.25, z = 1 + (r + off) * 0.25;
            const double u = x / z * fu + cu;
            ASSERT_EQ(mask.at(r, c), (u >= 0 && u < 1600) ? 1 : 0)
                << fu << " " << cu << " " << r << "," << c;
          }
      }
}

// The spans hold exactly the mask's 1s where a row's are one run (fu > 0),
// and from a row's first 1 to its last otherwise; a grid reaching behind the
// camera (z <= 0) has empty rows there.
TEST(FieldOfViewTest, SpansHoldTheMasksCells) {
  GridSpec spec;
  spec.z_min_m = -3;  // 12 rows behind the camera
  for (double fu : {-500.0, 300.0, 1266.0})
    for (double cu : {-100.0, 816.0, 1600.0})
      for (CellPoint point : {CellPoint::kCenter, CellPoint::kCorner}) {
        const Mask mask = FieldOfViewMask(spec, fu, cu, 1600, point);
        const std::vector<ColumnSpan> spans = FieldOfViewSpans(spec, fu, cu, 1600, point);
        ASSERT_EQ(spans.size(), static_cast<std::size_t>(spec.rows));
        int ones = 0;
        for (int r = 0; r < spec.rows; ++r) {
          int first = spec.cols, last = -1;
          for (int c = 0; c < spec.cols; ++c)
            if (mask.at(r, c)) first = std::min(first, c), last = c, ++ones;
          const ColumnSpan want = last < 0 ? ColumnSpan{0, 0} : ColumnSpan{first, last + 1};
          const bool empty = spans[r].begin >= spans[r].end;
          if (last < 0) {
            EXPECT_TRUE(empty) << fu << " " << cu << " row " << r;
          } else {
            EXPECT_EQ(spans[r].begin, want.begin) << fu << " " << cu << " row " << r;
            EXPECT_EQ(spans[r].end, want.end) << fu << " " << cu << " row " << r;
          }
        }
        if (cu == 816.0) EXPECT_GT(ones, 0) << fu;
      }
}

TEST(FieldOfViewTest, EdgesAtKnownFocalLength) {
  // fu = 500, cu = 400, width 800: visible iff -0.8 <= x / z < 0.8.
  const GridSpec spec;
  const Mask centre = FieldOfViewMask(spec, 500, 400, 800, CellPoint::kCenter);
  // Row 15: centre z = 1 + 15.5 * 0.25 = 4.875, half width 3.9 m. Column
  // centres x = -25 + (c + 0.5) * 0.25: c = 115 -> 3.875 in, 116 -> 4.125
  // out; c = 84 -> -3.875 in, 83 -> -4.125 out.
  EXPECT_EQ(centre.at(15, 115), 1);
  EXPECT_EQ(centre.at(15, 116), 0);
  EXPECT_EQ(centre.at(15, 84), 1);
  EXPECT_EQ(centre.at(15, 83), 0);
  // Corners: z = 4.75, half width 3.8; x = -25 + c * 0.25: c = 115 -> 3.75
  // in, 116 -> 4.0 out, 85 -> -3.75 in, 84 -> -4.0 out.
  const Mask corner = FieldOfViewMask(spec, 500, 400, 800, CellPoint::kCorner);
  EXPECT_EQ(corner.at(15, 115), 1);
  EXPECT_EQ(corner.at(15, 116), 0);
  EXPECT_EQ(corner.at(15, 85), 1);
  EXPECT_EQ(corner.at(15, 84), 0);
  // Half-open in u: with cu = 0 the corner x = 0 (u = 0) is in and, with
  // width = cu, the column x = 0 (u = width) is out.
  EXPECT_EQ(FieldOfViewMask(spec, 500, 0, 800, CellPoint::kCorner).at(20, 100), 1);
  EXPECT_EQ(FieldOfViewMask(spec, 500, 400, 400, CellPoint::kCorner).at(20, 100), 0);
}

// The test's own version of the reference bins: banker's rounding by hand.
double BankersRound(double v) {
  const double f = std::floor(v);
  const double d = v - f;
  if (d < 0.5) return f;
  if (d > 0.5) return f + 1;
  return std::fmod(f, 2.0) == 0 ? f : f + 1;
}

Mask OracleOcclusion(const GridSpec& spec, const std::vector<Eigen::Vector3d>& camera_points) {
  const double w = spec.resolution_m / spec.z_max_m();
  const int num_rays = 10000;  // default grid: 50 m / 0.005
  std::vector<double> depth(num_rays, 0.0);
  for (const auto& p : camera_points) {
    if (p.z() <= 0) continue;
    const double ray = BankersRound(p.x() / p.z() / w - spec.x_min_m / w);
    if (ray <= 0 || ray >= num_rays) continue;
    depth[static_cast<int>(ray)] = std::max(depth[static_cast<int>(ray)], p.z());
  }
  Mask occluded(spec, 0);
  for (int r = 0; r < spec.rows; ++r)
    for (int c = 0; c < spec.cols; ++c) {
      const double x = spec.x_min_m + c * spec.resolution_m,
                   z = spec.z_min_m + r * spec.resolution_m;
      const int ray = static_cast<int>(BankersRound(x / z / w - spec.x_min_m / w));
      occluded.at(r, c) = depth[ray] < z;
    }
  return occluded;
}

TEST(RoddickOcclusionTest, OnePointClearsItsRayUpToItsDepth) {
  const GridSpec spec;
  const std::vector<Eigen::Vector3f> points = {{0.0f, 0.3f, 10.0f}};
  const Mask occluded = RoddickOcclusionMask(spec, points, geom::Rigid3::Identity());
  // x / z = 0 is ray 5000, which only column 100 (corner x = 0) maps to.
  // Corner z = 1 + r / 4: row 36 is z = 10 (10 < 10 is false: visible), 37 is
  // occluded.
  EXPECT_EQ(occluded.at(0, 100), 0);
  EXPECT_EQ(occluded.at(36, 100), 0);
  EXPECT_EQ(occluded.at(37, 100), 1);
  EXPECT_EQ(occluded.at(10, 101), 1);
  EXPECT_EQ(occluded.at(10, 99), 1);
}

TEST(RoddickOcclusionTest, RayZeroIsNeverFilled) {
  // x / z = -25 gives ray 0, which the reference drops: corner (0, 0)
  // (x = -25, z = 1) stays occluded.
  const GridSpec spec;
  const std::vector<Eigen::Vector3f> points = {{-125.0f, 0.0f, 5.0f}};
  EXPECT_EQ(RoddickOcclusionMask(spec, points, geom::Rigid3::Identity()).at(0, 0), 1);
}

TEST(RoddickOcclusionTest, MatchesIndependentBinsOnRandomCloud) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> angle(-std::numbers::pi, std::numbers::pi);
  std::uniform_real_distribution<double> range(1.0, 70.0);
  std::uniform_real_distribution<double> height(-1.8, 2.0);
  // Points in a LiDAR frame (x forward, y left, z up), camera 0.5 m ahead
  // looking forward: camera x = -lidar y, y = -lidar z, z = lidar x - 0.5.
  geom::Rigid3 camera_from_lidar = geom::Rigid3::Identity();
  camera_from_lidar.linear() << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  camera_from_lidar.translation() = Eigen::Vector3d(0, 0, -0.5);
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3d> in_camera;
  for (int i = 0; i < 30000; ++i) {
    const double a = angle(rng), r = range(rng);
    points.emplace_back(static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)),
                        static_cast<float>(height(rng)));
    const Eigen::Vector3d p = points.back().cast<double>();
    in_camera.emplace_back(-p.y(), -p.z(), p.x() - 0.5);
  }
  const GridSpec spec;
  const Mask occluded = RoddickOcclusionMask(spec, points, camera_from_lidar);
  const Mask expected = OracleOcclusion(spec, in_camera);
  int visible = 0;
  for (std::size_t i = 0; i < occluded.size(); ++i) {
    EXPECT_EQ(occluded.data()[i], expected.data()[i]) << i;
    visible += expected.data()[i] == 0;
  }
  EXPECT_GT(visible, 1000);  // the cloud clears part of the grid, so the test bites
}

// A hand-made sweep in the world frame: LiDAR at (0, 0, 1.8), flat ground at
// z = 0, and a wall at x = 10 spanning |y| < 2 from z = 0 to 3 m. Ground
// returns on rays every 0.25 degrees in azimuth over +-60 degrees, every
// 0.5 m of range out to 40 m, except where the wall stops the ray; the wall
// returns at heights 0.1, 0.4, 1, 2 and 2.8 m.
std::vector<Eigen::Vector3f> WallScene() {
  std::vector<Eigen::Vector3f> points;
  for (double deg = -60; deg <= 60; deg += 0.25) {
    const double a = deg * std::numbers::pi / 180;
    const double wall_range = 10 / std::cos(a);
    const bool hits_wall = std::abs(10 * std::tan(a)) < 2;
    for (double r = 2; r <= 40; r += 0.5) {
      if (hits_wall && r >= wall_range) break;
      points.emplace_back(static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)),
                          0.0f);
    }
    if (hits_wall)
      for (double h : {0.1, 0.4, 1.0, 2.0, 2.8})
        points.emplace_back(10.0f, static_cast<float>(10 * std::tan(a)), static_cast<float>(h));
  }
  return points;
}

TEST(TraceObservationsTest, WallHidesTheGroundBehindIt) {
  const std::vector<Eigen::Vector3f> points = WallScene();
  const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d(0, 0, 1.8)};
  TraceStats stats;
  const ObservationGrid grid = TraceObservations({&sweep, 1}, GroundTrace(), &stats);
  EXPECT_EQ(stats.num_points, static_cast<int>(points.size()));
  EXPECT_LT(stats.num_traced, stats.num_points);  // the wall's upper returns are not traced
  for (double x = 2.1; x < 9.9; x += 0.5)
    EXPECT_TRUE(grid.ObservedAt(x, 0.1)) << x;  // before the wall
  EXPECT_TRUE(grid.ObservedAt(10.05, 0.1));     // the wall's own (lower-return) cell
  for (double x = 10.6; x < 30; x += 0.5) {
    EXPECT_FALSE(grid.ObservedAt(x, 0.1)) << x;  // in the wall's shadow
    EXPECT_FALSE(grid.ObservedAt(x, -0.6)) << x;
  }
  for (double x = 12; x < 30; x += 1) EXPECT_TRUE(grid.ObservedAt(x, 0.4 * x)) << x;  // beside it
  EXPECT_FALSE(grid.ObservedAt(-5, 0));  // behind the LiDAR: no returns there
}

TEST(TraceObservationsTest, RayOverCarRoofDoesNotValidateGroundBehindCar) {
  // A car (x 8..12, |y| < 1, 1.5 m high) whose face and roof return; a
  // building at x = 30 returns only above 1.5 m over the car's shadow (the
  // LiDAR sees it over the roof). Ground all around except in the shadow.
  std::vector<Eigen::Vector3f> points;
  for (double deg = -45; deg <= 45; deg += 0.25) {
    const double a = deg * std::numbers::pi / 180;
    const double y_at_car = 8 * std::tan(a);
    const bool shadowed = std::abs(y_at_car) < 1;
    for (double r = 2; r <= 29; r += 0.5) {
      if (shadowed && r * std::cos(a) >= 8) break;
      points.emplace_back(static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)),
                          0.0f);
    }
    if (shadowed) {
      for (double h : {0.2, 0.6, 1.0, 1.4})
        points.emplace_back(8.0f, static_cast<float>(y_at_car), static_cast<float>(h));
      points.emplace_back(10.0f, static_cast<float>(10 * std::tan(a)), 1.5f);  // roof
    }
    for (double h : {1.6, 3.0, 6.0})  // building
      points.emplace_back(30.0f, static_cast<float>(30 * std::tan(a)), static_cast<float>(h));
  }
  const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d(0, 0, 1.8)};
  const ObservationGrid grid = TraceObservations({&sweep, 1}, GroundTrace(), nullptr);
  EXPECT_TRUE(grid.ObservedAt(7.5, 0.1));
  EXPECT_TRUE(grid.ObservedAt(8.05, 0.1));  // the car's lower face
  for (double x = 8.6; x < 29.5; x += 0.5) EXPECT_FALSE(grid.ObservedAt(x, 0.1)) << x;
  EXPECT_TRUE(grid.ObservedAt(20, 6));
  // Without the height band the rays over the roof would clear the shadow.
  TraceOptions no_band = GroundTrace();
  no_band.max_height_above_ground_m = 100;
  const ObservationGrid all = TraceObservations({&sweep, 1}, no_band, nullptr);
  EXPECT_TRUE(all.ObservedAt(20, 0.1));
}

TEST(TraceObservationsTest, OneRayPerAzimuthBinCoversWhatEveryRayWould) {
  // Flat ground returns from a spinning 32-beam LiDAR (1800 columns) plus
  // random clutter on the ground: all in the band. Tracing every return
  // (TraceRay per return, as the rule reads) must observe a superset of the
  // binned trace, since each walked ray is one of them, and nearly the same set.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> unit(0, 1);
  std::vector<Eigen::Vector3f> points;
  const Eigen::Vector3d origin(0.3, -0.2, 1.8);
  for (int a = 0; a < 1800; ++a) {
    const double az = 2 * std::numbers::pi * (a + 0.3 * unit(rng)) / 1800;
    for (int b = 0; b < 32; ++b) {
      const double el = (-30.0 + 20.0 * b / 31) * std::numbers::pi / 180;
      const double range = std::min(80.0, 1.8 / std::tan(-el));
      points.emplace_back(static_cast<float>(origin.x() + range * std::cos(az)),
                          static_cast<float>(origin.y() + range * std::sin(az)), 0.0f);
    }
  }
  for (int i = 0; i < 3000; ++i)
    points.emplace_back(static_cast<float>(100 * unit(rng) - 50),
                        static_cast<float>(100 * unit(rng) - 50), 0.0f);
  const SweepView sweep{points, geom::Rigid3::Identity(), origin};
  TraceStats stats;
  const ObservationGrid grid = TraceObservations({&sweep, 1}, GroundTrace(), &stats);
  EXPECT_EQ(stats.num_traced, static_cast<int>(points.size()));
  EXPECT_LT(stats.num_rays, static_cast<int>(points.size()) / 5);

  std::vector<std::uint8_t> every(grid.observed.size(), 0);
  const double ox = (origin.x() - grid.x_min_m) / grid.resolution_m;
  const double oy = (origin.y() - grid.y_min_m) / grid.resolution_m;
  for (const Eigen::Vector3f& p : points)
    TraceRay(ox, oy, (p.x() - grid.x_min_m) / grid.resolution_m,
             (p.y() - grid.y_min_m) / grid.resolution_m, grid.size,
             [&](int row, int col) { every[static_cast<std::size_t>(row) * grid.size + col] = 1; });
  std::size_t binned = 0, exact = 0, binned_only = 0;
  for (std::size_t i = 0; i < every.size(); ++i) {
    binned += grid.observed[i];
    exact += every[i];
    binned_only += grid.observed[i] && !every[i];
  }
  EXPECT_EQ(binned_only, 0u);
  EXPECT_GT(exact, 20000u);
  EXPECT_GT(static_cast<double>(binned), 0.99 * static_cast<double>(exact));
}

// The shadow rule on the wall scene: everything a return's bin covers is seen
// except behind the wall (its returns above the sensor: an endless shadow).
TEST(ShadowRuleTest, WallHidesTheGroundBehindItAndOpenGroundIsSeen) {
  const std::vector<Eigen::Vector3f> points = WallScene();
  const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d(0, 0, 1.8)};
  TraceStats stats;
  const ObservationGrid grid = TraceObservations({&sweep, 1}, TraceOptions{}, &stats);
  EXPECT_EQ(stats.num_points, static_cast<int>(points.size()));
  for (double x = 0.6; x < 9.9; x += 0.5) EXPECT_TRUE(grid.ObservedAt(x, 0.1)) << x;
  for (double x = 10.1; x < 59; x += 0.5) {
    EXPECT_FALSE(grid.ObservedAt(x, 0.1)) << x;
    EXPECT_FALSE(grid.ObservedAt(x, -0.6)) << x;
  }
  // Beside the wall out to the grid edge, beyond the last return at 40 m.
  for (double x = 12; x < 55; x += 1) EXPECT_TRUE(grid.ObservedAt(x, 0.4 * x)) << x;
  EXPECT_FALSE(grid.ObservedAt(-5, 0));  // behind the LiDAR: no returns in those bins
}

// One obstacle column at 10 m, 1 m high, sensor 1.8 m above flat ground, in
// a fan of azimuths 0.33 degrees (5.8 mrad) apart over +-20 degrees; the
// other columns are ground returns every metre from 2 to 30 m.
std::vector<Eigen::Vector3f> PostScene(double far_ground_m) {
  std::vector<Eigen::Vector3f> points;
  for (int step = -60; step <= 60; ++step) {
    const double a = step * 0.0058;
    const bool post = std::abs(step) <= 5;  // |a| <= 29 mrad: |y| <= 0.29 m at 10 m
    for (double r = 2; r <= 30; r += 1) {
      if (post && r >= 10) break;
      points.emplace_back(static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)), 0.0f);
    }
    if (post) {
      for (double h : {0.3, 0.6, 1.0})
        points.emplace_back(static_cast<float>(10 * std::cos(a)),
                            static_cast<float>(10 * std::sin(a)), static_cast<float>(h));
      if (far_ground_m > 0)  // a beam over the top that reached the ground
        points.emplace_back(static_cast<float>(far_ground_m * std::cos(a)),
                            static_cast<float>(far_ground_m * std::sin(a)), 0.0f);
    }
  }
  return points;
}

TEST(ShadowRuleTest, ShadowEndsWhereTheSightLineOverTheTopMeetsTheGround) {
  const std::vector<Eigen::Vector3f> points = PostScene(0);
  const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d(0, 0, 1.8)};
  TraceOptions options;
  options.obstacle_top_margin_rad = 0;
  // Over the 1 m top from 1.8 m: the ground 10 * 1.8 / 0.8 = 22.5 m out.
  const ObservationGrid grid = TraceObservations({&sweep, 1}, options, nullptr);
  EXPECT_TRUE(grid.ObservedAt(9.6, 0.1));
  for (double x = 10.1; x < 22.3; x += 0.25) EXPECT_FALSE(grid.ObservedAt(x, 0.1)) << x;
  for (double x = 22.7; x < 50; x += 0.5) EXPECT_TRUE(grid.ObservedAt(x, 0.1)) << x;
  // With a margin the top is higher: tan(e) = -0.08 raised by atan(0.02) to
  // -0.0599..., so the ground meets it at 1.8 (1 + 0.08 t) / (0.08 - t) with
  // t = 0.02: 30.05 m.
  options.obstacle_top_margin_rad = std::atan(0.02);
  const ObservationGrid raised = TraceObservations({&sweep, 1}, options, nullptr);
  EXPECT_FALSE(raised.ObservedAt(29.9, 0.1));
  EXPECT_TRUE(raised.ObservedAt(30.6, 0.1));
}

TEST(ShadowRuleTest, AGroundReturnBeyondTheObstacleEndsItsShadow) {
  // The default margin raises the top above the sensor's horizon (endless
  // shadow), but a beam reached the ground at 26 m: the shadow ends there.
  const std::vector<Eigen::Vector3f> points = PostScene(26);
  const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d(0, 0, 1.8)};
  TraceOptions options;
  options.obstacle_top_margin_rad = 0.1;
  const ObservationGrid grid = TraceObservations({&sweep, 1}, options, nullptr);
  for (double x = 10.1; x < 25.9; x += 0.25) EXPECT_FALSE(grid.ObservedAt(x, 0.05)) << x;
  EXPECT_TRUE(grid.ObservedAt(26.1, 0.05));
  const std::vector<Eigen::Vector3f> no_ground = PostScene(0);
  const SweepView endless{no_ground, geom::Rigid3::Identity(), Eigen::Vector3d(0, 0, 1.8)};
  const ObservationGrid hidden = TraceObservations({&endless, 1}, options, nullptr);
  EXPECT_FALSE(hidden.ObservedAt(40, 0.05));
}

TEST(ShadowRuleTest, BinsBetweenAzimuthStepsMakeNoStripes) {
  // Columns 5.8 mrad apart (PostScene) leave 4-10 empty 1 mrad bins between
  // them: every cell across the fan at 28 m (last return 30 m) is observed,
  // and a fan twice as sparse (11.6 mrad) still is; at 30 mrad gaps are unknown.
  for (const auto& [stride, covered] : {std::pair{1, true}, {2, true}, {5, false}}) {
    std::vector<Eigen::Vector3f> points;
    for (int step = -60; step <= 60; step += stride) {
      const double a = step * 0.0058;
      for (double r = 2; r <= 30; r += 1)
        points.emplace_back(static_cast<float>(r * std::cos(a)), static_cast<float>(r * std::sin(a)), 0.0f);
    }
    const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d(0, 0, 1.8)};
    const ObservationGrid grid = TraceObservations({&sweep, 1}, TraceOptions{}, nullptr);
    int observed = 0, total = 0;
    for (double y = -0.3 * 28; y <= 0.3 * 28; y += 0.05, ++total) observed += grid.ObservedAt(28, y);
    if (covered)
      EXPECT_EQ(observed, total) << stride;
    else
      EXPECT_LT(observed, total) << stride;
  }
}

TEST(ShadowRuleTest, AColumnSplitAcrossBinsKeepsTheShadowOfItsUpperReturns) {
  // One firing whose returns land in different 1 mrad bins: a car's side 3 m
  // out (0.6-1.2 m high, sensor 1.8 m: its own shadow ends at
  // 1.8 (1 + 0.2 t) / (0.2 - t) = 10.2 m, t = tan(1.33 deg)) at the azimuth of
  // the trace cell centred at (20.125, 1.125), and the same column's upper
  // beams on a wall 12 m out (above the sensor: endless) 0.8 mrad beside it,
  // two bins on. Columns of ground returns every 5.8 mrad either side. The
  // cell at 20.2 m is behind both the car and the wall.
  const double a = std::atan2(1.125, 20.125);
  const auto at = [](double r, double az, double z) {
    return Eigen::Vector3f(static_cast<float>(r * std::cos(az)), static_cast<float>(r * std::sin(az)),
                           static_cast<float>(z));
  };
  std::vector<Eigen::Vector3f> points;
  for (int step = -5; step <= 5; ++step)
    for (double r = 2; r <= 30 && step != 0; r += 1) points.push_back(at(r, a + step * 0.0058, 0));
  points.push_back(at(2, a, 0));
  for (double z : {0.6, 0.9, 1.2}) points.push_back(at(3, a, z));
  for (double z : {2.5, 4.0}) points.push_back(at(12, a + 0.0008, z));
  const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d(0, 0, 1.8)};
  TraceOptions each_bin_alone;
  each_bin_alone.shadow_spread_bins = 0;
  // Each bin alone: the car's bin sees past the wall (the radial stripes).
  EXPECT_TRUE(TraceObservations({&sweep, 1}, each_bin_alone, nullptr).ObservedAt(20.125, 1.125));
  const ObservationGrid grid = TraceObservations({&sweep, 1}, TraceOptions{}, nullptr);
  EXPECT_FALSE(grid.ObservedAt(20.125, 1.125));
  EXPECT_TRUE(grid.ObservedAt(2.5 * std::cos(a), 2.5 * std::sin(a)));  // before the car
  // The next column's open ground, 11.6 mrad on, is still seen.
  EXPECT_TRUE(grid.ObservedAt(20.125, 1.375));
}

// The centre direction of azimuth bin b of `per_quadrant` bins a quadrant
// (the trace's "diamond angle": t = |dy| / (|dx| + |dy|) in quadrants 0 and
// 2, |dx| / (|dx| + |dy|) in 1 and 3, counter-clockwise from +x).
Eigen::Vector2d BinCentreDirection(int b, int per_quadrant) {
  const int quadrant = b / per_quadrant;
  const double t = (b % per_quadrant + 0.5) / per_quadrant;
  const double sx[4] = {1, -1, -1, 1}, sy[4] = {1, 1, -1, -1};
  const bool odd = quadrant % 2 == 1;
  const double ax = odd ? t : 1 - t, ay = odd ? 1 - t : t;
  return Eigen::Vector2d(sx[quadrant] * ax, sy[quadrant] * ay).normalized();
}

TEST(ShadowRuleTest, BinsWithoutReturnsBorrowTheNearestWithinReach) {
  // 80 bins of 0.1 rad (20 a quadrant), reach 3, no spread. Returns along
  // the centre ray of bins 2, 7, 10, 14, 40 and 78 only: ground every 0.5 m
  // from 2 to 20 m, but for bins 10 and 78, whose ground stops at 7 m and
  // which hold an obstacle return at 8 m, 1 m high: their shadow runs from
  // 8 m to ~23.5 m (sensor 1.8 m up, top margin 0.0233 rad).
  TraceOptions options;
  options.azimuth_bin_rad = 0.1;
  options.max_azimuth_fill_bins = 3;
  options.shadow_spread_bins = 0;
  constexpr int kPerQuadrant = 20, kBins = 80;
  const std::vector<int> filled = {2, 7, 10, 14, 40, 78};
  const std::vector<int> shadowed = {10, 78};
  const auto is = [](const std::vector<int>& v, int b) { return std::find(v.begin(), v.end(), b) != v.end(); };
  std::vector<Eigen::Vector3f> points;
  for (const int b : filled) {
    const Eigen::Vector2d d = BinCentreDirection(b, kPerQuadrant);
    const double last_ground = is(shadowed, b) ? 7 : 20;
    for (double r = 2; r <= last_ground; r += 0.5)
      points.emplace_back(static_cast<float>(r * d.x()), static_cast<float>(r * d.y()), 0.0f);
    if (is(shadowed, b))
      points.emplace_back(static_cast<float>(8 * d.x()), static_cast<float>(8 * d.y()), 1.0f);
  }
  const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d(0, 0, 1.8)};
  const ObservationGrid grid = TraceObservations({&sweep, 1}, options, nullptr);
  // By hand, each bin's source (-1: none within 3 bins). Ties (bin 12
  // between 10 and 14, bin 0 between 78 and 2 across the wrap) go to the
  // lower index.
  std::vector<int> source(kBins, -1);
  for (const int b : filled) source[b] = b;
  for (const auto& [bin, from] : std::vector<std::pair<int, int>>{
           {3, 2}, {4, 2}, {5, 7}, {6, 7}, {8, 7}, {9, 10}, {11, 10}, {12, 10}, {13, 14},
           {15, 14}, {16, 14}, {17, 14}, {37, 40}, {38, 40}, {39, 40}, {41, 40}, {42, 40},
           {43, 40}, {75, 78}, {76, 78}, {77, 78}, {79, 78}, {0, 2}, {1, 2}})
    source[bin] = from;
  for (int b = 0; b < kBins; ++b) {
    const Eigen::Vector2d d = BinCentreDirection(b, kPerQuadrant);
    // At 5 m every bin with a source is seen; at 12 m only those whose
    // source casts no shadow there.
    EXPECT_EQ(grid.ObservedAt(5 * d.x(), 5 * d.y()), source[b] >= 0) << "bin " << b;
    EXPECT_EQ(grid.ObservedAt(12 * d.x(), 12 * d.y()), source[b] >= 0 && !is(shadowed, source[b]))
        << "bin " << b;
  }
}

// Returns off the ego vehicle itself (a real nuScenes sweep holds thousands
// from the car's roof and the LiDAR's mount) are not obstacles. Sensor 1.8 m
// up, flat ground; in 1085 columns, two roof returns 0.45 m out at 1.4 and
// 1.75 m (1.4 m and more above the ground: obstacles, were they used; the
// higher one's sight line meets the ground 20.6 m out) and ground returns
// from 3.2 m (the lowest beam's ring) to 30 m. Used, they would hide the
// ground from 0.45 m to that first ring, where a ground return 1 m or more
// beyond them ends the shadow (ego_return_radius_m = 0, the rule before).
TEST(ShadowRuleTest, ReturnsOffTheEgoVehicleCastNoShadow) {
  std::vector<Eigen::Vector3f> points;
  std::vector<double> azimuths;
  for (int c = 0; c < 1085; ++c) {
    const double az = 2 * std::numbers::pi * c / 1085;
    azimuths.push_back(az);
    const auto at = [az](double r, double z) {
      return Eigen::Vector3f(static_cast<float>(r * std::cos(az)), static_cast<float>(r * std::sin(az)),
                             static_cast<float>(z));
    };
    for (const double z : {1.4, 1.75}) points.push_back(at(0.45, z));
    for (double r = 3.2; r <= 30; r += 0.5) points.push_back(at(r, 0));
  }
  const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d(0, 0, 1.8)};
  TraceOptions with_ego_returns;
  with_ego_returns.ego_return_radius_m = 0;
  const ObservationGrid grid = TraceObservations({&sweep, 1}, TraceOptions{}, nullptr);
  const ObservationGrid before = TraceObservations({&sweep, 1}, with_ego_returns, nullptr);
  for (std::size_t c = 0; c < azimuths.size(); c += 31) {
    const double x = std::cos(azimuths[c]), y = std::sin(azimuths[c]);
    for (const double r : {1.5, 2.0, 2.5}) {
      EXPECT_TRUE(grid.ObservedAt(r * x, r * y)) << "column " << c << ", " << r << " m";
      EXPECT_FALSE(before.ObservedAt(r * x, r * y)) << "column " << c << ", " << r << " m";
    }
    for (const double r : {5.0, 12.0, 25.0}) {
      EXPECT_TRUE(grid.ObservedAt(r * x, r * y)) << "column " << c << ", " << r << " m";
      EXPECT_TRUE(before.ObservedAt(r * x, r * y)) << "column " << c << ", " << r << " m";
    }
  }
}

// A shadow spreads to the bins within shadow_spread_bins across the wrap of
// the azimuth bins too, whichever way the windows are united (WindowUnion).
// 80 bins of 0.1 rad, spread 2: ground returns every 0.5 m from 2 to 20 m
// along every bin's centre ray, but bin 79's stop at 7 m and it holds an
// obstacle return at 8 m, 1 m high, whose shadow runs from 8 m to ~23.5 m
// (as in the test above). At 12 m bins 77 to 1 are hidden, the rest seen.
TEST(ShadowRuleTest, AShadowSpreadsAcrossTheWrapOfTheBinsEitherWay) {
  constexpr int kPerQuadrant = 20, kBins = 80;
  std::vector<Eigen::Vector3f> points;
  for (int b = 0; b < kBins; ++b) {
    const Eigen::Vector2d d = BinCentreDirection(b, kPerQuadrant);
    for (double r = 2; r <= (b == 79 ? 7 : 20); r += 0.5)
      points.emplace_back(static_cast<float>(r * d.x()), static_cast<float>(r * d.y()), 0.0f);
    if (b == 79) points.emplace_back(static_cast<float>(8 * d.x()), static_cast<float>(8 * d.y()), 1.0f);
  }
  const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d(0, 0, 1.8)};
  for (const WindowUnion how : {WindowUnion::kEachWindow, WindowUnion::kInStartOrder}) {
    TraceOptions options;
    options.azimuth_bin_rad = 0.1;
    options.shadow_spread_bins = 2;
    options.window_union = how;
    const ObservationGrid grid = TraceObservations({&sweep, 1}, options, nullptr);
    for (int b = 0; b < kBins; ++b) {
      const Eigen::Vector2d d = BinCentreDirection(b, kPerQuadrant);
      const bool hidden = b >= 77 || b <= 1;
      EXPECT_TRUE(grid.ObservedAt(5 * d.x(), 5 * d.y())) << "bin " << b;
      EXPECT_EQ(grid.ObservedAt(12 * d.x(), 12 * d.y()), !hidden)
          << "bin " << b << (how == WindowUnion::kEachWindow ? ", each window" : ", in start order");
    }
  }
}

// Ground returns only, on rings every 0.5 degrees, from `origin`; `behind`
// also covers the half-plane x < origin.x.
std::vector<Eigen::Vector3f> GroundFan(const Eigen::Vector3d& origin, bool behind) {
  std::vector<Eigen::Vector3f> points;
  for (double deg = behind ? -180 : -80; deg < (behind ? 180 : 80); deg += 0.3) {
    const double a = deg * std::numbers::pi / 180;
    for (double r = 2; r <= 40; r += 0.5)
      points.emplace_back(static_cast<float>(origin.x() + r * std::cos(a)),
                          static_cast<float>(origin.y() + r * std::sin(a)), 0.0f);
  }
  return points;
}

TEST(ShadowRuleTest, KeyframeBoxShadowStaysHiddenWhateverEarlierSweepsSaw) {
  // A box x 10..12, |y| < 1, 1 m high that no return hit; the keyframe LiDAR
  // at (0, 0, 1.8). Its top face projects by 1.8 / 0.8 = 2.25 from the
  // sensor: the shadow is the hull of (10..12, +-1) and (22.5..27, +-2.25).
  const Eigen::Vector3d origin(0, 0, 1.8);
  const std::vector<Eigen::Vector3f> keyframe_points = GroundFan(origin, false);
  // An earlier sweep 5 m behind saw the ground everywhere, behind it too.
  const Eigen::Vector3d earlier_origin(-5, 0, 1.8);
  const std::vector<Eigen::Vector3f> earlier_points = GroundFan(earlier_origin, true);
  const std::vector<SweepView> sweeps = {
      {keyframe_points, geom::Rigid3::Identity(), origin},
      {earlier_points, geom::Rigid3::Identity(), earlier_origin}};
  const ObstacleBox box{{Eigen::Vector2d(10, -1), Eigen::Vector2d(12, -1), Eigen::Vector2d(12, 1),
                         Eigen::Vector2d(10, 1)},
                        0.0, 1.0};
  TraceOptions options;
  options.keyframe_boxes = {&box, 1};
  for (const int n : {1, 2}) {
    const ObservationGrid grid = TraceObservations({sweeps.data(), std::size_t(n)}, options, nullptr);
    EXPECT_TRUE(grid.ObservedAt(9.8, 0.1)) << n;
    EXPECT_FALSE(grid.ObservedAt(11, 0.1)) << n;     // under the box
    EXPECT_FALSE(grid.ObservedAt(26.8, 0.1)) << n;   // the far edge at 27 m
    EXPECT_TRUE(grid.ObservedAt(27.3, 0.1)) << n;
    EXPECT_FALSE(grid.ObservedAt(20, 1.9)) << n;     // the side edge at x = 20 is y = 2
    EXPECT_TRUE(grid.ObservedAt(20, 2.15)) << n;
    EXPECT_EQ(grid.ObservedAt(-20, 0.1), n == 2) << n;  // only the earlier sweep saw it
  }
  // Without the box the ground trace of the keyframe alone sees it all.
  const ObservationGrid open = TraceObservations({sweeps.data(), 1}, TraceOptions{}, nullptr);
  EXPECT_TRUE(open.ObservedAt(20, 0.1));
}

TEST(ShadowRuleTest, BoxShadowsAlongOneRayUnite) {
  // Four boxes across the +x axis (|y| < 1, standing on z = 0) that no
  // return hit; the LiDAR at 1.8 m. A box x a..b, h high hides [a, b H / (H
  // - h)): A 6..7, 0.9 m: [6, 14); B 20..21, 0.45 m: [20, 28); C 13..15,
  // 0.6 m: [13, 22.5), which joins A's to B's; D 34..35, 0.3 m: [34, 42).
  // Hidden: [6, 28) and [34, 42), whatever order the boxes come in (C last:
  // after A's and B's were kept apart).
  const Eigen::Vector3d origin(0, 0, 1.8);
  const std::vector<Eigen::Vector3f> points = GroundFan(origin, false);
  const SweepView sweep{points, geom::Rigid3::Identity(), origin};
  auto box = [](double x0, double x1, double h) {
    return ObstacleBox{{Eigen::Vector2d(x0, -1), Eigen::Vector2d(x1, -1), Eigen::Vector2d(x1, 1),
                        Eigen::Vector2d(x0, 1)},
                       0.0, h};
  };
  const ObstacleBox a = box(6, 7, 0.9), b = box(20, 21, 0.45), c = box(13, 15, 0.6),
                    d = box(34, 35, 0.3);
  std::vector<std::uint8_t> first_observed;
  for (const std::vector<ObstacleBox>& boxes :
       {std::vector<ObstacleBox>{a, b, d, c}, std::vector<ObstacleBox>{c, d, b, a},
        std::vector<ObstacleBox>{a, c, b, d}}) {
    TraceOptions options;
    options.keyframe_boxes = boxes;
    const ObservationGrid grid = TraceObservations({&sweep, 1}, options, nullptr);
    for (const double x : {5.8, 28.3, 33.8, 42.3}) EXPECT_TRUE(grid.ObservedAt(x, 0.1)) << x;
    for (const double x : {6.2, 13.9, 17.0, 21.0, 27.8, 34.2, 41.8})
      EXPECT_FALSE(grid.ObservedAt(x, 0.1)) << x;
    if (first_observed.empty()) first_observed = grid.observed;
    EXPECT_EQ(grid.observed, first_observed);
  }
}

// Fifteen boxes across the +x axis, so that one azimuth bin holds fifteen
// shadows to unite (real sweeps make windows like it; the boxes above make
// four), in three orders; three share their near face with another (equal
// starts), with a longer shadow. A box x0..x0 + 0.8, h high hides [x0, (x0 +
// 0.8) H / (H - h)); the hidden set is their union, computed here by sorting
// and merging; every cell centre on the axis at least 0.3 m from an end of
// it must be hidden or seen as the union says.
TEST(ShadowRuleTest, ManyBoxShadowsAlongOneRayUnite) {
  constexpr double kSensor = 1.8;
  const Eigen::Vector3d origin(0, 0, kSensor);
  const std::vector<Eigen::Vector3f> points = GroundFan(origin, false);
  const SweepView sweep{points, geom::Rigid3::Identity(), origin};
  const std::vector<std::pair<double, double>> near_and_height = {
      {4, 0.2},   {6.5, 0.3},  {8.5, 0.1}, {11.5, 0.2}, {15.5, 0.1}, {17, 0.1},
      {21, 0.2},  {24, 0.1},   {28, 0.1},  {32, 0.1},   {34, 0.05},  {37.5, 0.05},
      {8.5, 0.3}, {28, 0.2},   {37.5, 0.1}};
  std::vector<std::pair<double, double>> union_of;  // the oracle
  for (const auto& [x0, h] : near_and_height) union_of.emplace_back(x0, (x0 + 0.8) * kSensor / (kSensor - h));
  std::sort(union_of.begin(), union_of.end());
  std::vector<std::pair<double, double>> merged;
  for (const auto& interval : union_of) {
    if (!merged.empty() && interval.first <= merged.back().second)
      merged.back().second = std::max(merged.back().second, interval.second);
    else
      merged.push_back(interval);
  }
  ASSERT_EQ(merged.size(), 7u);  // B + C (+ its twin), E + F, G + H, I (its twin reaching J) + J + K
  std::vector<ObstacleBox> boxes;
  for (const auto& [x0, h] : near_and_height)
    boxes.push_back({{Eigen::Vector2d(x0, -1), Eigen::Vector2d(x0 + 0.8, -1), Eigen::Vector2d(x0 + 0.8, 1),
                      Eigen::Vector2d(x0, 1)},
                     0.0, h});
  for (int order = 0; order < 3; ++order) {
    if (order == 1) std::reverse(boxes.begin(), boxes.end());
    if (order == 2) std::rotate(boxes.begin(), boxes.begin() + 5, boxes.end());
    TraceOptions options;
    options.keyframe_boxes = boxes;
    const ObservationGrid grid = TraceObservations({&sweep, 1}, options, nullptr);
    int tested = 0;
    for (double x = 3.125; x < 39.9; x += 0.25) {
      bool hidden = false, near_an_end = false;
      for (const auto& [start, end] : merged) {
        hidden |= x >= start && x < end;
        near_an_end |= std::abs(x - start) < 0.3 || std::abs(x - end) < 0.3;
      }
      if (near_an_end) continue;
      EXPECT_EQ(grid.ObservedAt(x, 0.125), !hidden) << "x " << x << ", order " << order;
      ++tested;
    }
    EXPECT_GT(tested, 100);
  }
}

TEST(ShadowRuleTest, SampledGridsReadWhatTheFullTraceGives) {
  // The box scene of the test above, keyframe and the earlier sweep. Two
  // 0.5 m grids read the trace: one axis-aligned along the box's row (bev x =
  // world x, bev z = world y: x in [8, 30), y in [-3, 3)) and one yawed 30
  // degrees; together under a quarter of the 480 x 480 trace cells, so only
  // their cells are classified.
  const Eigen::Vector3d origin(0, 0, 1.8), earlier_origin(-5, 0, 1.8);
  const std::vector<Eigen::Vector3f> keyframe_points = GroundFan(origin, false);
  const std::vector<Eigen::Vector3f> earlier_points = GroundFan(earlier_origin, true);
  const std::vector<SweepView> sweeps = {
      {keyframe_points, geom::Rigid3::Identity(), origin},
      {earlier_points, geom::Rigid3::Identity(), earlier_origin}};
  const ObstacleBox box{{Eigen::Vector2d(10, -1), Eigen::Vector2d(12, -1), Eigen::Vector2d(12, 1),
                         Eigen::Vector2d(10, 1)},
                        0.0, 1.0};
  GridSpec row_spec;
  row_spec.x_min_m = 8, row_spec.z_min_m = -3, row_spec.resolution_m = 0.5;
  row_spec.cols = 44, row_spec.rows = 12;
  const geom::Affine2 plane_is_world;  // identity
  GridSpec yawed_spec;
  yawed_spec.x_min_m = -15, yawed_spec.z_min_m = -15, yawed_spec.resolution_m = 0.5;
  yawed_spec.cols = 60, yawed_spec.rows = 60;
  geom::Affine2 yawed;
  const double a = std::numbers::pi / 6;
  yawed.linear << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
  yawed.translation = Eigen::Vector2d(15, 5);
  const std::vector<SampledGrid> sampled = {{row_spec, plane_is_world, CellPoint::kCenter},
                                            {yawed_spec, yawed, CellPoint::kCenter}};
  TraceOptions full_options;
  full_options.keyframe_boxes = {&box, 1};
  TraceOptions sampled_options = full_options;
  sampled_options.sampled_grids = sampled;
  for (const int n : {1, 2}) {
    const std::span<const SweepView> used(sweeps.data(), std::size_t(n));
    const ObservationGrid full = TraceObservations(used, full_options, nullptr);
    const ObservationGrid sparse = TraceObservations(used, sampled_options, nullptr);
    ASSERT_EQ(sparse.sampled.size(), sampled.size());
    EXPECT_TRUE(sparse.observed.empty()) << "only the sampled cells were classified";
    // A grid over a quarter of the 480 x 480 trace cells: every cell is
    // classified, and its mask is read off the full grid.
    GridSpec wide_spec;
    wide_spec.x_min_m = -40, wide_spec.z_min_m = -40, wide_spec.resolution_m = 0.25;
    wide_spec.cols = 300, wide_spec.rows = 300;
    const SampledGrid wide_grid{wide_spec, yawed, CellPoint::kCenter};
    TraceOptions wide_options = full_options;
    wide_options.sampled_grids = {&wide_grid, 1};
    const ObservationGrid wide = TraceObservations(used, wide_options, nullptr);
    ASSERT_EQ(wide.observed, full.observed);
    ASSERT_EQ(wide.sampled.size(), 1u);
    const Mask wide_want = ObservedMask(full, wide_spec, yawed, CellPoint::kCenter);
    EXPECT_TRUE(std::equal(wide_want.data(), wide_want.data() + wide_want.size(),
                           wide.sampled[0].data())) << n;
    for (std::size_t i = 0; i < sampled.size(); ++i) {
      const SampledGrid& g = sampled[i];
      const Mask want = ObservedMask(full, g.spec, g.world_from_bev, g.point);
      const Mask& got = sparse.sampled[i];
      ASSERT_EQ(got.size(), want.size());
      ASSERT_TRUE(std::equal(want.data(), want.data() + want.size(), got.data())) << n;
    }
    // The hand-derived cells of the box's shadow (centre y = 0.25, row 6):
    // x = 9.75 (col 3) seen, 11.25 (col 6) under the box, 26.75 (col 37)
    // inside the shadow that ends at 27 m, 27.25 (col 38) seen.
    const Mask& row = sparse.sampled[0];
    EXPECT_EQ(row.at(6, 3), 1) << n;
    EXPECT_EQ(row.at(6, 6), 0) << n;
    EXPECT_EQ(row.at(6, 37), 0) << n;
    EXPECT_EQ(row.at(6, 38), 1) << n;
    // Behind the keyframe LiDAR only the earlier sweep sees the ground, and
    // no sampled grid reads it: the full trace has it, the sampled one not.
    EXPECT_EQ(full.ObservedAt(-20, 0.1), n == 2) << n;
  }
}

TEST(ShadowRuleTest, AccumulationOnlyAddsCellsTheKeyframeDoesNotHide) {
  // Keyframe: the wall scene. Earlier sweeps from 3 and 6 m behind, with
  // ground everywhere (the wall was not there for them, say it moved): the
  // wall's shadow stays, cells behind the keyframe LiDAR are added.
  const std::vector<Eigen::Vector3f> wall = WallScene();
  const Eigen::Vector3d origin(0, 0, 1.8);
  std::vector<std::vector<Eigen::Vector3f>> earlier;
  std::vector<SweepView> sweeps = {{wall, geom::Rigid3::Identity(), origin}};
  for (double back : {3.0, 6.0}) earlier.push_back(GroundFan(Eigen::Vector3d(-back, 0, 1.8), true));
  for (std::size_t i = 0; i < earlier.size(); ++i)
    sweeps.push_back({earlier[i], geom::Rigid3::Identity(), Eigen::Vector3d(-3.0 * (i + 1), 0, 1.8)});
  const ObservationGrid one = TraceObservations({sweeps.data(), 1}, TraceOptions{}, nullptr);
  const ObservationGrid all = TraceObservations(sweeps, TraceOptions{}, nullptr);
  std::size_t added = 0;
  for (std::size_t i = 0; i < one.observed.size(); ++i) {
    ASSERT_LE(one.observed[i], all.observed[i]) << i;
    added += all.observed[i] > one.observed[i];
  }
  EXPECT_GT(added, 1000u);
  for (double x = 10.1; x < 30; x += 0.5) EXPECT_FALSE(all.ObservedAt(x, 0.1)) << x;
  EXPECT_TRUE(all.ObservedAt(-10, 0));
}

TEST(ObservedMaskTest, SamplesCameraCellsThroughTheBevAffine) {
  const std::vector<Eigen::Vector3f> points = WallScene();
  // World = LiDAR frame here; camera 1 m ahead of the LiDAR looking along +x.
  geom::Rigid3 world_from_camera = geom::Rigid3::Identity();
  world_from_camera.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  world_from_camera.translation() = Eigen::Vector3d(1, 0, 1.5);
  const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d(0, 0, 1.8)};
  const ObservationGrid grid = TraceObservations({&sweep, 1}, GroundTrace(), nullptr);
  const GridSpec spec;
  const Mask observed =
      ObservedMask(grid, spec, geom::WorldFromBevAffine(world_from_camera), CellPoint::kCenter);
  // Camera (x, z) -> world (1 + z, -x). Column 100 has centre x = 0.125
  // (world y = -0.125). Row r has centre z = 1.125 + r / 4: world x = 2.125 + r / 4.
  EXPECT_EQ(observed.at(20, 100), 1);       // world x 7.125, before the wall
  EXPECT_EQ(observed.at(60, 100), 0);       // world x 17.125, behind it
  EXPECT_EQ(observed.at(60, 100 - 36), 1);  // x = -8.875 -> world y 8.875, beside it
}

}  // namespace
}  // namespace bev::visibility

namespace bev::visibility {
namespace {

TEST(SampledGridWalkTest, VisitsExactlyTheCellsOfTheCheckedWalk) {
  // The walk skips its per-cell bounds test on rows whose ends lie inside,
  // and interleaves up to four such rows; against the plainly checked walk,
  // row by row, on grids that reach past the trace grid's edges, end exactly
  // on them, or lie well inside, at random yaws: the same cells, each once.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> angle(-std::numbers::pi, std::numbers::pi);
  std::uniform_real_distribution<double> offset(-30, 30);
  ObservationGrid grid;
  grid.size = 240;  // 60 m at 0.25 m
  grid.x_min_m = -30, grid.y_min_m = -30, grid.resolution_m = 0.25;
  int rows_partly_outside = 0, visits = 0;
  for (int trial = 0; trial < 200; ++trial) {
    GridSpec spec;
    spec.resolution_m = trial % 2 == 0 ? 0.5 : 0.25;
    spec.cols = 40 + trial % 37;
    spec.rows = 30 + trial % 23;
    spec.x_min_m = trial % 5 == 0 ? -30 : offset(rng);  // some exactly on the edge
    spec.z_min_m = trial % 7 == 0 ? -30 : offset(rng);
    geom::Affine2 world_from_bev;
    const double a = trial % 3 == 0 ? 0.0 : angle(rng);  // axis-aligned rows end on cell borders
    world_from_bev.linear << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
    const CellPoint point = trial % 4 == 0 ? CellPoint::kCorner : CellPoint::kCenter;
    std::vector<std::array<long, 3>> got, want;
    ForEachSampledGridCell(grid, spec, world_from_bev, point, {}, [&](std::size_t i, int col, int row) {
      got.push_back({static_cast<long>(i), col, row});
    });
    // The checked walk: the same running sums, every cell tested.
    const double o = point == CellPoint::kCenter ? 0.5 : 0.0;
    const Eigen::Vector2d step = world_from_bev.linear.col(0) * spec.resolution_m;
    for (int row = 0; row < spec.rows; ++row) {
      const Eigen::Vector2d w = world_from_bev(
          geom::Point2(spec.x_min_m + o * spec.resolution_m, spec.z_min_m + (row + o) * spec.resolution_m));
      const double inv_res = 1.0 / grid.resolution_m;
      double gx = (w.x() - grid.x_min_m) * inv_res, gy = (w.y() - grid.y_min_m) * inv_res;
      const double dgx = step.x() * inv_res, dgy = step.y() * inv_res;
      int inside = 0;
      for (int col = 0; col < spec.cols; ++col, gx += dgx, gy += dgy)
        if (gx >= 0 && gx < grid.size && gy >= 0 && gy < grid.size) {
          want.push_back({static_cast<long>(row) * spec.cols + col, static_cast<int>(gx), static_cast<int>(gy)});
          ++inside;
        }
      rows_partly_outside += inside > 0 && inside < spec.cols;
    }
    std::sort(got.begin(), got.end());  // by index: the checked walk's order
    ASSERT_EQ(got, want) << "trial " << trial;
    visits += static_cast<int>(got.size());
  }
  EXPECT_GT(rows_partly_outside, 100);  // the slow path was exercised
  EXPECT_GT(visits, 100000);
}


// A busy street for a spinning 32-beam LiDAR at `sensor` (world frame,
// 1.84 m above flat ground z = 0): 1085 columns from -30 to +10 degrees,
// each ray ending at its nearest hit among the ground, `boxes` (the cars,
// vans and buses around it) and a building front 8 m high whose distance
// changes every 3 degrees; rays that hit nothing return nothing. Returns in
// the frame of a sensor yawed by `yaw` (so the sweep's pose is exercised),
// with 1 cm of range noise. firing_spread_rad > 0 turns a column's beams
// apart by up to that, as a real LiDAR's firing spreads while it spins (the
// beams in an interleaved order).
struct StreetBox {
  double cx, cy, yaw, length, width, height;
};

std::vector<StreetBox> StreetBoxes(std::mt19937* rng, int n) {
  std::uniform_real_distribution<double> pos(-60, 60), yaw(-std::numbers::pi, std::numbers::pi);
  std::uniform_int_distribution<int> kind(0, 9);
  std::vector<StreetBox> boxes;
  while (static_cast<int>(boxes.size()) < n) {
    const double x = pos(*rng), y = pos(*rng);
    if (std::hypot(x, y) < 4) continue;  // not on the ego car
    const int k = kind(*rng);
    const double length = k < 7 ? 4.5 : (k < 9 ? 6.0 : 12.0), width = k < 7 ? 1.9 : 2.5;
    const double height = k < 7 ? 1.6 : (k < 9 ? 2.4 : 3.4);
    boxes.push_back({x, y, yaw(*rng), length, width, height});
  }
  return boxes;
}

std::vector<Eigen::Vector3f> StreetSweep(const std::vector<StreetBox>& boxes,
                                         const Eigen::Vector3d& sensor, double yaw, unsigned seed,
                                         double firing_spread_rad = 0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> building(18, 70), noise(-0.01, 0.01);
  std::vector<double> building_at(120);
  for (double& d : building_at) d = building(rng);
  const Eigen::Matrix3d local_from_world =
      Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix().transpose();
  std::vector<Eigen::Vector3f> points;
  constexpr int kColumns = 1085;
  for (int c = 0; c < kColumns; ++c) {
    const double column_az = 2 * std::numbers::pi * c / kColumns;
    const double wall = building_at[static_cast<std::size_t>(c * 120 / kColumns)];
    for (int b = 0; b < 32; ++b) {
      const double az = column_az + firing_spread_rad * ((5 * b) % 8) / 7;
      const double el = (-30.0 + 40.0 * b / 31) * std::numbers::pi / 180;
      const Eigen::Vector3d d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      double t = std::numeric_limits<double>::infinity();
      if (d.z() < 0) t = -sensor.z() / d.z();
      const double t_wall = wall / std::cos(el);
      if (sensor.z() + t_wall * d.z() < 8) t = std::min(t, t_wall);
      for (const StreetBox& box : boxes) {
        // Slabs in the box's frame.
        const double cy = std::cos(box.yaw), sy = std::sin(box.yaw);
        const Eigen::Vector3d o(cy * (sensor.x() - box.cx) + sy * (sensor.y() - box.cy),
                                -sy * (sensor.x() - box.cx) + cy * (sensor.y() - box.cy), sensor.z());
        const Eigen::Vector3d v(cy * d.x() + sy * d.y(), -sy * d.x() + cy * d.y(), d.z());
        const Eigen::Vector3d lo(-box.length / 2, -box.width / 2, 0), hi(box.length / 2, box.width / 2, box.height);
        double t0 = 0, t1 = t;
        for (int i = 0; i < 3 && t0 <= t1; ++i) {
          if (v[i] == 0) {
            if (o[i] < lo[i] || o[i] > hi[i]) t1 = -1;
            continue;
          }
          double a = (lo[i] - o[i]) / v[i], z = (hi[i] - o[i]) / v[i];
          if (a > z) std::swap(a, z);
          t0 = std::max(t0, a), t1 = std::min(t1, z);
        }
        if (t0 <= t1 && t0 < t) t = t0;
      }
      if (!std::isfinite(t)) continue;  // sky
      const Eigen::Vector3d hit = d * (t + noise(rng));
      points.push_back((local_from_world * hit).cast<float>());
    }
  }
  return points;
}

// The first `count` boxes of the street as the keyframe's annotations.
std::vector<ObstacleBox> Annotated(const std::vector<StreetBox>& street, std::size_t count) {
  std::vector<ObstacleBox> annotated;
  for (std::size_t i = 0; i < count; ++i) {
    const StreetBox& b = street[i];
    ObstacleBox box;
    const double c = std::cos(b.yaw), s = std::sin(b.yaw);
    const double corners[4][2] = {{1, 1}, {-1, 1}, {-1, -1}, {1, -1}};
    for (int k = 0; k < 4; ++k) {
      const double u = corners[k][0] * b.length / 2, v = corners[k][1] * b.width / 2;
      box.footprint_world[k] = {b.cx + c * u - s * v, b.cy + s * u + c * v};
    }
    box.bottom_z_m = 0, box.top_z_m = b.height;
    annotated.push_back(box);
  }
  return annotated;
}

void ExpectSameTrace(std::span<const SweepView> sweeps, TraceOptions options, const char* what) {
  options.code = TraceCode::kBaseline;
  TraceStats baseline_stats, fastest_stats;
  const ObservationGrid baseline = TraceObservations(sweeps, options, &baseline_stats);
  options.code = TraceCode::kFastest;
  const ObservationGrid fastest = TraceObservations(sweeps, options, &fastest_stats);
  EXPECT_EQ(baseline.observed, fastest.observed) << what;
  ASSERT_EQ(baseline.sampled.size(), fastest.sampled.size()) << what;
  for (std::size_t g = 0; g < baseline.sampled.size(); ++g) {
    const Mask& a = baseline.sampled[g];
    const Mask& b = fastest.sampled[g];
    ASSERT_EQ(a.size(), b.size()) << what;
    EXPECT_TRUE(std::equal(a.data(), a.data() + a.size(), b.data())) << what << ", grid " << g;
  }
  EXPECT_EQ(baseline_stats.num_traced, fastest_stats.num_traced) << what;
  EXPECT_EQ(baseline_stats.num_rays, fastest_stats.num_rays) << what;
}

// A busy street, three sweeps 0.5 m apart yawed 0.2 rad, and a camera rig's
// six grids around the sensor (and one reaching off the trace, one sampled at
// corners).
struct CameraRigScene {
  std::vector<ObstacleBox> annotated;
  std::vector<std::vector<Eigen::Vector3f>> points;
  std::vector<SweepView> sweeps;
  std::vector<SampledGrid> grids;
};
CameraRigScene MakeCameraRigScene() {
  CameraRigScene scene;
  std::mt19937 rng(12);
  const std::vector<StreetBox> street = StreetBoxes(&rng, 150);
  scene.annotated = Annotated(street, street.size());
  for (int i = 0; i < 3; ++i)
    scene.points.push_back(StreetSweep(street, Eigen::Vector3d(-0.5 * i, 0, 1.84), 0.2, 200 + i));
  for (int i = 0; i < 3; ++i) {
    geom::Rigid3 world_from_sensor = geom::Rigid3::Identity();
    world_from_sensor.linear() = Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    world_from_sensor.translation() = Eigen::Vector3d(-0.5 * i, 0, 1.84);
    scene.sweeps.push_back({scene.points[i], world_from_sensor, Eigen::Vector3d::Zero()});
  }
  // Camera x right, z forward: world = camera + x * right + z * forward.
  auto camera = [](double yaw, double forward_m) {
    const Eigen::Vector2d f(std::cos(yaw), std::sin(yaw)), right(std::sin(yaw), -std::cos(yaw));
    geom::Affine2 world_from_bev;
    world_from_bev.linear.col(0) = right;
    world_from_bev.linear.col(1) = f;
    world_from_bev.translation = forward_m * f;
    return world_from_bev;
  };
  for (double yaw_deg : {0.0, 55.0, -55.0, 110.0, -110.0, 180.0})
    scene.grids.push_back({GridSpec{}, camera(0.2 + yaw_deg * std::numbers::pi / 180, 1.5), CellPoint::kCenter});
  scene.grids.push_back({GridSpec{}, camera(1.0, 30.0), CellPoint::kCenter});  // half off the trace
  scene.grids.push_back({GridSpec{}, camera(-2.5, 0.5), CellPoint::kCorner});
  return scene;
}

// The rig's grids read the same masks whether every trace cell is classified
// or only each row's span of the cells they read; the rest then stays 0.
TEST(ShadowRuleTest, ClassifyingOnlyTheSampledRowsGivesTheSameMasks) {
  const CameraRigScene scene = MakeCameraRigScene();
  const std::vector<SampledGrid>& grids = scene.grids;
  TraceOptions every_cell;
  every_cell.keyframe_boxes = scene.annotated;
  every_cell.sampled_grids = grids;
  TraceOptions rows_only = every_cell;
  rows_only.classify_only_sampled_rows = true;
  for (const std::size_t n : {1u, 3u}) {
    const std::span<const SweepView> used(scene.sweeps.data(), n);
    const ObservationGrid full = TraceObservations(used, every_cell, nullptr);
    const ObservationGrid rows = TraceObservations(used, rows_only, nullptr);
    ASSERT_EQ(full.sampled.size(), grids.size());
    ASSERT_EQ(rows.sampled.size(), grids.size());
    for (std::size_t g = 0; g < grids.size(); ++g) {
      const Mask& a = full.sampled[g];
      const Mask& b = rows.sampled[g];
      EXPECT_TRUE(std::equal(a.data(), a.data() + a.size(), b.data())) << n << " sweeps, grid " << g;
    }
    const auto seen = [](const ObservationGrid& o) { return std::count(o.observed.begin(), o.observed.end(), 1); };
    EXPECT_LT(seen(rows), seen(full)) << "cells no grid reads were left unclassified";
    ExpectSameTrace(used, rows_only, "only the sampled rows");
  }
}

// Grids that read only some cells of each row (SampledGrid::cells_read: the
// cameras' fields of view, rows left out, spans past the grid's edges) get
// exactly the full masks' cells there and 0 elsewhere, on every code path:
// the camera grids through the full trace, an ego grid at 0.5 m through the
// sparse one.
TEST(ShadowRuleTest, ReadingSomeCellsGivesTheirValuesAndZeroElsewhere) {
  const CameraRigScene scene = MakeCameraRigScene();
  std::vector<SampledGrid> grids = scene.grids;
  std::vector<std::vector<ColumnSpan>> spans;
  for (std::size_t g = 0; g < grids.size(); ++g) {
    const double fu = g == 6 ? 800 : 1266;  // a wider camera too
    spans.push_back(FieldOfViewSpans(grids[g].spec, fu, 816, 1600, grids[g].point));
  }
  for (std::size_t r = 0; r < spans[7].size(); ++r)  // rows left out, and spans past the edges
    spans[7][r] = r % 3 == 0 ? ColumnSpan{0, 0} : r % 3 == 1 ? ColumnSpan{-5, 7} : ColumnSpan{150, 400};
  GridSpec ego;
  ego.x_min_m = -50, ego.z_min_m = -50, ego.resolution_m = 0.5, ego.rows = 200, ego.cols = 200;
  geom::Affine2 world_from_ego;
  world_from_ego.linear << std::cos(0.2), -std::sin(0.2), std::sin(0.2), std::cos(0.2);
  std::vector<ColumnSpan> ego_spans(ego.rows);
  for (int r = 0; r < ego.rows; ++r) ego_spans[r] = {r / 2, ego.cols - r / 3};
  for (std::size_t g = 0; g < grids.size(); ++g) grids[g].cells_read = spans[g];
  const SampledGrid ego_all{ego, world_from_ego, CellPoint::kCenter};
  SampledGrid ego_some = ego_all;
  ego_some.cells_read = ego_spans;

  const auto expect_read = [](const Mask& all, const Mask& some, std::span<const ColumnSpan> read,
                              const std::string& what) {
    ASSERT_EQ(all.size(), some.size()) << what;
    int in_span = 0, differ = 0;
    for (int r = 0; r < all.spec().rows; ++r)
      for (int c = 0; c < all.spec().cols; ++c) {
        const bool read_here = c >= read[r].begin && c < read[r].end;
        in_span += read_here;
        differ += some.row_data(r)[c] != (read_here ? all.row_data(r)[c] : 0);
      }
    EXPECT_GT(in_span, 0) << what;
    EXPECT_EQ(differ, 0) << what;
  };
  for (const std::size_t n : {1u, 3u}) {
    const std::span<const SweepView> used(scene.sweeps.data(), n);
    TraceOptions all, some;
    all.keyframe_boxes = some.keyframe_boxes = scene.annotated;
    all.sampled_grids = scene.grids;
    some.sampled_grids = grids;
    some.classify_only_sampled_rows = true;
    const ObservationGrid full = TraceObservations(used, all, nullptr);
    const ObservationGrid read = TraceObservations(used, some, nullptr);
    ASSERT_EQ(read.sampled.size(), grids.size());
    for (std::size_t g = 0; g < grids.size(); ++g)
      expect_read(full.sampled[g], read.sampled[g], spans[g], std::to_string(n) + " sweeps, grid " + std::to_string(g));
    ExpectSameTrace(used, some, "camera grids reading some cells");

    TraceOptions ego_options;
    ego_options.keyframe_boxes = scene.annotated;
    ego_options.half_extent_m = 50 * std::numbers::sqrt2 + 0.25;
    ego_options.sampled_grids = {&ego_all, 1};
    const ObservationGrid ego_full = TraceObservations(used, ego_options, nullptr);
    ego_options.sampled_grids = {&ego_some, 1};
    const ObservationGrid ego_read = TraceObservations(used, ego_options, nullptr);
    ASSERT_TRUE(ego_read.observed.empty()) << "the ego grid takes the sparse path";
    expect_read(ego_full.sampled[0], ego_read.sampled[0], ego_spans, std::to_string(n) + " sweeps, ego grid");
    ExpectSameTrace(used, ego_options, "an ego grid reading some cells");
  }
}

TEST(TraceCodeTest, Avx2AndBaselineGiveTheSameBits) {
  if (!TraceHasAvx2Code()) GTEST_SKIP() << "this CPU has no AVX2: the trace has one code path here";
  // 150 boxes around the car, 100 of them annotated (the keyframe's boxes);
  // the keyframe and two earlier sweeps 0.4 and 0.8 m back, yawed.
  std::mt19937 rng(11);
  const std::vector<StreetBox> street = StreetBoxes(&rng, 150);
  const std::vector<ObstacleBox> annotated = Annotated(street, 100);
  std::vector<std::vector<Eigen::Vector3f>> points;
  std::vector<SweepView> sweeps;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d sensor(-0.4 * i, 0.05 * i, 1.84);
    const double yaw = 0.3 + 0.02 * i;
    points.push_back(StreetSweep(street, sensor, yaw, 100 + i));
  }
  for (int i = 0; i < 3; ++i) {
    geom::Rigid3 world_from_sensor = geom::Rigid3::Identity();
    world_from_sensor.linear() = Eigen::AngleAxisd(0.3 + 0.02 * i, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    world_from_sensor.translation() = Eigen::Vector3d(-0.4 * i, 0.05 * i, 1.84);
    sweeps.push_back({points[i], world_from_sensor, Eigen::Vector3d::Zero()});
  }
  ASSERT_GT(points[0].size(), 25000u);

  TraceOptions options;
  options.keyframe_boxes = annotated;
  const ObservationGrid keyframe = TraceObservations({sweeps.data(), 1}, options, nullptr);
  // The street is busy: buildings and cars hide most of the 120 m grid, not all.
  const double seen = std::count(keyframe.observed.begin(), keyframe.observed.end(), 1) /
                      static_cast<double>(keyframe.observed.size());
  EXPECT_GT(seen, 0.1);
  EXPECT_LT(seen, 0.8);

  ExpectSameTrace({sweeps.data(), 1}, options, "keyframe, every cell");
  ExpectSameTrace(sweeps, options, "three sweeps, every cell");
  // An ego grid at 0.5 m, yawed with the car: only its cells are classified.
  GridSpec ego;
  ego.x_min_m = -50, ego.z_min_m = -50, ego.resolution_m = 0.5, ego.rows = 200, ego.cols = 200;
  geom::Affine2 world_from_ego;
  world_from_ego.linear << std::cos(0.3), -std::sin(0.3), std::sin(0.3), std::cos(0.3);
  const SampledGrid sampled{ego, world_from_ego, CellPoint::kCenter};
  TraceOptions ego_options = options;
  ego_options.half_extent_m = 50 * std::numbers::sqrt2 + 0.25;
  ego_options.sampled_grids = {&sampled, 1};
  ExpectSameTrace(sweeps, ego_options, "three sweeps, the ego grid's cells");
}

// The trace groups a sweep's returns by azimuth bin one of two ways, by how
// they come: runs of consecutive returns (a synthetic column's share a bin)
// or a counting sort (a real sweep's firings spread over bins). The same
// busy street in firing order and shuffled takes each way, and the two must
// see the same cells.
TEST(ShadowRuleTest, ReturnsInAnyOrderGiveTheSameTrace) {
  std::mt19937 rng(5);
  const std::vector<StreetBox> street = StreetBoxes(&rng, 120);
  const Eigen::Vector3d sensor(0, 0, 1.84);
  const std::vector<Eigen::Vector3f> ordered = StreetSweep(street, sensor, 0.3, 21);
  std::vector<Eigen::Vector3f> shuffled = ordered;
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  geom::Rigid3 world_from_sensor = geom::Rigid3::Identity();
  world_from_sensor.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  world_from_sensor.translation() = sensor;
  TraceOptions options;
  const std::vector<ObstacleBox> annotated = Annotated(street, 80);
  options.keyframe_boxes = annotated;
  TraceStats ordered_stats, shuffled_stats;
  const SweepView a{ordered, world_from_sensor, Eigen::Vector3d::Zero()};
  const SweepView b{shuffled, world_from_sensor, Eigen::Vector3d::Zero()};
  const ObservationGrid in_order = TraceObservations({&a, 1}, options, &ordered_stats);
  const ObservationGrid out_of_order = TraceObservations({&b, 1}, options, &shuffled_stats);
  const double seen = std::count(in_order.observed.begin(), in_order.observed.end(), 1) /
                      static_cast<double>(in_order.observed.size());
  EXPECT_GT(seen, 0.1);
  EXPECT_LT(seen, 0.8);
  EXPECT_EQ(in_order.observed, out_of_order.observed);
  EXPECT_EQ(ordered_stats.num_traced, shuffled_stats.num_traced);
  EXPECT_EQ(ordered_stats.num_rays, shuffled_stats.num_rays);
}

// A nuScenes .pcd.bin's returns as points.
std::vector<Eigen::Vector3f> PcdBinPoints(const std::filesystem::path& path) {
  std::vector<Eigen::Vector3f> points;
  for (const auto& [x, y, z] : testing::PcdBinXyz(path)) points.emplace_back(x, y, z);
  return points;
}

// The real nuScenes sweep of the fixtures: a firing's returns spread over
// several azimuth bins and many small shadows per bin (windows of up to two
// dozen intervals to unite, which the synthetic streets rarely make).
TEST(TraceCodeTest, Avx2AndBaselineGiveTheSameBitsOnTheRealSweep) {
  if (!TraceHasAvx2Code()) GTEST_SKIP() << "this CPU has no AVX2: the trace has one code path here";
  BEV_REQUIRE_FIXTURE(path, "nuscenes-real-sample/samples/LIDAR_TOP/"
                            "n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin");
  const std::vector<Eigen::Vector3f> points = PcdBinPoints(path);
  ASSERT_EQ(points.size(), 34688u);
  const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d::Zero()};
  ExpectSameTrace({&sweep, 1}, TraceOptions{}, "the real sweep, every cell");
}

// Two ways of uniting each azimuth bin's window of shadows (WindowUnion)
// must see the same cells. A real sweep's windows hold a dozen intervals (its
// firings spread over bins, its trees and poles cast many shadows), a
// synthetic street's none to three: a street with 400 poles and its firings
// spread over 2.8 mrad makes the first kind, the plain street the second,
// and the real sweep of the fixtures is the first kind itself. The keyframe's
// boxes (spilling into the windows' unions) and an earlier sweep too, in
// both codes.
TEST(ShadowRuleTest, WindowsUnitedInStartOrderOrEachAloneSeeTheSameCells) {
  std::mt19937 rng(17);
  std::vector<StreetBox> street = StreetBoxes(&rng, 120);
  std::uniform_real_distribution<double> pos(-40, 40);
  while (street.size() < 520) {
    const double x = pos(rng), y = pos(rng);
    if (std::hypot(x, y) > 3) street.push_back({x, y, 0, 0.3, 0.3, 3.0});  // poles
  }
  const std::vector<ObstacleBox> annotated = Annotated(street, 80);
  const auto world_from = [](const Eigen::Vector3d& sensor, double yaw) {
    geom::Rigid3 pose = geom::Rigid3::Identity();
    pose.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    pose.translation() = sensor;
    return pose;
  };
  const Eigen::Vector3d sensor(0, 0, 1.84), earlier(-0.5, 0, 1.84);
  const std::vector<Eigen::Vector3f> spread = StreetSweep(street, sensor, 0.3, 31, 0.0028);
  const std::vector<Eigen::Vector3f> spread_earlier = StreetSweep(street, earlier, 0.3, 32, 0.0028);
  const std::vector<Eigen::Vector3f> plain = StreetSweep(street, sensor, 0.3, 33);
  const std::vector<SweepView> spread_sweeps = {{spread, world_from(sensor, 0.3), Eigen::Vector3d::Zero()},
                                                {spread_earlier, world_from(earlier, 0.3), Eigen::Vector3d::Zero()}};
  const SweepView plain_sweep{plain, world_from(sensor, 0.3), Eigen::Vector3d::Zero()};

  const auto expect_same = [&](std::span<const SweepView> sweeps, const char* what) {
    TraceOptions each, in_start_order;
    each.keyframe_boxes = in_start_order.keyframe_boxes = annotated;
    each.window_union = WindowUnion::kEachWindow;
    in_start_order.window_union = WindowUnion::kInStartOrder;
    const ObservationGrid a = TraceObservations(sweeps, each, nullptr);
    const ObservationGrid b = TraceObservations(sweeps, in_start_order, nullptr);
    const double seen = std::count(a.observed.begin(), a.observed.end(), 1) / static_cast<double>(a.observed.size());
    EXPECT_GT(seen, 0.05) << what;
    EXPECT_LT(seen, 0.8) << what;
    EXPECT_EQ(a.observed, b.observed) << what;
    if (TraceHasAvx2Code()) {
      ExpectSameTrace(sweeps, each, what);
      ExpectSameTrace(sweeps, in_start_order, what);
    }
  };
  expect_same({spread_sweeps.data(), 1}, "spread firings, poles");
  expect_same(spread_sweeps, "spread firings, poles, two sweeps");
  expect_same({&plain_sweep, 1}, "the plain street");

  const auto path = testing::FixturePath(
      "nuscenes-real-sample/samples/LIDAR_TOP/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin");
  if (!path) GTEST_SKIP() << "the real nuScenes fixture is absent: its sweep was not compared";
  const std::vector<Eigen::Vector3f> points = PcdBinPoints(*path);
  const SweepView real{points, geom::Rigid3::Identity(), Eigen::Vector3d::Zero()};
  expect_same({&real, 1}, "the real sweep");
}

}  // namespace
}  // namespace bev::visibility
