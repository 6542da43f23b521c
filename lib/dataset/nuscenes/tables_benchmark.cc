// Loads the nuScenes tables of $BEV_BENCH_NUSCENES_ROOT (version
// $BEV_BENCH_NUSCENES_VERSION, default v1.0-trainval) and reports the load
// time and the process's peak RSS (getrusage). Skips when the root is unset.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <cstdlib>
#include <string>

#include "dataset/nuscenes/sample_builder.h"
#include "dataset/nuscenes/tables.h"

namespace bev::dataset::nuscenes {
namespace {

double PeakRssMiB() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // Linux: KiB
}

void BM_LoadTables(benchmark::State& state) {
  const char* root = std::getenv("BEV_BENCH_NUSCENES_ROOT");
  if (root == nullptr || *root == '\0') {
    state.SkipWithError("set BEV_BENCH_NUSCENES_ROOT to a nuScenes dataroot");
    return;
  }
  const char* version_env = std::getenv("BEV_BENCH_NUSCENES_VERSION");
  const std::string version = version_env != nullptr ? version_env : "v1.0-trainval";
  LoadOptions options;
  options.keep_camera_sweeps = state.range(0) != 0;
  std::size_t sample_data = 0, annotations = 0;
  for (auto _ : state) {
    const Tables tables = LoadTables(root, version, options);
    sample_data = tables.sample_data.size();
    annotations = tables.annotations.size();
    benchmark::DoNotOptimize(tables.samples.data());
  }
  state.counters["peak_rss_MiB"] = PeakRssMiB();
  state.counters["sample_data_kept"] = static_cast<double>(sample_data);
  state.counters["annotations"] = static_cast<double>(annotations);
}
// One iteration: a trainval load takes seconds. Arg: keep_camera_sweeps.
BENCHMARK(BM_LoadTables)->Arg(0)->Arg(1)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

// BuildSample for every keyframe of every scene, metadata only (no point
// files): the per-sample cost the label pipeline pays on top of the load.
void BM_BuildAllSamplesMetadata(benchmark::State& state) {
  const char* root = std::getenv("BEV_BENCH_NUSCENES_ROOT");
  if (root == nullptr || *root == '\0') {
    state.SkipWithError("set BEV_BENCH_NUSCENES_ROOT to a nuScenes dataroot");
    return;
  }
  const char* version_env = std::getenv("BEV_BENCH_NUSCENES_VERSION");
  const Tables tables = LoadTables(root, version_env != nullptr ? version_env : "v1.0-trainval");
  SampleOptions options;
  options.load_points = false;
  options.lidar_sweeps = 9;  // a second of 20 Hz sweeps back (poses only)
  std::size_t samples = 0, cameras = 0, boxes = 0;
  for (auto _ : state) {
    for (const Index scene : tables.selected_scenes) {
      for (const Index sample : tables.scenes[scene].samples) {
        const scene::Sample built = BuildSample(tables, sample, options);
        ++samples;
        cameras += built.cameras.size();
        boxes += built.boxes.size();
      }
    }
  }
  state.counters["samples"] = static_cast<double>(samples);
  state.counters["cameras"] = static_cast<double>(cameras);
  state.counters["boxes"] = static_cast<double>(boxes);
  state.counters["peak_rss_MiB"] = PeakRssMiB();
}
BENCHMARK(BM_BuildAllSamplesMetadata)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace
}  // namespace bev::dataset::nuscenes

// No BENCHMARK_MAIN here: bev_dataset_benchmark is one binary for the whole
// module and dataset/argoverse/ply_benchmark.cc already defines main.
