// Reads every map expansion file of $BEV_BENCH_NUSCENES_ROOT/maps/expansion
// with the paper's four polygon layers (the default labels' request), and
// reports the rate in MB of JSON a second. Skips when the root is unset.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <vector>

#include "dataset/nuscenes/map_expansion.h"

namespace bev::dataset::nuscenes {
namespace {

void BM_LoadMapLayers(benchmark::State& state) {
  const char* root = std::getenv("BEV_BENCH_NUSCENES_ROOT");
  if (root == nullptr || *root == '\0') {
    state.SkipWithError("set BEV_BENCH_NUSCENES_ROOT to a nuScenes dataroot");
    return;
  }
  std::vector<std::filesystem::path> files;
  const std::filesystem::path dir = std::filesystem::path(root) / "maps" / "expansion";
  if (std::filesystem::is_directory(dir))
    for (const auto& entry : std::filesystem::directory_iterator(dir))
      if (entry.path().extension() == ".json") files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    state.SkipWithError("no maps/expansion/*.json under the root");
    return;
  }
  std::size_t bytes = 0, polygons = 0;
  for (const auto& file : files) bytes += std::filesystem::file_size(file);
  for (auto _ : state) {
    polygons = 0;
    for (const auto& file : files) polygons += LoadMapLayers(file, {}).polygons.size();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * bytes));
  state.counters["maps"] = static_cast<double>(files.size());
  state.counters["polygons"] = static_cast<double>(polygons);
}
BENCHMARK(BM_LoadMapLayers)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace bev::dataset::nuscenes
