#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "eval/evaluate.h"
#include "eval/metrics.h"

namespace bev::eval {

// PON (the paper's BinaryConfusionMatrix with the visibility mask): visible
// cells only, score > threshold, IoU = tp / (tp + fp + fn). A class with no
// ground truth in the cells counted is "absent": left out of the mean. A
// ratio whose denominator is 0 is nullopt (never a division by 0).
struct PonClassScore {
  std::uint64_t tp = 0, fp = 0, fn = 0;
  bool present = false;  // any ground truth
  std::optional<double> iou, precision, recall;
};
// BEVFusion (evaluate_map): every cell, score >= t_k, IoU_k = tp / (tp + fp +
// fn + 1e-7); per class the max over thresholds; the mean of the maxima over
// every class.
struct BevFusionClassScore {
  std::array<std::uint64_t, kNumBevFusionThresholds> tp{}, fp{}, fn{};
  std::array<double, kNumBevFusionThresholds> iou{};
  double max_iou = 0;
  double best_threshold = 0;
  bool present = false;
};

PonClassScore ScorePon(const ClassCounts& counts);
BevFusionClassScore ScoreBevFusion(const ClassCounts& counts);
// Mean PON IoU over present classes (nullopt when none is present).
std::optional<double> PonMean(const std::vector<ClassCounts>& classes);
double BevFusionMean(const std::vector<ClassCounts>& classes);

// PR curve of one class from the PR histogram: point b (threshold b / 100,
// b = 1 .. 100) has precision tp_b / (tp_b + fp_b) (nullopt when nothing is
// predicted positive) and recall tp_b / gt. AP = sum over b of (R_b - R_{b+1})
// * P_b with R_101 = 0: the step area under the curve, thresholds high to low.
struct PrCurve {
  std::vector<double> threshold;
  std::vector<std::optional<double>> precision;
  std::vector<double> recall;
  std::optional<double> ap;  // nullopt: no ground truth
};
PrCurve ComputePrCurve(const ClassHistogram& histogram);

// The printed report: one table per protocol, the mean the paper reports,
// then the breakdowns (distance, scene, location, conditions) as mean IoU.
std::string EvalTable(const EvalResult& result);
// Every number, as JSON ("bevforge-eval-v1").
std::string EvalJson(const EvalResult& result);

}  // namespace bev::eval
