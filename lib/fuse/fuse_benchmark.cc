#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "fuse/log_odds.h"

namespace bev::fuse {
namespace {

// A paper-sized camera label (196 x 200 at 0.25 m, 14 layers + INVALID)
// turned 30 degrees in a 1024 x 1024 block at 0.25 m: what fusing one label
// costs (evidence from its bits, then the block update).
struct CameraLabelCase {
  MapGrid grid;
  LabelFootprint footprint;
  std::vector<std::uint64_t> cells;
  std::vector<int> bits;
  FusionParams params;

  CameraLabelCase() {
    grid.x_min_m = -128;
    grid.y_max_m = 128;
    grid.resolution_m = 0.25;
    grid.width = grid.height = 1024;
    footprint.rows = 196;
    footprint.cols = 200;
    footprint.row_min_m = 1;
    footprint.col_min_m = -25;
    footprint.resolution_m = 0.25;
    const double yaw = 30 * M_PI / 180;
    footprint.world_from_label.linear << std::cos(yaw), -std::sin(yaw), std::sin(yaw), std::cos(yaw);
    cells.resize(196 * 200);
    std::uint64_t state = 12345;
    for (std::uint64_t& c : cells) {
      state = state * 6364136223846793005ull + 1442695040888963407ull;
      c = (state >> 33) & 0x7fff;  // 14 layers + INVALID
    }
    for (int b = 0; b < 14; ++b) bits.push_back(b);
  }
};

void BM_FuseCameraLabel(benchmark::State& state) {
  CameraLabelCase c;
  LogOddsBlock block(c.grid, 0, 0, 1024, 1024, 14, c.params);
  LabelEvidence evidence;
  for (auto _ : state) {
    BinaryEvidence(c.cells, c.bits, 14, c.params, &evidence);
    block.Add(c.footprint, evidence);
    benchmark::DoNotOptimize(block.log_odds(0, 512, 512));
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["labels/s"] = benchmark::Counter(state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_FuseCameraLabel)->Unit(benchmark::kMicrosecond);

void BM_BinaryEvidenceOnly(benchmark::State& state) {
  CameraLabelCase c;
  LabelEvidence evidence;
  for (auto _ : state) {
    BinaryEvidence(c.cells, c.bits, 14, c.params, &evidence);
    benchmark::DoNotOptimize(evidence.evidence.data());
  }
}
BENCHMARK(BM_BinaryEvidenceOnly)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace bev::fuse
BENCHMARK_MAIN();
