#include "eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "core/check.h"

namespace bev::eval {
namespace {

struct Cut {
  double value = 0;
  bool strict = false;  // '>' rather than '>='
  bool Passes(double score) const { return strict ? score > value : score >= value; }
};

double BevThreshold(std::size_t k) { return kBevFusionThresholdsPercent[k] / 100.0; }
double PrThreshold(int b) { return static_cast<double>(b) / kPrBins; }

int PrBinOf(double score) {
  int passed = 0;
  for (int b = 1; b <= kPrBins; ++b) passed += score >= PrThreshold(b);
  return passed;
}

// Counts over a run of cells; `mask` holds ground truth in bit 0 and
// visibility in bit 1. Local 32-bit sums (a run is at most one row) keep the
// loop vectorisable.
template <bool kBev>
void CountRun(const std::uint8_t* mask, const std::uint8_t* level, std::uint32_t n,
              const ScoreCuts& cuts, ClassCounts* out) {
  std::uint32_t visible = 0, gt_all = 0, gt_visible = 0, pon_pos = 0, pon_tp = 0;
  const std::uint16_t pon_min = static_cast<std::uint16_t>(cuts.pon_min);
  for (std::uint32_t i = 0; i < n; ++i) {
    const std::uint32_t g = mask[i] & 1u;
    const std::uint32_t v = mask[i] >> 1;
    const std::uint32_t p = static_cast<std::uint16_t>(level[i]) >= pon_min;
    visible += v;
    gt_all += g;
    gt_visible += g & v;
    pon_pos += p & v;
    pon_tp += p & v & g;
  }
  out->cells_all += n;
  out->cells_visible += visible;
  out->gt_all += gt_all;
  out->gt_visible += gt_visible;
  out->pon_pos += pon_pos;
  out->pon_tp += pon_tp;
  if constexpr (kBev) {
    for (std::size_t k = 0; k < kNumBevFusionThresholds; ++k) {
      const std::uint16_t bev_min = static_cast<std::uint16_t>(cuts.bev_min[k]);
      std::uint32_t pos = 0, tp = 0;
      for (std::uint32_t i = 0; i < n; ++i) {
        const std::uint32_t p = static_cast<std::uint16_t>(level[i]) >= bev_min;
        pos += p;
        tp += p & mask[i] & 1u;
      }
      out->bev_pos[k] += pos;
      out->bev_tp[k] += tp;
    }
  }
}

}  // namespace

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
  auto min_level = [](const Cut& cut) {
    for (int p = 0; p < 256; ++p)
      if (cut.Passes(p / 255.0)) return p;
    return 256;
  };
  cuts.pon_min = min_level({pon_threshold, true});
  for (std::size_t k = 0; k < kNumBevFusionThresholds; ++k)
    cuts.bev_min[k] = min_level({BevThreshold(k), false});
  cuts.pr_bin_of_level.resize(256);
  for (int p = 0; p < 256; ++p) cuts.pr_bin_of_level[p] = static_cast<std::uint8_t>(PrBinOf(p / 255.0));
  return cuts;
}

ScoreCuts FloatScoreCuts(double pon_threshold) {
  std::vector<Cut> all = {{pon_threshold, true}};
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

void CountSample(std::span<const std::uint64_t> label, int num_classes, int invalid_bit,
                 std::span<const std::uint8_t> levels, const ScoreCuts& cuts,
                 const DistancePlan& plan, const CountOptions& options, CountTotals* totals,
                 std::vector<ClassCounts>* sample, std::vector<std::uint8_t>* scratch) {
  const std::size_t cells = label.size();
  BEV_CHECK(levels.size() == cells * static_cast<std::size_t>(num_classes));
  sample->assign(num_classes, {});
  scratch->resize(cells);
  std::uint8_t* mask = scratch->data();
  for (int c = 0; c < num_classes; ++c) {
    for (std::size_t i = 0; i < cells; ++i) {
      const std::uint64_t word = label[i];
      mask[i] = static_cast<std::uint8_t>(((word >> c) & 1u) | ((~word >> invalid_bit) & 1u) << 1);
    }
    const std::uint8_t* level = levels.data() + static_cast<std::size_t>(c) * cells;
    for (const DistanceRun& run : plan.runs) {
      ClassCounts run_counts;
      if (options.bevfusion)
        CountRun<true>(mask + run.begin, level + run.begin, run.end - run.begin, cuts, &run_counts);
      else
        CountRun<false>(mask + run.begin, level + run.begin, run.end - run.begin, cuts, &run_counts);
      totals->by_distance[run.bin][c] += run_counts;
      (*sample)[c] += run_counts;
    }
    totals->classes[c] += (*sample)[c];
    if (options.pr_histogram) {
      ClassHistogram& hist = totals->pr[c];
      for (std::size_t i = 0; i < cells; ++i) {
        if (!(mask[i] & 2u)) continue;
        const std::uint8_t bin = cuts.pr_bin_of_level[level[i]];
        if (mask[i] & 1u) ++hist.positive[bin];
        else ++hist.negative[bin];
      }
    }
  }
}

}  // namespace bev::eval
