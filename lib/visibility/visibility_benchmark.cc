#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "visibility/field_of_view.h"
#include "visibility/lidar_trace.h"
#include "testing/testing.h"
#include "visibility/roddick_occlusion.h"

namespace bev::visibility {
namespace {

// A nuScenes-like sweep in the LiDAR frame (sensor 1.84 m above flat ground):
// 32 beams from -30 to +10 degrees elevation, ~1085 azimuth steps (~34.7 k
// returns); downward beams hit the ground, the rest hit walls 15..45 m away.
std::vector<Eigen::Vector3f> NuScenesLikeSweep() {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> wall(15, 45);
  std::vector<Eigen::Vector3f> points;
  constexpr int kAzimuths = 1085;
  for (int a = 0; a < kAzimuths; ++a) {
    const double az = 2 * std::numbers::pi * a / kAzimuths;
    const double wall_range = wall(rng);
    for (int b = 0; b < 32; ++b) {
      const double el = (-30.0 + 40.0 * b / 31) * std::numbers::pi / 180;
      double range = wall_range;
      if (el < 0) range = std::min(wall_range, 1.84 / std::tan(-el));
      const double h = range * std::tan(el);
      points.emplace_back(static_cast<float>(range * std::cos(az)),
                          static_cast<float>(range * std::sin(az)), static_cast<float>(h));
    }
  }
  return points;
}

// The trace's code the second argument picks: 0 the fastest this CPU runs
// (the shadow rule's AVX2 where it has it), 1 the baseline (SSE2).
TraceCode CodeArg(const benchmark::State& state) {
  return state.range(1) == 1 ? TraceCode::kBaseline : TraceCode::kFastest;
}

// Arg 0: the default rule (shadow), 1: the ground trace (the rule before);
// then the code (CodeArg).
void BM_TraceObservations(benchmark::State& state) {
  const std::vector<Eigen::Vector3f> points = NuScenesLikeSweep();
  const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d::Zero()};
  TraceStats stats;
  TraceOptions options;
  if (state.range(0) == 1) options.rule = VisibilityRule::kGroundTrace;
  options.code = CodeArg(state);
  for (auto _ : state) {
    ObservationGrid grid = TraceObservations({&sweep, 1}, options, &stats);
    benchmark::DoNotOptimize(grid.observed.data());
  }
  state.counters["points"] = stats.num_points;
  state.counters["traced"] = stats.num_traced;
  state.counters["rays"] = stats.num_rays;
  state.counters["sweeps/s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_TraceObservations)
    ->Args({0, 0})->Args({0, 1})->Args({1, 0})
    ->Unit(benchmark::kMillisecond);

// The real nuScenes sweep of the fixtures (../shared/fixtures, 34.7 k returns
// in the LiDAR frame), whose structure the synthetic sweeps lack: a firing's
// returns spread over several 1 mrad azimuth bins (1.3 returns per run of one
// bin, against 24 in the bench city), and trees, poles and parked cars cast
// many shadows per bin. Skips when the fixtures are absent. Args: 0, the code
// (CodeArg), then how windows of shadows are united: 0 as the data chooses
// (in start order here), 1 each window alone (WindowUnion).
void BM_TraceRealNuScenesSweep(benchmark::State& state) {
  const auto path = testing::FixturePath(
      "nuscenes-real-sample/samples/LIDAR_TOP/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin");
  if (!path) {
    state.SkipWithError("the real nuScenes fixture is absent");
    return;
  }
  std::vector<Eigen::Vector3f> points;
  for (const auto& [x, y, z] : testing::PcdBinXyz(*path)) points.emplace_back(x, y, z);
  const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d::Zero()};
  TraceStats stats;
  TraceOptions options;
  options.code = CodeArg(state);
  if (state.range(2) == 1) options.window_union = WindowUnion::kEachWindow;
  for (auto _ : state) {
    ObservationGrid grid = TraceObservations({&sweep, 1}, options, &stats);
    benchmark::DoNotOptimize(grid.observed.data());
  }
  state.counters["points"] = stats.num_points;
  state.counters["sweeps/s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_TraceRealNuScenesSweep)
    ->Args({0, 0, 0})->Args({0, 1, 0})->Args({0, 0, 1})
    ->Unit(benchmark::kMillisecond);

// An ego label's trace (--preset lss): a 200 x 200 grid at 0.5 m around the
// sensor, whose corners 70.7 m away grow the trace to 143 m (573 x 573 cells
// at 0.25 m). Arg 0: every cell classified (no sampled grids, the rule
// before), 1: only the 40 k cells the ego grid reads, straight into its mask;
// then the code (CodeArg).
void BM_TraceEgoGrid(benchmark::State& state) {
  const std::vector<Eigen::Vector3f> points = NuScenesLikeSweep();
  const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d::Zero()};
  GridSpec ego;
  ego.x_min_m = -50, ego.z_min_m = -50, ego.resolution_m = 0.5, ego.rows = 200, ego.cols = 200;
  const SampledGrid sampled{ego, geom::Affine2{}, CellPoint::kCenter};
  TraceOptions options;
  options.half_extent_m = 50 * std::numbers::sqrt2 + 0.25;
  if (state.range(0) == 1) options.sampled_grids = {&sampled, 1};
  options.code = CodeArg(state);
  for (auto _ : state) {
    ObservationGrid grid = TraceObservations({&sweep, 1}, options, nullptr);
    // Arg 1: the trace wrote the ego mask itself.
    Mask observed = state.range(0) == 1
                        ? std::move(grid.sampled[0])
                        : ObservedMask(grid, ego, geom::Affine2{}, CellPoint::kCenter);
    benchmark::DoNotOptimize(observed.data());
  }
  state.counters["labels/s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_TraceEgoGrid)
    ->Args({0, 0})->Args({1, 0})->Args({1, 1})
    ->Unit(benchmark::kMillisecond);

// The keyframe and 9 earlier sweeps (--lidar-sweeps 9), each 0.4 m behind the
// next (8 m/s at 20 Hz); arg as above.
void BM_TraceTenSweeps(benchmark::State& state) {
  const std::vector<Eigen::Vector3f> points = NuScenesLikeSweep();
  std::vector<SweepView> sweeps;
  for (int i = 0; i < 10; ++i) {
    geom::Rigid3 world_from_points = geom::Rigid3::Identity();
    world_from_points.translation() = Eigen::Vector3d(-0.4 * i, 0, 0);
    sweeps.push_back({points, world_from_points, Eigen::Vector3d::Zero()});
  }
  TraceOptions options;
  if (state.range(0) == 1) options.rule = VisibilityRule::kGroundTrace;
  for (auto _ : state) {
    ObservationGrid grid = TraceObservations(sweeps, options, nullptr);
    benchmark::DoNotOptimize(grid.observed.data());
  }
}
BENCHMARK(BM_TraceTenSweeps)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// Per camera after the shared trace: sample the observed grid and the FoV.
void BM_ObservedMaskPerCamera(benchmark::State& state) {
  const std::vector<Eigen::Vector3f> points = NuScenesLikeSweep();
  const SweepView sweep{points, geom::Rigid3::Identity(), Eigen::Vector3d::Zero()};
  const ObservationGrid grid = TraceObservations({&sweep, 1}, TraceOptions{}, nullptr);
  geom::Rigid3 world_from_camera = geom::Rigid3::Identity();
  world_from_camera.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  const geom::Affine2 world_from_bev = geom::WorldFromBevAffine(world_from_camera);
  const GridSpec spec;
  for (auto _ : state) {
    Mask observed = ObservedMask(grid, spec, world_from_bev, CellPoint::kCenter);
    Mask fov = FieldOfViewMask(spec, 1266, 816, 1600, CellPoint::kCenter);
    benchmark::DoNotOptimize(observed.data());
    benchmark::DoNotOptimize(fov.data());
  }
  state.counters["cameras/s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ObservedMaskPerCamera)->Unit(benchmark::kMicrosecond);

void BM_RoddickOcclusionPerCamera(benchmark::State& state) {
  const std::vector<Eigen::Vector3f> points = NuScenesLikeSweep();
  geom::Rigid3 camera_from_lidar = geom::Rigid3::Identity();
  camera_from_lidar.linear() << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  const GridSpec spec;
  for (auto _ : state) {
    Mask occluded = RoddickOcclusionMask(spec, points, camera_from_lidar);
    benchmark::DoNotOptimize(occluded.data());
  }
  state.counters["cameras/s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RoddickOcclusionPerCamera)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace bev::visibility

BENCHMARK_MAIN();
