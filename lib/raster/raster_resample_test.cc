#include "raster/raster_resample.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>
#include <vector>

namespace bev::raster {
namespace {

// Solves the interpolation conditions (c[k-1] + 4 c[k] + c[k+1]) / 6 = s[k]
// with the mirror rule c[-1] = c[1], c[n] = c[n-2] as one dense system.
Eigen::VectorXd SolveInterpolationSystem(const std::vector<double>& samples) {
  const int n = static_cast<int>(samples.size());
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
  for (int k = 0; k < n; ++k) {
    a(k, k) += 4.0 / 6.0;
    a(k, k == 0 ? 1 : k - 1) += 1.0 / 6.0;
    a(k, k == n - 1 ? n - 2 : k + 1) += 1.0 / 6.0;
  }
  return a.fullPivLu().solve(Eigen::Map<const Eigen::VectorXd>(samples.data(), n));
}

TEST(CubicSplinePrefilterTest, TwoSamplesByHand) {
  // n = 2 mirrors to ... s1 s0 s1 s0 ...: (4 c0 + 2 c1) / 6 = 1, (2 c0 + 4 c1) / 6 = 0
  // gives c0 = 2, c1 = -1.
  std::vector<double> line = {1.0, 0.0};
  CubicSplinePrefilter(line);
  EXPECT_NEAR(line[0], 2.0, 1e-12);
  EXPECT_NEAR(line[1], -1.0, 1e-12);
}

TEST(CubicSplinePrefilterTest, ThreeSamplesByHand) {
  // s = (0, 1, 0): 4c0 + 2c1 = 0, c0 + 4c1 + c2 = 6, 2c1 + 4c2 = 0 -> c0 = c2 = -1, c1 = 2.
  std::vector<double> line = {0.0, 1.0, 0.0};
  CubicSplinePrefilter(line);
  EXPECT_NEAR(line[0], -1.0, 1e-12);
  EXPECT_NEAR(line[1], 2.0, 1e-12);
  EXPECT_NEAR(line[2], -1.0, 1e-12);
}

TEST(CubicSplinePrefilterTest, MatchesDirectSolveShortAndLong) {
  std::mt19937 rng(42);
  std::uniform_int_distribution<int> value(0, 1);
  // 7 and 20 use the exact causal start, 40 and 300 the truncated one.
  for (int n : {4, 7, 20, 40, 300}) {
    SCOPED_TRACE(n);
    std::vector<double> samples(n);
    for (double& s : samples) s = value(rng);
    std::vector<double> line = samples;
    CubicSplinePrefilter(line);
    const Eigen::VectorXd expected = SolveInterpolationSystem(samples);
    for (int k = 0; k < n; ++k) EXPECT_NEAR(line[k], expected[k], 1e-12) << k;
  }
}

RasterView View(const std::vector<std::uint8_t>& values, int rows, int cols,
                const Eigen::Matrix3d& pixel_from_world = Eigen::Matrix3d::Identity()) {
  return RasterView{rows, cols, values, pixel_from_world};
}

TEST(PreparedSplineRasterTest, InterpolatesSamplesAndIsZeroOutside) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> value(0, 1);
  const int rows = 9, cols = 13;
  std::vector<std::uint8_t> values(rows * cols);
  for (auto& v : values) v = static_cast<std::uint8_t>(value(rng));
  const PreparedSplineRaster spline(View(values, rows, cols));
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c)
      EXPECT_NEAR(spline.Evaluate(r, c), values[r * cols + c], 1e-12) << r << "," << c;
  // Each 2-D coefficient column solves the 1-D system of the row-filtered data.
  // mode='constant': nothing beyond the outermost centres.
  EXPECT_EQ(spline.Evaluate(-0.01, 3), 0.0);
  EXPECT_EQ(spline.Evaluate(3, cols - 1 + 1e-9), 0.0);
}

