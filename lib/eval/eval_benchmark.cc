#include <benchmark/benchmark.h>

#include <cstdint>
#include <random>
#include <vector>

#include "eval/metrics.h"

namespace bev::eval {
namespace {

// One camera label of the paper's grid (196 x 200, 14 classes + INVALID),
// busy: a quarter of the cells INVALID, each class set in blobs; 8-bit scores
// near the label with noise. Counting only (decoding is in imageio's figures).
struct BusyLabel {
  static constexpr int kRows = 196, kCols = 200, kClasses = 14;
  std::vector<std::uint64_t> label;
  std::vector<std::uint8_t> levels;
  DistancePlan plan;
  BusyLabel() : label(kRows * kCols), levels(LevelStride(kClasses) * kRows * kCols) {
    std::mt19937 rng(3);
    for (int r = 0; r < kRows; ++r)
      for (int c = 0; c < kCols; ++c) {
        std::uint64_t w = 0;
        for (int k = 0; k < kClasses; ++k)
          if (((r / (4 + k)) + (c / (3 + k))) % (2 + k % 3) == 0) w |= 1ull << k;
        if (rng() % 4 == 0) w |= 1ull << kClasses;
        label[r * kCols + c] = w;
      }
    for (int k = 0; k < kClasses; ++k)
      for (int i = 0; i < kRows * kCols; ++i)
        levels[static_cast<std::size_t>(i) * LevelStride(kClasses) + k] =
            static_cast<std::uint8_t>(((label[i] >> k) & 1) * 170 + rng() % 80);
    std::vector<double> rows(kRows), cols(kCols);
    for (int r = 0; r < kRows; ++r) rows[r] = 1.0 + (r + 0.5) * 0.25;
    for (int c = 0; c < kCols; ++c) cols[c] = -25.0 + (c + 0.5) * 0.25;
    plan = PlanDistanceBins(rows, cols, 5.0);
  }
};

void Count(benchmark::State& state, CountOptions options) {
  const BusyLabel busy;
  const ScoreCuts cuts = ByteScoreCuts(0.5);
  CountTotals totals;
  totals.Resize(BusyLabel::kClasses, busy.plan.num_bins);
  std::vector<ClassCounts> sample;
  std::vector<std::uint8_t> scratch;
  for (auto _ : state) {
    CountSample(busy.label, BusyLabel::kClasses, BusyLabel::kClasses, busy.levels, cuts, busy.plan,
                options, &totals, &sample, &scratch);
    benchmark::DoNotOptimize(totals.classes.data());
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_CountPon(benchmark::State& state) { Count(state, {.bevfusion = false, .pr_histogram = false}); }
void BM_CountPonAndBevFusion(benchmark::State& state) { Count(state, {.bevfusion = true, .pr_histogram = false}); }
void BM_CountAllWithPrCurves(benchmark::State& state) { Count(state, {.bevfusion = true, .pr_histogram = true}); }
BENCHMARK(BM_CountPon)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CountPonAndBevFusion)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CountAllWithPrCurves)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace bev::eval

BENCHMARK_MAIN();
