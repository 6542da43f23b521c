#include "eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>

#include "core/check.h"

namespace bev::eval {
namespace {

struct Cut {
  double value = 0;
  bool strict = false;  // '>' rather than '>='
  bool Passes(double score) const { return strict ? score > value : score >= value; }
};

// Both papers' code compares float32 tensors with float32 thresholds; a
// float32 score compared in double with the float32-rounded threshold gives
// the same answer.
double Float32(double value) { return static_cast<double>(static_cast<float>(value)); }
double BevThreshold(std::size_t k) { return Float32(kBevFusionThresholdsPercent[k] / 100.0); }
double PrThreshold(int b) { return static_cast<double>(b) / kPrBins; }

int PrBinOf(double score) {
  int passed = 0;
  for (int b = 1; b <= kPrBins; ++b) passed += score >= PrThreshold(b);
  return passed;
}

}  // namespace

float HalfToFloat(std::uint16_t half) {
  const std::uint32_t sign = static_cast<std::uint32_t>(half & 0x8000u) << 16;
  const std::uint32_t exponent = (half >> 10) & 0x1f;
  std::uint32_t mantissa = half & 0x3ffu;
  std::uint32_t bits;
  if (exponent == 0x1f) {
    bits = sign | 0x7f800000u | (mantissa << 13);
  } else if (exponent != 0) {
    bits = sign | ((exponent + 112) << 23) | (mantissa << 13);
  } else if (mantissa == 0) {
    bits = sign;
  } else {
    // Subnormal: normalise.
    int e = -1;
    do {
      ++e;
      mantissa <<= 1;
    } while (!(mantissa & 0x400u));
    bits = sign | ((112 - e) << 23) | ((mantissa & 0x3ffu) << 13);
  }
  float value;
  std::memcpy(&value, &bits, sizeof value);
  return value;
}

ClassCounts& ClassCounts::operator+=(const ClassCounts& o) {
  cells_all += o.cells_all;
  cells_visible += o.cells_visible;
  gt_all += o.gt_all;
  gt_visible += o.gt_visible;
  pon_pos += o.pon_pos;
  pon_tp += o.pon_tp;
  for (std::size_t k = 0; k < kNumBevFusionThresholds; ++k) {
    bev_pos[k] += o.bev_pos[k];
    bev_tp[k] += o.bev_tp[k];
  }
  return *this;
}

ScoreCuts ByteScoreCuts(double pon_threshold) {
  ScoreCuts cuts;
  cuts.num_levels = 256;
  // The smallest 8-bit value whose score (value / 255) passes; 256: none does.
  // The protocols see an 8-bit value as a float32 tensor would hold it,
  // float32(p) / 255 rounded to float32; the PR bins use p / 255 in double.
  auto min_level = [](const Cut& cut) {
    for (int p = 0; p < 256; ++p)
      if (cut.Passes(static_cast<double>(static_cast<float>(p) / 255.0f))) return p;
    return 256;
  };
  cuts.pon_min = min_level({Float32(pon_threshold), true});
  for (std::size_t k = 0; k < kNumBevFusionThresholds; ++k)
    cuts.bev_min[k] = min_level({BevThreshold(k), false});
  cuts.pr_bin_of_level.resize(256);
  for (int p = 0; p < 256; ++p) cuts.pr_bin_of_level[p] = static_cast<std::uint8_t>(PrBinOf(p / 255.0));
  return cuts;
}

ScoreCuts FloatScoreCuts(double pon_threshold) {
  std::vector<Cut> all = {{Float32(pon_threshold), true}};
  for (std::size_t k = 0; k < kNumBevFusionThresholds; ++k) all.push_back({BevThreshold(k), false});
  for (int b = 1; b <= kPrBins; ++b) all.push_back({PrThreshold(b), false});
  // Sorted by value, '>=' before '>' at equal values: the cuts a score passes
  // are then a prefix, and its level is the prefix's length.
  std::vector<std::size_t> order(all.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    if (all[a].value != all[b].value) return all[a].value < all[b].value;
    return !all[a].strict && all[b].strict;
  });
  ScoreCuts cuts;
  cuts.num_levels = static_cast<int>(all.size()) + 1;
  BEV_CHECK(cuts.num_levels <= 256);
  std::vector<int> min_level(all.size());
  for (std::size_t i = 0; i < order.size(); ++i) {
    min_level[order[i]] = static_cast<int>(i) + 1;
    cuts.float_cut_values.push_back(all[order[i]].value);
    cuts.float_cut_strict.push_back(all[order[i]].strict);
  }
  cuts.pon_min = min_level[0];
  for (std::size_t k = 0; k < kNumBevFusionThresholds; ++k) cuts.bev_min[k] = min_level[1 + k];
  cuts.pr_bin_of_level.assign(cuts.num_levels, 0);
  for (int level = 0; level < cuts.num_levels; ++level) {
    int passed = 0;
    for (int b = 1; b <= kPrBins; ++b) passed += level >= min_level[kNumBevFusionThresholds + b];
    cuts.pr_bin_of_level[level] = static_cast<std::uint8_t>(passed);
  }
  // Levels only grow with the score, so a bucket whose first score and last
  // score below the next bucket share a level holds one level throughout.
  cuts.bucket_level.assign(kFloatBuckets + 1, 0);
  cuts.bucket_is_constant.assign(kFloatBuckets + 1, 0);
  for (int k = 0; k <= kFloatBuckets; ++k) {
    const double lo = static_cast<double>(k) / kFloatBuckets;
    const double last = k == kFloatBuckets ? lo : std::nextafter(static_cast<double>(k + 1) / kFloatBuckets, 0.0);
    cuts.bucket_level[k] = FloatLevel(cuts, lo);
    cuts.bucket_is_constant[k] = cuts.bucket_level[k] == FloatLevel(cuts, last);
  }
  cuts.half_level.resize(65536);
  for (std::uint32_t h = 0; h < 65536; ++h) {
    const float score = HalfToFloat(static_cast<std::uint16_t>(h));
    cuts.half_level[h] = score >= 0.0f && score <= 1.0f ? FloatLevel(cuts, score) : kNotAScore;
  }
  return cuts;
}

