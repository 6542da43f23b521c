#include <benchmark/benchmark.h>

#include <numbers>

#include "synth/lidar_sim.h"
#include "synth/world.h"

namespace bev::synth {
namespace {

// One nuScenes-like sweep (32 beams x 1088 azimuths) in a generated street.
void BM_CastSweepNuScenes(benchmark::State& state) {
  const World world = BuildWorld(LocationOptions("boston-seaport"), 1);
  const EgoPath path = PlanEgoPath(world, EgoPathOptions{}, 1);
  const std::vector<Object> objects = PlaceObjects(world, path, ObjectOptions{}, 1);
  const std::vector<Box3> boxes = BoxesAt(objects, 5.0);
  geom::Rigid3 ego_from_lidar = geom::Rigid3::Identity();
  ego_from_lidar.translation() = Eigen::Vector3d(0.94, 0.0, 1.84);
  const geom::Rigid3 pose = ToRigid3(EgoPoseAt(path, 5.0)) * ego_from_lidar;
  const BeamModel model = NuScenesBeamModel();
  std::size_t points = 0;
  for (auto _ : state) {
    const std::vector<LidarPoint> sweep = CastSweep(world, boxes, pose, model);
    points = sweep.size();
    benchmark::DoNotOptimize(sweep.data());
  }
  state.counters["points"] = static_cast<double>(points);
  state.counters["boxes"] = static_cast<double>(boxes.size());
}
BENCHMARK(BM_CastSweepNuScenes)->Unit(benchmark::kMillisecond);

void BM_BuildWorld(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(BuildWorld(LocationOptions("boston-seaport"), 1));
}
BENCHMARK(BM_BuildWorld)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace bev::synth

BENCHMARK_MAIN();