TEST(PreparedSplineRasterTest, SeparableCoefficientsMatchDirectSolve) {
  // c = A^-1 S A^-T for the tridiagonal A of each axis.
  const int rows = 5, cols = 6;
  std::vector<std::uint8_t> values = {0, 1, 1, 0, 0, 1,  //
                                      1, 1, 0, 0, 1, 1,  //
                                      0, 0, 0, 1, 1, 0,  //
                                      1, 0, 1, 0, 1, 0,  //
                                      1, 1, 1, 1, 0, 0};
  const PreparedSplineRaster spline(View(values, rows, cols));
  auto system = [](int n) {
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
    for (int k = 0; k < n; ++k) {
      a(k, k) += 4.0 / 6.0;
      a(k, k == 0 ? 1 : k - 1) += 1.0 / 6.0;
      a(k, k == n - 1 ? n - 2 : k + 1) += 1.0 / 6.0;
    }
    return a;
  };
  Eigen::MatrixXd s(rows, cols);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) s(r, c) = values[r * cols + c];
  const Eigen::MatrixXd expected =
      system(rows).inverse() * s * system(cols).inverse().transpose();
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) EXPECT_NEAR(spline.coefficient(r, c), expected(r, c), 1e-12);
}

TEST(PreparedSplineRasterTest, ReproducesLinearRampAwayFromEdges) {
  // Cubic B-splines reproduce linear functions; the mirror boundary disturbs
  // that only by |sqrt(3) - 2|^distance from the edge.
  const int rows = 3, cols = 80;
  std::vector<std::uint8_t> values(rows * cols);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) values[r * cols + c] = static_cast<std::uint8_t>(c);
  const PreparedSplineRaster spline(View(values, rows, cols));
  for (double c : {30.3, 40.5, 49.99}) EXPECT_NEAR(spline.Evaluate(1.25, c), c, 1e-9) << c;
}

// A 300 x 300 raster, 1 m per pixel, pixel = world - (1000, 2000); drivable
// pixels rows 100..199, cols 50..149. Between two pixel centres the step is
// crossed at x.5, so the drivable region in pixel coordinates is
// [49.5, 149.5] x [99.5, 199.5] for bilinear and spline (by symmetry of the
// step), half-open for nearest.
struct Scene {
  std::vector<std::uint8_t> values = std::vector<std::uint8_t>(300 * 300, 0);
  Eigen::Matrix3d pixel_from_world;
  Eigen::Matrix3d world_from_bev;
  double cam_x = 1060.13, cam_y = 2090.27, heading_rad = 1.9;  // camera z towards
  Scene() {
    for (int r = 100; r < 200; ++r)
      for (int c = 50; c < 150; ++c) values[r * 300 + c] = 1;
    pixel_from_world << 1, 0, -1000, 0, 1, -2000, 0, 0, 1;
    const double fx = std::cos(heading_rad), fy = std::sin(heading_rad);  // forward
    // Right of the camera is forward turned clockwise: (fy, -fx).
    world_from_bev << fy, fx, cam_x, -fx, fy, cam_y, 0, 0, 1;
  }
  // The pixel (col, row) of BEV point (x, z), by trigonometry.
  Eigen::Vector2d Pixel(double x, double z) const {
    const double wx = cam_x + x * std::sin(heading_rad) + z * std::cos(heading_rad);
    const double wy = cam_y - x * std::cos(heading_rad) + z * std::sin(heading_rad);
    return {wx - 1000, wy - 2000};
  }
};

// 1 inside, 0 outside, -1 where the test does not judge: within `margin` of an
// edge, or within `corner_px` of both edges near a rectangle corner, where
// bilinear (1 px) and spline (3 px) values are products of two edge profiles
// and dip below 0.5.
int Expected(const Eigen::Vector2d& p, double corner_px) {
  const double col = p.x(), row = p.y();
  const double margin = 0.02;
  auto near = [&](double v, double edge, double m) { return std::abs(v - edge) < m; };
  if (near(col, 49.5, margin) || near(col, 149.5, margin) || near(row, 99.5, margin) ||
      near(row, 199.5, margin))
    return -1;
  if ((near(col, 49.5, corner_px) || near(col, 149.5, corner_px)) &&
      (near(row, 99.5, corner_px) || near(row, 199.5, corner_px)))
    return -1;
  return (col > 49.5 && col < 149.5 && row > 99.5 && row < 199.5) ? 1 : 0;
}