std::uint8_t FloatLevel(const ScoreCuts& cuts, double score) {
  // Binary search for the prefix of cuts the score passes.
  std::size_t lo = 0, hi = cuts.float_cut_values.size();
  while (lo < hi) {
    const std::size_t mid = (lo + hi) / 2;
    const double v = cuts.float_cut_values[mid];
    const bool passes = cuts.float_cut_strict[mid] ? score > v : score >= v;
    if (passes) lo = mid + 1;
    else hi = mid;
  }
  return static_cast<std::uint8_t>(lo);
}

DistancePlan PlanDistanceBins(std::span<const double> row_centre_m,
                              std::span<const double> col_centre_m, double bin_m) {
  DistancePlan plan;
  plan.bin_m = bin_m;
  const std::size_t cols = col_centre_m.size();
  for (std::size_t r = 0; r < row_centre_m.size(); ++r) {
    for (std::size_t c = 0; c < cols; ++c) {
      const double d = std::hypot(row_centre_m[r], col_centre_m[c]);
      const std::uint32_t bin = static_cast<std::uint32_t>(std::floor(d / bin_m));
      plan.num_bins = std::max<std::size_t>(plan.num_bins, bin + 1);
      const std::uint32_t cell = static_cast<std::uint32_t>(r * cols + c);
      if (c > 0 && plan.runs.back().bin == bin) plan.runs.back().end = cell + 1;
      else plan.runs.push_back({cell, cell + 1, bin});
    }
  }
  return plan;
}

void CountTotals::Resize(std::size_t num_classes, std::size_t num_bins) {
  classes.assign(num_classes, {});
  by_distance.assign(num_bins, std::vector<ClassCounts>(num_classes));
  pr.assign(num_classes, {});
}

CountTotals& CountTotals::operator+=(const CountTotals& o) {
  for (std::size_t c = 0; c < classes.size(); ++c) classes[c] += o.classes[c];
  for (std::size_t b = 0; b < by_distance.size(); ++b)
    for (std::size_t c = 0; c < classes.size(); ++c) by_distance[b][c] += o.by_distance[b][c];
  for (std::size_t c = 0; c < pr.size(); ++c)
    for (int b = 0; b <= kPrBins; ++b) {
      pr[c].positive[b] += o.pr[c].positive[b];
      pr[c].negative[b] += o.pr[c].negative[b];
    }
  return *this;
}

