#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <random>
#include <vector>

#include "eval/metrics.h"
#include "eval/predictions.h"
#include "imageio/png.h"
#include "records/label_reader.h"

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

// Box blur of radius r (edges clamped), as scripts/bench_eval.py's scores.
std::vector<double> Blur(const std::vector<double>& plane, int rows, int cols, int r) {
  std::vector<double> out(plane.size());
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < cols; ++x) {
      double sum = 0;
      for (int dy = -r; dy <= r; ++dy)
        for (int dx = -r; dx <= r; ++dx)
          sum += plane[std::clamp(y + dy, 0, rows - 1) * cols + std::clamp(x + dx, 0, cols - 1)];
      out[y * cols + x] = sum / ((2 * r + 1) * (2 * r + 1));
    }
  return out;
}

// One key of the bench's "smooth" scores: the busy label, a label spec for
// it, and its 14 per-class 8-bit score PNGs (a blurred label plus blurred
// noise, written with libpng's adaptive filters as PIL writes them).
struct SmoothScoreKey {
  static constexpr int kRows = BusyLabel::kRows, kCols = BusyLabel::kCols, kClasses = BusyLabel::kClasses;
  BusyLabel busy;
  records::LabelSetSpec spec;
  std::vector<std::uint8_t> label_png;
  PredictionMembers members;
  std::size_t png_bytes = 0;

  SmoothScoreKey() {
    spec.rows = kRows;
    spec.cols = kCols;
    spec.resolution_m = 0.25;
    for (int k = 0; k < kClasses; ++k) spec.layer_names.push_back("class" + std::to_string(k));
    spec.invalid_bit = kClasses;
    std::vector<std::uint16_t> words(busy.label.begin(), busy.label.end());
    label_png = imageio::EncodePng16(words, kCols, kRows);
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    for (int k = 0; k < kClasses; ++k) {
      std::vector<double> gt(busy.label.size()), noise(busy.label.size());
      for (std::size_t i = 0; i < gt.size(); ++i) {
        gt[i] = static_cast<double>((busy.label[i] >> k) & 1);
        noise[i] = uniform(rng);
      }
      const std::vector<double> a = Blur(gt, kRows, kCols, 2), b = Blur(noise, kRows, kCols, 3);
      std::vector<std::uint8_t> grey(gt.size());
      for (std::size_t i = 0; i < gt.size(); ++i)
        grey[i] = static_cast<std::uint8_t>(std::lround(std::clamp(0.85 * a[i] + 0.15 * b[i], 0.0, 1.0) * 255));
      members.emplace_back(spec.layer_names[k] + ".png", imageio::EncodePngGrey8(grey, kCols, kRows));
      png_bytes += members.back().second.size();
    }
  }
};

// One key end to end as `eval --protocol pon` scores it, from bytes in
// memory: the 16-bit label PNG decoded, the 14 score PNGs decoded into
// levels, then counted. File reads are not included.
void BM_DecodeAndCountPonFromLayerPngs(benchmark::State& state) {
  const SmoothScoreKey key;
  constexpr int kClasses = SmoothScoreKey::kClasses;
  const ScoreCuts byte_cuts = ByteScoreCuts(0.5), float_cuts = FloatScoreCuts(0.5);
  CountTotals totals;
  totals.Resize(kClasses, key.busy.plan.num_bins);
  std::vector<std::uint64_t> label, scratch_words;
  std::vector<std::uint8_t> levels, scratch;
  std::vector<ClassCounts> sample;
  for (auto _ : state) {
    records::DecodeLabel(key.label_png, key.spec, "label.png", &label);
    const ScoreCuts* cuts = DecodePredictionLevels(key.members, "key", "bench", key.spec, byte_cuts, float_cuts,
                                                   &levels, &scratch_words);
    CountSample(label, kClasses, kClasses, levels, *cuts, key.busy.plan,
                {.bevfusion = false, .pr_histogram = false}, &totals, &sample, &scratch);
    benchmark::DoNotOptimize(totals.classes.data());
  }
  state.counters["score_png_bytes"] = static_cast<double>(key.png_bytes) / kClasses;
  state.counters["labels/s"] = benchmark::Counter(static_cast<double>(state.iterations()),
                                                  benchmark::Counter::kIsRate);
}
BENCHMARK(BM_DecodeAndCountPonFromLayerPngs)->Unit(benchmark::kMicrosecond);

// The floor under the one above: only inflating the key's 14 score PNGs
// (libdeflate, CRCs and Adler-32 checked), no unfiltering, no label, no
// counting. What a key of per-class PNGs costs whatever the rest does.
void BM_InflateOnlyLayerPngs(benchmark::State& state) {
  const SmoothScoreKey key;
  std::vector<std::uint8_t> filtered;
  for (auto _ : state) {
    for (const auto& member : key.members)
      if (!imageio::InflatePlainGreyPng(member.second, SmoothScoreKey::kCols, SmoothScoreKey::kRows, 8, &filtered))
        state.SkipWithError("not a plain greyscale PNG");
    benchmark::DoNotOptimize(filtered.data());
  }
  state.counters["labels/s"] = benchmark::Counter(static_cast<double>(state.iterations()),
                                                  benchmark::Counter::kIsRate);
}
BENCHMARK(BM_InflateOnlyLayerPngs)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace bev::eval

BENCHMARK_MAIN();