void ExpectMatches(const Mask& mask, const Scene& scene, CellPoint point, double corner_px) {
  const GridSpec& grid = mask.spec();
  int judged = 0, set = 0, unset = 0;
  for (int r = 0; r < grid.rows; ++r)
    for (int c = 0; c < grid.cols; ++c) {
      const double x = point == CellPoint::kCorner ? grid.CornerX(c) : grid.CenterX(c);
      const double z = point == CellPoint::kCorner ? grid.CornerZ(r) : grid.CenterZ(r);
      const int expected = Expected(scene.Pixel(x, z), corner_px);
      if (expected < 0) continue;
      ++judged;
      (expected ? set : unset)++;
      ASSERT_EQ(mask.at(r, c), expected)
          << "cell " << r << "," << c << " pixel " << scene.Pixel(x, z).transpose();
    }
  // The view must cross both kinds of cell and both edges to mean anything.
  EXPECT_GT(judged, 38000);
  EXPECT_GT(set, 5000);
  EXPECT_GT(unset, 5000);
}

TEST(ResampleRasterTest, KnownRasterAndPoseAllModes) {
  const Scene scene;
  const RasterView view = View(scene.values, 300, 300, scene.pixel_from_world);
  const GridSpec grid;
  for (CellPoint point : {CellPoint::kCenter, CellPoint::kCorner}) {
    SCOPED_TRACE(point == CellPoint::kCenter ? "centre" : "corner");
    SCOPED_TRACE("nearest, then bilinear, then spline");
    ExpectMatches(ResampleRaster(view, scene.world_from_bev, grid,
                                 {RasterSampling::kNearest, point, 0.5}),
                  scene, point, 0.0);
    ExpectMatches(ResampleRaster(view, scene.world_from_bev, grid,
                                 {RasterSampling::kBilinear, point, 0.5}),
                  scene, point, 1.0);
    const PreparedSplineRaster spline(view);
    ExpectMatches(ResampleSpline(spline, scene.world_from_bev, grid, point), scene, point, 3.0);
  }
}