namespace {

using Bytes16 = std::uint8_t __attribute__((vector_size(16)));

Bytes16 Splat(std::uint8_t value) {
  Bytes16 v;
  std::memset(&v, value, sizeof v);
  return v;
}

// Per-lane byte counters for up to 255 cells, then flushed into wide sums.
struct LaneCounters {
  Bytes16 visible{}, gt_all{}, gt_visible{}, pon_pos{}, pon_tp{};
  std::array<Bytes16, kNumBevFusionThresholds> bev_pos{}, bev_tp{};
};

void Flush(const LaneCounters& lanes, int num_classes, bool bev, std::uint32_t cells,
           ClassCounts* per_class) {
  for (int c = 0; c < num_classes; ++c) {
    ClassCounts& k = per_class[c];
    k.cells_all += cells;
    k.cells_visible += lanes.visible[c];
    k.gt_all += lanes.gt_all[c];
    k.gt_visible += lanes.gt_visible[c];
    k.pon_pos += lanes.pon_pos[c];
    k.pon_tp += lanes.pon_tp[c];
    if (bev)
      for (std::size_t t = 0; t < kNumBevFusionThresholds; ++t) {
        k.bev_pos[t] += lanes.bev_pos[t][c];
        k.bev_tp[t] += lanes.bev_tp[t][c];
      }
  }
}

// Byte k of kBitBytes[b] is 0xFF when bit k of b is set: a label word's
// class bits spread over the lanes with two table loads.
struct BitBytes {
  std::array<std::uint64_t, 256> table{};
  BitBytes() {
    for (int b = 0; b < 256; ++b)
      for (int k = 0; k < 8; ++k)
        if ((b >> k) & 1) table[b] |= 0xFFull << (8 * k);
  }
};
const BitBytes kBitBytes;

// Counts cells [begin, end) into one distance bin's byte lanes, flushed into
// `per_class` every 255 cells of the bin (`pending` carries over between the
// bin's runs, so short runs cost no flush each).
template <bool kBev>
void CountRunVector(const std::uint64_t* label, const std::uint8_t* levels, std::uint32_t begin,
                    std::uint32_t end, int num_classes, int invalid_bit, const ScoreCuts& cuts,
                    LaneCounters& lanes, std::uint32_t& pending, ClassCounts* per_class) {
  // A threshold of 256 (no 8-bit level passes) becomes an all-false compare.
  const bool pon_never = cuts.pon_min > 255;
  const Bytes16 pon_min = Splat(static_cast<std::uint8_t>(pon_never ? 255 : cuts.pon_min));
  std::array<Bytes16, kNumBevFusionThresholds> bev_min{};
  std::array<bool, kNumBevFusionThresholds> bev_never{};
  for (std::size_t t = 0; t < kNumBevFusionThresholds; ++t) {
    bev_never[t] = cuts.bev_min[t] > 255;
    bev_min[t] = Splat(static_cast<std::uint8_t>(bev_never[t] ? 255 : cuts.bev_min[t]));
  }
  const Bytes16 one = Splat(1);
  for (std::uint32_t i = begin; i < end; ++i) {
    const std::uint64_t word = label[i];
    std::uint64_t spread[2] = {kBitBytes.table[word & 0xff], kBitBytes.table[(word >> 8) & 0xff]};
    Bytes16 gt;
    std::memcpy(&gt, spread, 16);
    const Bytes16 visible = Splat(((word >> invalid_bit) & 1u) ? 0 : 0xFF);
    Bytes16 level;
    std::memcpy(&level, levels + static_cast<std::size_t>(i) * 16, 16);
    Bytes16 pos = reinterpret_cast<Bytes16>(level >= pon_min);
    if (pon_never) pos = Bytes16{};
    lanes.visible += visible & one;
    lanes.gt_all += gt & one;
    lanes.gt_visible += gt & visible & one;
    lanes.pon_pos += pos & visible & one;
    lanes.pon_tp += pos & gt & visible & one;
    if constexpr (kBev) {
      for (std::size_t t = 0; t < kNumBevFusionThresholds; ++t) {
        const Bytes16 p = bev_never[t] ? Bytes16{} : reinterpret_cast<Bytes16>(level >= bev_min[t]);
        lanes.bev_pos[t] += p & one;
        lanes.bev_tp[t] += p & gt & one;
      }
    }
    if (++pending == 255) {
      Flush(lanes, num_classes, kBev, pending, per_class);
      lanes = {};
      pending = 0;
    }
  }
}

// More than 16 classes (v2 layer sets up to 63 layers): one cell and class
// at a time.
void CountRunScalar(const std::uint64_t* label, const std::uint8_t* levels, std::uint32_t begin,
                    std::uint32_t end, int num_classes, int invalid_bit, const ScoreCuts& cuts,
                    bool bev, ClassCounts* per_class) {
  const std::size_t stride = LevelStride(num_classes);
  for (std::uint32_t i = begin; i < end; ++i) {
    const std::uint64_t word = label[i];
    const bool visible = !((word >> invalid_bit) & 1u);
    for (int c = 0; c < num_classes; ++c) {
      const int level = levels[i * stride + c];
      const bool gt = (word >> c) & 1u;
      ClassCounts& k = per_class[c];
      const bool pos = level >= cuts.pon_min;
      ++k.cells_all;
      k.cells_visible += visible;
      k.gt_all += gt;
      k.gt_visible += gt && visible;
      k.pon_pos += pos && visible;
      k.pon_tp += pos && visible && gt;
      if (bev)
        for (std::size_t t = 0; t < kNumBevFusionThresholds; ++t) {
          const bool p = level >= cuts.bev_min[t];
          k.bev_pos[t] += p;
          k.bev_tp[t] += p && gt;
        }
    }
  }
}

}  // namespace

