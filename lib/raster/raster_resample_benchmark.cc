#include <benchmark/benchmark.h>

#include <cmath>
#include <vector>

#include "raster/raster_resample.h"

namespace bev::raster {
namespace {

// A city-sized 0/1 raster: a grid of 14 m roads every 110 m.
std::vector<std::uint8_t> CityRaster(int size) {
  std::vector<std::uint8_t> values(static_cast<std::size_t>(size) * size, 0);
  for (int r = 0; r < size; ++r)
    for (int c = 0; c < size; ++c)
      values[static_cast<std::size_t>(r) * size + c] = (r % 110 < 14 || c % 110 < 14) ? 1 : 0;
  return values;
}

Eigen::Matrix3d WorldFromBev(double heading_rad) {
  const double fx = std::cos(heading_rad), fy = std::sin(heading_rad);
  Eigen::Matrix3d m;
  m << fy, fx, 1503.7, -fx, fy, 1498.2, 0, 0, 1;
  return m;
}

constexpr int kCitySize = 3000;

void BM_ResampleNearest(benchmark::State& state) {
  const std::vector<std::uint8_t> values = CityRaster(kCitySize);
  const RasterView view{kCitySize, kCitySize, values, Eigen::Matrix3d::Identity()};
  double heading = 0.1;
  for (auto _ : state) {
    Mask mask = ResampleRaster(view, WorldFromBev(heading += 0.01), GridSpec{},
                               {RasterSampling::kNearest, CellPoint::kCenter, 0.5});
    benchmark::DoNotOptimize(mask.data());
  }
  state.SetLabel("per label, 196x200 cells");
}
BENCHMARK(BM_ResampleNearest)->Unit(benchmark::kMicrosecond);

void BM_ResampleBilinear(benchmark::State& state) {
  const std::vector<std::uint8_t> values = CityRaster(kCitySize);
  const RasterView view{kCitySize, kCitySize, values, Eigen::Matrix3d::Identity()};
  double heading = 0.1;
  for (auto _ : state) {
    Mask mask = ResampleRaster(view, WorldFromBev(heading += 0.01), GridSpec{}, {});
    benchmark::DoNotOptimize(mask.data());
  }
  state.SetLabel("per label, 196x200 cells");
}
BENCHMARK(BM_ResampleBilinear)->Unit(benchmark::kMicrosecond);

void BM_ResampleSplineCompat(benchmark::State& state) {
  const std::vector<std::uint8_t> values = CityRaster(kCitySize);
  const PreparedSplineRaster spline({kCitySize, kCitySize, values, Eigen::Matrix3d::Identity()});
  double heading = 0.1;
  for (auto _ : state) {
    Mask mask = ResampleSpline(spline, WorldFromBev(heading += 0.01), GridSpec{});
    benchmark::DoNotOptimize(mask.data());
  }
  state.SetLabel("per label, 196x200 corners, prefilter excluded");
}
BENCHMARK(BM_ResampleSplineCompat)->Unit(benchmark::kMicrosecond);

// Once per city: the whole-raster B-spline prefilter.
void BM_PrepareSpline(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0));
  const std::vector<std::uint8_t> values = CityRaster(size);
  for (auto _ : state) {
    PreparedSplineRaster spline({size, size, values, Eigen::Matrix3d::Identity()});
    benchmark::DoNotOptimize(spline.coefficient(0, 0));
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * size * size);
}
BENCHMARK(BM_PrepareSpline)->Arg(1000)->Arg(3000)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace bev::raster

BENCHMARK_MAIN();