// Bilinear sampling cell by cell as the header states it (pixel =
// pixel_from_bev * (x, z, 1), the 4 surrounding centres, 0 outside), against
// ResampleRaster's row-at-a-time interior path: views wholly inside the
// raster, across each of its edges and off it, on blobs of several values.
TEST(ResampleRasterTest, BilinearEqualsTheCellByCellRuleInsideAndAcrossEdges) {
  constexpr int kRows = 260, kCols = 240;
  std::vector<std::uint8_t> values(kRows * kCols, 0);
  std::mt19937 rng(11);
  for (int blob = 0; blob < 60; ++blob) {  // rectangles of one value, some noise
    const int r0 = rng() % kRows, c0 = rng() % kCols, h = 1 + rng() % 40, w = 1 + rng() % 40;
    const auto v = static_cast<std::uint8_t>(blob % 3 == 0 ? 1 : rng() % 256);
    for (int r = r0; r < std::min(kRows, r0 + h); ++r)
      for (int c = c0; c < std::min(kCols, c0 + w); ++c) values[r * kCols + c] = v;
  }
  for (int i = 0; i < 500; ++i) values[rng() % values.size()] = static_cast<std::uint8_t>(rng());
  Eigen::Matrix3d pixel_from_world;
  pixel_from_world << 1, 0, -500, 0, 1, -700, 0, 0, 1;
  const RasterView view{kRows, kCols, values, pixel_from_world};
  auto tap = [&](long r, long c) -> double {
    return r < 0 || c < 0 || r >= kRows || c >= kCols ? 0.0 : values[r * kCols + c];
  };
  const GridSpec grid;
  // Camera positions (pixels) and headings: inside, near each edge, outside.
  const double poses[][3] = {{120, 130, 0.3}, {60, 200, 2.2},  {5, 130, 1.0},    {235, 40, -2.0},
                             {130, 3, -1.4},  {130, 255, 1.6}, {-40, -40, 0.8}, {400, 400, 0.1}};
  int interior_cells = 0, edge_cells = 0;
  for (const auto& pose : poses)
    for (double threshold : {0.5, 99.5}) {
      const double fx = std::cos(pose[2]), fy = std::sin(pose[2]);
      Eigen::Matrix3d world_from_bev;
      world_from_bev << fy, fx, 500 + pose[0], -fx, fy, 700 + pose[1], 0, 0, 1;
      const Mask mask = ResampleRaster(view, world_from_bev, grid,
                                       {RasterSampling::kBilinear, CellPoint::kCenter, threshold});
      const Eigen::Matrix3d pixel_from_bev = pixel_from_world * world_from_bev;
      for (int row = 0; row < grid.rows; ++row)
        for (int col = 0; col < grid.cols; ++col) {
          const double x = grid.x_min_m + (col + 0.5) * grid.resolution_m;
          const double z = grid.z_min_m + (row + 0.5) * grid.resolution_m;
          const double pc = (pixel_from_bev(0, 1) * z + pixel_from_bev(0, 2)) + pixel_from_bev(0, 0) * x;
          const double pr = (pixel_from_bev(1, 1) * z + pixel_from_bev(1, 2)) + pixel_from_bev(1, 0) * x;
          double value = 0;
          if (pr > -1 && pc > -1 && pr < kRows && pc < kCols) {
            const long r = static_cast<long>(std::floor(pr)), c = static_cast<long>(std::floor(pc));
            const double fr = pr - r, fc = pc - c;
            const double t0 = tap(r, c), t1 = tap(r, c + 1), b0 = tap(r + 1, c), b1 = tap(r + 1, c + 1);
            value = t0 == t1 && t0 == b0 && t0 == b1
                        ? t0
                        : (1 - fr) * ((1 - fc) * t0 + fc * t1) + fr * ((1 - fc) * b0 + fc * b1);
            (pr >= 0 && pc >= 0 && pr < kRows - 1 && pc < kCols - 1 ? interior_cells : edge_cells)++;
          }
          ASSERT_EQ(mask.at(row, col), value >= threshold ? 1 : 0)
              << "pose " << pose[0] << "," << pose[1] << " threshold " << threshold << " cell "
              << row << "," << col;
        }
    }
  EXPECT_GT(interior_cells, 200000);
  EXPECT_GT(edge_cells, 1000);
}

TEST(ResampleRasterTest, CornerAndCentreSamplingDiffer) {
  // The half-cell shift must show along the rectangle's edges.
  const Scene scene;
  const RasterView view = View(scene.values, 300, 300, scene.pixel_from_world);
  const Mask centre = ResampleRaster(view, scene.world_from_bev, GridSpec{}, {});
  const Mask corner =
      ResampleRaster(view, scene.world_from_bev, GridSpec{}, {RasterSampling::kBilinear, CellPoint::kCorner, 0.5});
  int differ = 0;
  for (std::size_t i = 0; i < centre.size(); ++i) differ += centre.data()[i] != corner.data()[i];
  EXPECT_GT(differ, 100);
}

TEST(ResampleRasterTest, SplineRingingIsVisibleNearCorners) {
  // At a rectangle corner the spline is the product of two edge profiles, so
  // at the exact corner point (49.5, 99.5) it is 0.25, not 0.5.
  const Scene scene;
  const PreparedSplineRaster spline(View(scene.values, 300, 300, scene.pixel_from_world));
  EXPECT_NEAR(spline.Evaluate(99.5, 49.5), 0.25, 1e-9);
  EXPECT_NEAR(spline.Evaluate(150, 49.5), 0.5, 1e-9);
  EXPECT_NEAR(spline.Evaluate(150, 100), 1.0, 1e-9);
}

}  // namespace
}  // namespace bev::raster