void CountSample(std::span<const std::uint64_t> label, int num_classes, int invalid_bit,
                 std::span<const std::uint8_t> levels, const ScoreCuts& cuts,
                 const DistancePlan& plan, const CountOptions& options, CountTotals* totals,
                 std::vector<ClassCounts>* sample, std::vector<std::uint8_t>* scratch) {
  (void)scratch;
  const std::size_t cells = label.size();
  const std::size_t stride = LevelStride(num_classes);
  BEV_CHECK(levels.size() == cells * stride);
  sample->assign(num_classes, {});
  // Per distance bin, this sample's counts; then added to the totals and
  // summed into the sample's own.
  std::vector<ClassCounts> bins(plan.num_bins * num_classes);
  std::vector<LaneCounters> lanes(num_classes <= 16 ? plan.num_bins : 0);
  std::vector<std::uint32_t> pending(lanes.size(), 0);
  for (const DistanceRun& run : plan.runs) {
    ClassCounts* per_class = bins.data() + static_cast<std::size_t>(run.bin) * num_classes;
    if (num_classes <= 16) {
      if (options.bevfusion)
        CountRunVector<true>(label.data(), levels.data(), run.begin, run.end, num_classes, invalid_bit, cuts,
                             lanes[run.bin], pending[run.bin], per_class);
      else
        CountRunVector<false>(label.data(), levels.data(), run.begin, run.end, num_classes, invalid_bit, cuts,
                              lanes[run.bin], pending[run.bin], per_class);
    } else {
      CountRunScalar(label.data(), levels.data(), run.begin, run.end, num_classes, invalid_bit, cuts,
                     options.bevfusion, per_class);
    }
  }
  for (std::size_t b = 0; b < lanes.size(); ++b)
    if (pending[b]) Flush(lanes[b], num_classes, options.bevfusion, pending[b], bins.data() + b * num_classes);
  for (std::size_t b = 0; b < plan.num_bins; ++b)
    for (int c = 0; c < num_classes; ++c) {
      const ClassCounts& k = bins[b * num_classes + c];
      totals->by_distance[b][c] += k;
      (*sample)[c] += k;
    }
  for (int c = 0; c < num_classes; ++c) totals->classes[c] += (*sample)[c];
  if (options.pr_histogram) {
    for (std::size_t i = 0; i < cells; ++i) {
      const std::uint64_t word = label[i];
      if ((word >> invalid_bit) & 1u) continue;
      for (int c = 0; c < num_classes; ++c) {
        const std::uint8_t bin = cuts.pr_bin_of_level[levels[i * stride + c]];
        ClassHistogram& hist = totals->pr[c];
        if ((word >> c) & 1u) ++hist.positive[bin];
        else ++hist.negative[bin];
      }
    }
  }
}

}  // namespace bev::eval
