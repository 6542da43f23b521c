#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

// The counting half of `bevforge eval`: integer counts per class, accumulated
// cell by cell, from which every protocol's numbers follow
// (views-and-layers.md, "Evaluation protocols").
namespace bev::eval {

// BEVFusion's evaluate_map thresholds, 0.35, 0.40, ..., 0.65, as hundredths
// (the comparison uses the double nearest k / 100, i.e. the literal 0.35 ...).
inline constexpr std::array<int, 7> kBevFusionThresholdsPercent = {35, 40, 45, 50, 55, 60, 65};
inline constexpr std::size_t kNumBevFusionThresholds = kBevFusionThresholdsPercent.size();
// PR curves: predicted positive when score >= b / kPrBins, b = 1 .. kPrBins.
inline constexpr int kPrBins = 100;

// Counts for one class over some cells. "Visible" = INVALID bit clear (PON's
// population); BEVFusion counts every cell. fp = pos - tp, fn = gt - tp.
struct ClassCounts {
  std::uint64_t cells_all = 0;
  std::uint64_t cells_visible = 0;
  std::uint64_t gt_all = 0;
  std::uint64_t gt_visible = 0;
  std::uint64_t pon_pos = 0;  // visible cells with score > threshold
  std::uint64_t pon_tp = 0;   // ... of which ground truth is set
  std::array<std::uint64_t, kNumBevFusionThresholds> bev_pos{};  // all cells, score >= t_k
  std::array<std::uint64_t, kNumBevFusionThresholds> bev_tp{};
  ClassCounts& operator+=(const ClassCounts& o);
  friend bool operator==(const ClassCounts&, const ClassCounts&) = default;
};

// Every decision a score takes part in, as "level >= min level", where a
// level is what one cell's score is reduced to: the 8-bit value itself for
// 8-bit PNG and binary predictions (score = level / 255), or, for float
// scores, the number of cut points (PON threshold, BEVFusion thresholds, PR
// thresholds) the score passes. Either way the comparison is made once, in
// double, on the exact score, so counts are exact integers.
struct ScoreCuts {
  int num_levels = 0;  // levels are 0 .. num_levels - 1
  int pon_min = 0;     // score > threshold
  std::array<int, kNumBevFusionThresholds> bev_min{};  // score >= t_k
  std::vector<std::uint8_t> pr_bin_of_level;  // [level]: how many of the PR thresholds pass (0 .. kPrBins)
  std::vector<double> float_cut_values;  // float scores: sorted cut values
  std::vector<bool> float_cut_strict;    // ... and whether the cut is '>' (true) or '>='
  // Float scores: the level of each 1/kFloatBuckets-wide bucket of [0, 1]
  // (bucket kFloatBuckets holds 1.0 alone) where no cut falls inside it.
  std::vector<std::uint8_t> bucket_level;
  std::vector<std::uint8_t> bucket_is_constant;
  // Float scores given as float16: the level of every bit pattern, or
  // kNotAScore for NaN and values outside [0, 1].
  std::vector<std::uint8_t> half_level;
};
inline constexpr std::uint8_t kNotAScore = 0xFF;
inline constexpr int kFloatBuckets = 8192;  // a power of two: s * 8192 is exact
ScoreCuts ByteScoreCuts(double pon_threshold);
// float16 bits -> float (IEEE 754 binary16, subnormals, inf and NaN kept).
float HalfToFloat(std::uint16_t half);
ScoreCuts FloatScoreCuts(double pon_threshold);
// The level of a float score under FloatScoreCuts (binary search).
std::uint8_t FloatLevel(const ScoreCuts& cuts, double score);
// The same, from the bucket table when the score's bucket holds no cut;
// `score` must lie in [0, 1].
inline std::uint8_t FastFloatLevel(const ScoreCuts& cuts, double score) {
  const std::size_t bucket = static_cast<std::size_t>(score * kFloatBuckets);
  return cuts.bucket_is_constant[bucket] ? cuts.bucket_level[bucket] : FloatLevel(cuts, score);
}

// Cells grouped into runs of one distance bin, row by row, so counting per
// bin is a run of contiguous cells. Distance = |cell centre| in the label's
// plane (from the camera, or the ego / LiDAR origin).
struct DistanceRun {
  std::uint32_t begin = 0;
  std::uint32_t end = 0;
  std::uint32_t bin = 0;
};
struct DistancePlan {
  double bin_m = 5.0;
  std::size_t num_bins = 0;
  std::vector<DistanceRun> runs;  // cover every cell once, in cell order
};
// `row_centre_m[r]`, `col_centre_m[c]`: the cell-centre coordinates.
DistancePlan PlanDistanceBins(std::span<const double> row_centre_m,
                              std::span<const double> col_centre_m, double bin_m);

// What to count.
struct CountOptions {
  bool bevfusion = true;
  bool pr_histogram = false;
};

// Counts of one sample, and the sums a worker keeps.
struct ClassHistogram {
  // [pr bin 0 .. kPrBins]: visible cells whose score passes exactly that many
  // PR thresholds, split by ground truth.
  std::array<std::uint64_t, kPrBins + 1> positive{};
  std::array<std::uint64_t, kPrBins + 1> negative{};
};
struct CountTotals {
  std::vector<ClassCounts> classes;                  // [class]
  std::vector<std::vector<ClassCounts>> by_distance;  // [bin][class]
  std::vector<ClassHistogram> pr;                    // [class], when pr_histogram
  void Resize(std::size_t num_classes, std::size_t num_bins);
  CountTotals& operator+=(const CountTotals& o);
};

// Score levels are stored cell-major: class c of cell i at
// levels[i * LevelStride(num_classes) + c], so up to 16 classes of a cell are
// one 16-byte vector (lanes >= num_classes may hold anything; they are not counted).
inline std::size_t LevelStride(int num_classes) { return (static_cast<std::size_t>(num_classes) + 15) / 16 * 16; }

// Adds one sample. `label`: one word per cell (bit c = class c, bit
// `invalid_bit` = INVALID); `levels`: score levels under `cuts`, cell-major
// (LevelStride). `sample` receives this sample's per-class counts (resized).
// `scratch` is reused between calls. Up to 16 classes: 16-lane vectors
// (GCC/Clang vector extensions), one pass over the cells for all classes.
void CountSample(std::span<const std::uint64_t> label, int num_classes, int invalid_bit,
                 std::span<const std::uint8_t> levels, const ScoreCuts& cuts,
                 const DistancePlan& plan, const CountOptions& options, CountTotals* totals,
                 std::vector<ClassCounts>* sample, std::vector<std::uint8_t>* scratch);

}  // namespace bev::eval
