#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <random>

#include "splits/assign.h"
#include "splits/overlap.h"
#include "splits/region.h"

namespace bev::splits {
namespace {

// nuScenes trainval at scale: 850 scenes in 4 locations, 40 keyframes x 6
// cameras each, driving 20 s random walks inside a 1.5 km square per
// location, so many scenes share road.
std::vector<SceneInfo> TrainvalLikeScenes() {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<SceneInfo> scenes;
  for (int i = 0; i < 850; ++i) {
    SceneInfo s;
    s.name = "scene-" + std::to_string(i);
    s.location = "location-" + std::to_string(i % 4);
    s.class_counts = {0, 0, 0, 0, static_cast<std::int64_t>(unit(rng) * 500),
                      static_cast<std::int64_t>(unit(rng) * 300)};
    if (unit(rng) < 0.2) s.conditions.push_back("rain");
    if (unit(rng) < 0.1) s.conditions.push_back("night");
    double x = unit(rng) * 1500, y = unit(rng) * 1500, yaw = unit(rng) * 2 * std::numbers::pi;
    for (int k = 0; k < 40; ++k) {
      x += 4.0 * std::cos(yaw);  // 8 m/s at 2 Hz
      y += 4.0 * std::sin(yaw);
      yaw += (unit(rng) - 0.5) * 0.1;
      for (int cam = 0; cam < 6; ++cam) {
        const double heading = yaw + cam * std::numbers::pi / 3;
        geom::Rigid3 world_from_camera = geom::Rigid3::Identity();
        // Camera z along `heading` on the ground, x to its right, y down.
        world_from_camera.linear() << std::sin(heading), 0, std::cos(heading),  //
            -std::cos(heading), 0, std::sin(heading),                            //
            0, -1, 0;
        world_from_camera.translation() = Eigen::Vector3d(x, y, 1.5);
        s.ground_quads_world.push_back(CameraGroundQuad(world_from_camera));
      }
    }
    scenes.push_back(std::move(s));
  }
  return scenes;
}

void BM_Footprints(benchmark::State& state) {
  const std::vector<SceneInfo> scenes = TrainvalLikeScenes();
  for (auto _ : state) benchmark::DoNotOptimize(SceneFootprints(scenes));
}
BENCHMARK(BM_Footprints)->Unit(benchmark::kMillisecond);

void BM_GroupAndAssign(benchmark::State& state) {
  const std::vector<SceneInfo> scenes = TrainvalLikeScenes();
  const std::vector<Region> footprints = SceneFootprints(scenes);
  std::size_t num_groups = 0;
  for (auto _ : state) {
    const std::vector<std::vector<int>> groups = GroupOverlappingScenes(scenes, footprints, 1.0);
    num_groups = groups.size();
    benchmark::DoNotOptimize(AssignGroups(scenes, groups, AssignOptions{}));
  }
  state.counters["groups"] = static_cast<double>(num_groups);
}
BENCHMARK(BM_GroupAndAssign)->Unit(benchmark::kMillisecond);

void BM_MeasureOverlap(benchmark::State& state) {
  const std::vector<SceneInfo> scenes = TrainvalLikeScenes();
  const std::vector<Region> footprints = SceneFootprints(scenes);
  std::vector<int> train, val;
  for (int i = 0; i < static_cast<int>(scenes.size()); ++i) (i % 6 == 0 ? val : train).push_back(i);
  for (auto _ : state) benchmark::DoNotOptimize(MeasureOverlap(scenes, footprints, train, val, 1.0));
}
BENCHMARK(BM_MeasureOverlap)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace bev::splits
BENCHMARK_MAIN();
