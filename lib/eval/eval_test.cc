#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "core/files.h"
#include "core/input_error.h"
#include "eval/evaluate.h"
#include "eval/metrics.h"
#include "eval/plots.h"
#include "eval/predictions.h"
#include "eval/report.h"
#include "imageio/png.h"
#include "records/label_reader.h"
#include "testing/testing.h"

namespace bev::eval {
namespace {

namespace fs = std::filesystem;

// The hand-made 4x4 case (row-major cells 0..15), two layers a (bit 0) and
// b (bit 1), INVALID bit 2; the last row is INVALID.
//   gt a     1 1 1 1 / 0 0 0 0 / 1 1 0 0 / 1 0 0 0
//   score a  .9 .5 .4 .2 / .6 .5 .1 0 / .7 .36 .64 0 / .9 .9 0 0
//   gt b     none;  score b .8 at cell 0, else 0
// Expected counts, worked out by hand from the protocol definitions:
//   PON (visible rows 0-2, score > 0.5): a tp 2 (cells 0, 8), fp 2 (4, 10),
//     fn 4 (1, 2, 3, 9): IoU 2/8; b absent (fp 1), out of the mean.
//   BEVFusion (all 16 cells, score >= t), a:
//     t .35: tp 6 fp 4 fn 1   .40: 5 4 2   .45: 4 4 3   .50: 4 4 3
//     t .55: 3 3 4   .60: 3 3 4   .65: 3 1 4;  b: tp 0 fp 1 fn 0 everywhere.
const int kGtA[16] = {1, 1, 1, 1, 0, 0, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0};
const float kScoreA[16] = {0.9f, 0.5f, 0.4f, 0.2f, 0.6f, 0.5f, 0.1f, 0.0f,
                           0.7f, 0.36f, 0.64f, 0.0f, 0.9f, 0.9f, 0.0f, 0.0f};

std::vector<std::uint64_t> HandLabel() {
  std::vector<std::uint64_t> label(16);
  for (int i = 0; i < 16; ++i) label[i] = kGtA[i] | (i >= 12 ? 4u : 0u);
  return label;
}

std::vector<float> HandScores() {
  std::vector<float> scores(32, 0.0f);
  for (int i = 0; i < 16; ++i) scores[i] = kScoreA[i];
  scores[16] = 0.8f;  // b, cell 0
  return scores;
}

std::string NpyHeaderText(const std::string& descr, const std::string& shape) {
  std::string dict = "{'descr': '" + descr + "', 'fortran_order': False, 'shape': " + shape + ", }";
  std::string header = "\x93NUMPY";
  header += '\x01';
  header += '\x00';
  std::size_t len = dict.size() + 1;
  while ((10 + len) % 64) ++len;
  dict.append(len - dict.size() - 1, ' ');
  dict += '\n';
  header += static_cast<char>(len & 0xff);
  header += static_cast<char>(len >> 8);
  return header + dict;
}

template <typename T>
void WriteNpy(const fs::path& path, const std::string& descr, const std::string& shape,
              const std::vector<T>& values) {
  std::string bytes = NpyHeaderText(descr, shape);
  bytes.append(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T));
  WriteFileAtomic(path, bytes);
}

// A v2 output by hand (LABEL-FORMAT-V2.md): ego view, x 0..4 m, y -2..2 m at
// 1 m, npy uint32 labels.
void WriteV2Labels(const fs::path& dir, const std::vector<std::string>& keys) {
  WriteFileAtomic(dir / "labels.json", std::string(R"({
  "format": "bevforge-labels-v2", "dataset": "nuscenes", "semantics": "bevforge",
  "view": {"frame": "ego", "x_min_m": 0, "x_max_m": 4, "y_min_m": -2, "y_max_m": 2,
           "resolution_m": 1, "nx": 4, "ny": 4, "index": "[i, j]"},
  "layers": [{"name": "a", "bit": 0, "kind": "map"}, {"name": "b", "bit": 1, "kind": "box"}],
  "invalid_bit": 2, "encoding": {"kind": "npy", "dtype": "uint32"}, "layout": "<out>/<key>.npy"
})"));
  std::vector<std::uint32_t> words;
  for (std::uint64_t w : HandLabel()) words.push_back(static_cast<std::uint32_t>(w));
  for (const std::string& key : keys) WriteNpy(dir / (key + ".npy"), "<u4", "(4, 4)", words);
}

void WriteScores(const fs::path& dir, const std::string& key, const std::vector<float>& scores) {
  WriteNpy(dir / (key + ".npy"), "<f4", "(2, 4, 4)", scores);
}

TEST(EvalCountTest, HandMadeGridGivesHandCountedPonAndBevFusion) {
  const ScoreCuts cuts = FloatScoreCuts(0.5);
  // Cell-major: class c of cell i at i * 16 + c.
  std::vector<std::uint8_t> levels(16 * 16, 0);
  const std::vector<float> scores = HandScores();
  for (int c = 0; c < 2; ++c)
    for (int i = 0; i < 16; ++i) levels[i * 16 + c] = FloatLevel(cuts, scores[c * 16 + i]);
  const std::vector<double> centres = {0.5, 1.5, 2.5, 3.5};
  const DistancePlan plan = PlanDistanceBins(centres, centres, 100.0);
  CountTotals totals;
  totals.Resize(2, plan.num_bins);
  std::vector<ClassCounts> sample;
  std::vector<std::uint8_t> scratch;
  CountSample(HandLabel(), 2, 2, levels, cuts, plan, {.bevfusion = true, .pr_histogram = true},
              &totals, &sample, &scratch);

  const PonClassScore a = ScorePon(totals.classes[0]);
  EXPECT_EQ(a.tp, 2u);
  EXPECT_EQ(a.fp, 2u);
  EXPECT_EQ(a.fn, 4u);
  EXPECT_DOUBLE_EQ(*a.iou, 2.0 / 8.0);
  EXPECT_DOUBLE_EQ(*a.precision, 0.5);
  EXPECT_DOUBLE_EQ(*a.recall, 2.0 / 6.0);
  const PonClassScore b = ScorePon(totals.classes[1]);
  EXPECT_FALSE(b.present);
  EXPECT_EQ(b.fp, 1u);
  EXPECT_DOUBLE_EQ(*PonMean(totals.classes), 0.25);  // b excluded

  const BevFusionClassScore bev = ScoreBevFusion(totals.classes[0]);
  const std::uint64_t tp[7] = {6, 5, 4, 4, 3, 3, 3};
  const std::uint64_t fp[7] = {4, 4, 4, 4, 3, 3, 1};
  const std::uint64_t fn[7] = {1, 2, 3, 3, 4, 4, 4};
  for (int k = 0; k < 7; ++k) {
    EXPECT_EQ(bev.tp[k], tp[k]) << k;
    EXPECT_EQ(bev.fp[k], fp[k]) << k;
    EXPECT_EQ(bev.fn[k], fn[k]) << k;
    EXPECT_DOUBLE_EQ(bev.iou[k], tp[k] / (tp[k] + fp[k] + fn[k] + 1e-7));
  }
  EXPECT_DOUBLE_EQ(bev.max_iou, 6 / (11 + 1e-7));
  EXPECT_DOUBLE_EQ(bev.best_threshold, 0.35);
  const BevFusionClassScore bev_b = ScoreBevFusion(totals.classes[1]);
  EXPECT_EQ(bev_b.fp[6], 1u);
  EXPECT_DOUBLE_EQ(bev_b.max_iou, 0.0);
  EXPECT_DOUBLE_EQ(BevFusionMean(totals.classes), (6 / (11 + 1e-7) + 0.0) / 2);

  // PR at threshold 0.5 (b = 50, score >= 0.5), visible cells: positive
  // 0, 1, 4, 5, 8, 10; true 0, 1, 8 -> precision 3/6, recall 3/6.
  const PrCurve pr = ComputePrCurve(totals.pr[0]);
  EXPECT_DOUBLE_EQ(pr.threshold[49], 0.5);
  EXPECT_DOUBLE_EQ(*pr.precision[49], 0.5);
  EXPECT_DOUBLE_EQ(pr.recall[49], 0.5);
  // Above 0.9 nothing is positive.
  EXPECT_FALSE(pr.precision[95].has_value());
}

TEST(EvalCountTest, ThresholdTieIsStrictForPonAndInclusiveForBevFusion) {
  // One visible cell, ground truth set, score exactly 0.5: PON's '>' misses
  // it (fn), BEVFusion's '>=' at t = 0.5 takes it (tp), at 0.55 not.
  for (const bool bytes : {false, true}) {
    // 8-bit scores: 0.4 = 102 / 255 exactly, so tie at --threshold 0.4 and t = 0.40.
    const double tie = bytes ? 0.4 : 0.5;
    const ScoreCuts cuts = bytes ? ByteScoreCuts(tie) : FloatScoreCuts(tie);
    std::vector<std::uint8_t> levels(16, 0);
    levels[0] = bytes ? std::uint8_t{102} : FloatLevel(cuts, 0.5);
    const std::vector<double> centre = {0.5};
    const DistancePlan plan = PlanDistanceBins(centre, centre, 5.0);
    CountTotals totals;
    totals.Resize(1, plan.num_bins);
    std::vector<ClassCounts> sample;
    std::vector<std::uint8_t> scratch;
    CountSample(std::vector<std::uint64_t>{1}, 1, 1, levels, cuts, plan, {}, &totals, &sample, &scratch);
    const ClassCounts& c = totals.classes[0];
    EXPECT_EQ(c.pon_pos, 0u) << bytes;
    const int k_tie = bytes ? 1 : 3;  // t = 0.40 or 0.50
    EXPECT_EQ(c.bev_tp[k_tie], 1u) << bytes;
    EXPECT_EQ(c.bev_tp[k_tie + 1], 0u) << bytes;
  }
}

TEST(EvalCountTest, ThresholdsAreFloat32AsInThePapersTorchCode) {
  // 0.35f = 0.3499999940... < 0.35: torch's float32 `pred >= 0.35` keeps it,
  // so BEVFusion's t = 0.35 must too; 0.45f and 0.65f likewise.
  const ScoreCuts cuts = FloatScoreCuts(0.5);
  for (const auto& [score, k] : {std::pair{0.35f, 0}, {0.45f, 2}, {0.65f, 6}}) {
    std::vector<std::uint8_t> levels(16, 0);
    levels[0] = FastFloatLevel(cuts, score);
    const std::vector<double> centre = {0.5};
    const DistancePlan plan = PlanDistanceBins(centre, centre, 5.0);
    CountTotals totals;
    totals.Resize(1, plan.num_bins);
    std::vector<ClassCounts> sample;
    std::vector<std::uint8_t> scratch;
    CountSample(std::vector<std::uint64_t>{1}, 1, 1, levels, cuts, plan, {}, &totals, &sample, &scratch);
    EXPECT_EQ(totals.classes[0].bev_tp[k], 1u) << score;
    if (k + 1 < 7) EXPECT_EQ(totals.classes[0].bev_tp[k + 1], 0u) << score;
  }
}

TEST(EvalTest, V2NpyLabelsAndFloatScoresThroughEvaluate) {
  const fs::path root = testing::MakeTempDir("eval_v2");
  WriteV2Labels(root / "labels", {"k1", "k2"});
  fs::create_directories(root / "pred");
  WriteScores(root / "pred", "k1", HandScores());
  WriteScores(root / "pred", "k2", HandScores());
  EvalOptions options;
  options.distance_bin_m = 2.0;
  options.jobs = 2;
  const EvalResult r = Evaluate(root / "labels", root / "pred", options);
  EXPECT_EQ(r.samples, 2u);
  // Two copies of the hand case: every count doubles.
  const PonClassScore a = ScorePon(r.totals.classes[0]);
  EXPECT_EQ(a.tp, 4u);
  EXPECT_EQ(a.fp, 4u);
  EXPECT_EQ(a.fn, 8u);
  EXPECT_EQ(ScoreBevFusion(r.totals.classes[0]).tp[0], 12u);
  // Distance from the ego origin, 2 m bins: cell (i, j) centre (i + .5, j - 1.5);
  // bin 0 = cells 0-3, 5, 6; bin 1 = the rest. Visible class a in bin 0:
  // gt 0-3, positive 0 -> tp 1, fp 0, fn 3; bin 1: gt 8, 9, positive 4, 8, 10
  // -> tp 1, fp 2, fn 1 (per copy).
  ASSERT_EQ(r.totals.by_distance.size(), 2u);
  const PonClassScore near = ScorePon(r.totals.by_distance[0][0]);
  const PonClassScore far = ScorePon(r.totals.by_distance[1][0]);
  EXPECT_EQ(near.tp, 2u);
  EXPECT_EQ(near.fp, 0u);
  EXPECT_EQ(near.fn, 6u);
  EXPECT_EQ(far.tp, 2u);
  EXPECT_EQ(far.fp, 4u);
  EXPECT_EQ(far.fn, 2u);
  EXPECT_EQ(r.totals.by_distance[0][0].cells_all, 12u);
  EXPECT_FALSE(r.has_scenes);
}

TEST(EvalTest, SelfEvaluationGivesIouOneForEveryPresentClass) {
  const fs::path root = testing::MakeTempDir("eval_self");
  WriteV2Labels(root / "labels", {"k1"});
  const EvalResult r = Evaluate(root / "labels", root / "labels", {});
  EXPECT_DOUBLE_EQ(*ScorePon(r.totals.classes[0]).iou, 1.0);
  EXPECT_FALSE(ScorePon(r.totals.classes[1]).present);
  EXPECT_DOUBLE_EQ(*PonMean(r.totals.classes), 1.0);
  // BEVFusion counts INVALID cells too; the label's own bits still match.
  EXPECT_NEAR(ScoreBevFusion(r.totals.classes[0]).max_iou, 1.0, 1e-6);
}

TEST(EvalTest, AllZeroPredictionsGiveZeroNotADivisionByZero) {
  const fs::path root = testing::MakeTempDir("eval_zero");
  WriteV2Labels(root / "labels", {"k1"});
  fs::create_directories(root / "pred");
  WriteScores(root / "pred", "k1", std::vector<float>(32, 0.0f));
  const EvalResult r = Evaluate(root / "labels", root / "pred", {});
  const PonClassScore a = ScorePon(r.totals.classes[0]);
  EXPECT_DOUBLE_EQ(*a.iou, 0.0);
  EXPECT_FALSE(a.precision.has_value());
  EXPECT_DOUBLE_EQ(*a.recall, 0.0);
  EXPECT_NE(EvalTable(r).find("no positive prediction"), std::string::npos);
}

TEST(EvalTest, MissingExtraAndBadPredictionsNameTheKey) {
  const fs::path root = testing::MakeTempDir("eval_bad");
  WriteV2Labels(root / "labels", {"k1", "k2"});
  fs::create_directories(root / "pred");
  WriteScores(root / "pred", "k1", HandScores());
  auto message = [&](const EvalOptions& options) {
    try {
      Evaluate(root / "labels", root / "pred", options);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message({}).find("k2"), std::string::npos);
  EvalOptions allow;
  allow.allow_missing = true;
  const EvalResult partial = Evaluate(root / "labels", root / "pred", allow);
  EXPECT_EQ(partial.samples, 1u);
  ASSERT_EQ(partial.missing_keys.size(), 1u);
  EXPECT_EQ(partial.missing_keys[0], "k2");

  WriteScores(root / "pred", "k2", HandScores());
  WriteScores(root / "pred", "zz", HandScores());
  EXPECT_NE(message({}).find("zz"), std::string::npos);
  fs::remove(root / "pred" / "zz.npy");

  std::vector<float> bad = HandScores();
  bad[5] = 1.5f;
  WriteScores(root / "pred", "k2", bad);
  EXPECT_NE(message({}).find("k2"), std::string::npos);
  bad[5] = std::nanf("");
  WriteScores(root / "pred", "k2", bad);
  EXPECT_NE(message({}).find("outside [0, 1] or NaN"), std::string::npos);
  // One layer short.
  WriteNpy(root / "pred" / "k2.npy", "<f4", "(1, 4, 4)", std::vector<float>(16, 0.0f));
  const std::string shape = message({});
  EXPECT_NE(shape.find("k2"), std::string::npos);
  EXPECT_NE(shape.find("shape"), std::string::npos);
}

TEST(EvalTest, ResultsDoNotDependOnJobs) {
  const fs::path root = testing::MakeTempDir("eval_jobs");
  std::vector<std::string> keys;
  for (int i = 0; i < 70; ++i) keys.push_back("k" + std::to_string(100 + i));
  WriteV2Labels(root / "labels", keys);
  fs::create_directories(root / "pred");
  for (std::size_t i = 0; i < keys.size(); ++i) {
    std::vector<float> s = HandScores();
    for (std::size_t j = 0; j < s.size(); ++j) s[j] = static_cast<float>(((i * 31 + j * 17) % 101) / 100.0);
    WriteScores(root / "pred", keys[i], s);
  }
  EvalOptions one;
  one.jobs = 1;
  one.pr_curves = true;
  EvalOptions three = one;
  three.jobs = 3;
  EXPECT_EQ(EvalJson(Evaluate(root / "labels", root / "pred", one)),
            EvalJson(Evaluate(root / "labels", root / "pred", three)));
}

TEST(EvalTest, V1PngLabelsWithBinaryPngPredictions) {
  const fs::path root = testing::MakeTempDir("eval_v1");
  WriteFileAtomic(root / "labels" / "labels.json", std::string(R"({
  "format": "bevforge-labels-v1", "dataset": "nuscenes", "semantics": "bevforge",
  "grid": {"frame": "camera", "x_min_m": -2, "x_max_m": 2, "z_min_m": 1, "z_max_m": 5,
           "resolution_m": 1, "rows": 4, "cols": 4},
  "classes": [{"name": "a", "bit": 0}, {"name": "b", "bit": 1}], "invalid_bit": 2
})"));
  std::vector<std::uint16_t> label(16), pred(16);
  for (int i = 0; i < 16; ++i) {
    label[i] = static_cast<std::uint16_t>(HandLabel()[i]);
    pred[i] = kScoreA[i] > 0.5f ? 1 : 0;  // a binary prediction of a
  }
  WriteFileAtomic(root / "labels" / "k1.png", imageio::EncodePng16(label, 4, 4));
  WriteFileAtomic(root / "pred" / "k1.png", imageio::EncodePng16(pred, 4, 4));
  const EvalResult r = Evaluate(root / "labels", root / "pred", {});
  // The binary prediction is PON's positive set: the same tp 2, fp 2, fn 4.
  const PonClassScore a = ScorePon(r.totals.classes[0]);
  EXPECT_EQ(a.tp, 2u);
  EXPECT_EQ(a.fp, 2u);
  EXPECT_EQ(a.fn, 4u);
  // Camera distances: row r depth 1.5 + r, col c x = -1.5 + c.
  EXPECT_EQ(r.spec.frame, "camera");
  EXPECT_DOUBLE_EQ(r.spec.RowCentreM(0), 1.5);
  EXPECT_DOUBLE_EQ(r.spec.ColCentreM(0), -1.5);
}

// Per-layer 8-bit PNGs go to lane c of each cell (LevelStride), 16 layers at
// a time: 17 layers fill lanes 0..15 of one group and lane 0 of the next.
TEST(PredictionLevelsTest, PerLayerPngsLandInTheirLanes) {
  records::LabelSetSpec spec;
  spec.rows = 3;
  spec.cols = 5;
  spec.resolution_m = 1;
  for (int c = 0; c < 17; ++c) spec.layer_names.push_back("l" + std::to_string(c));
  spec.invalid_bit = 17;
  spec.file_kind = records::LabelFileKind::kNpy;
  spec.word_bytes = 4;
  auto value = [](int c, int i) { return static_cast<std::uint8_t>((c * 37 + i * 11) % 256); };
  PredictionMembers members;
  for (int c = 0; c < 17; ++c) {
    std::vector<std::uint8_t> grey(15);
    for (int i = 0; i < 15; ++i) grey[i] = value(c, i);
    members.emplace_back("l" + std::to_string(c) + ".png", imageio::EncodePngGrey8(grey, 5, 3));
  }
  const ScoreCuts byte_cuts = ByteScoreCuts(0.5), float_cuts = FloatScoreCuts(0.5);
  std::vector<std::uint8_t> levels;
  std::vector<std::uint64_t> scratch;
  EXPECT_EQ(DecodePredictionLevels(members, "k", "P", spec, byte_cuts, float_cuts, &levels, &scratch),
            &byte_cuts);
  ASSERT_EQ(levels.size(), 15u * 32);
  for (int i = 0; i < 15; ++i)
    for (int c = 0; c < 17; ++c) ASSERT_EQ(levels[i * 32 + c], value(c, i)) << "cell " << i << " layer " << c;
  // A layer that is no 8-bit greyscale PNG is named, whatever the others are.
  const std::vector<std::uint8_t> rgb(15 * 3, 7);
  members[5].second = imageio::EncodePngRgb8(rgb, 5, 3);
  try {
    DecodePredictionLevels(members, "k", "P", spec, byte_cuts, float_cuts, &levels, &scratch);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("l5.png"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("8-bit greyscale"), std::string::npos) << e.what();
  }
}

TEST(EvalPlotTest, FiguresHaveTheDocumentedSizeAndAreNotBlank) {
  const fs::path root = testing::MakeTempDir("eval_plots");
  WriteV2Labels(root / "labels", {"k1"});
  fs::create_directories(root / "pred");
  WriteScores(root / "pred", "k1", HandScores());
  EvalOptions options;
  options.pr_curves = true;
  options.distance_bin_m = 1.0;  // four bins, so the curves are lines
  const EvalResult r = Evaluate(root / "labels", root / "pred", options);
  const std::vector<fs::path> written = WriteEvalPlots(r, root / "plots");
  ASSERT_EQ(written.size(), 4u);  // iou_vs_distance, pr_a, pr_b, pr_curves
  for (const fs::path& path : written) {
    const imageio::Image image = imageio::ReadPng(path);
    EXPECT_EQ(image.width, kPlotWidthPx) << path;
    EXPECT_EQ(image.height, kPlotHeightPx) << path;
    std::size_t coloured = 0, dark = 0;  // curves; axes, ticks and text
    for (std::size_t i = 0; i + 2 < image.samples.size(); i += 3) {
      const int r = image.samples[i], g = image.samples[i + 1], b = image.samples[i + 2];
      coloured += std::max({r, g, b}) - std::min({r, g, b}) > 40;
      dark += std::max({r, g, b}) < 100;
    }
    EXPECT_GT(dark, 500u) << path;
    // Layer b has no ground truth: its PR figure has axes and a legend only.
    if (path.filename() != "pr_b.png") {
      EXPECT_GT(coloured, 300u) << path;
    }
  }
}

TEST(EvalCountTest, BucketedFloatLevelEqualsTheBinarySearch) {
  for (const double threshold : {0.5, 0.123456, 0.0, 1.0}) {
    const ScoreCuts cuts = FloatScoreCuts(threshold);
    std::vector<double> scores = {0.0, 1.0};
    for (double v : cuts.float_cut_values)
      for (double s : {v, std::nextafter(v, 0.0), std::nextafter(v, 2.0)})
        if (s >= 0 && s <= 1) scores.push_back(s);
    for (int i = 0; i <= 100000; ++i) scores.push_back(i / 100000.0);
    for (double s : scores) {
      EXPECT_EQ(FastFloatLevel(cuts, s), FloatLevel(cuts, s)) << s;
      const float f = static_cast<float>(s);
      EXPECT_EQ(FastFloatLevel(cuts, f), FloatLevel(cuts, f)) << f;
    }
  }
}

TEST(HalfFloatTest, ConvertsNormalsSubnormalsAndSpecials) {
  EXPECT_EQ(HalfToFloat(0x3c00), 1.0f);
  EXPECT_EQ(HalfToFloat(0x3800), 0.5f);
  EXPECT_EQ(HalfToFloat(0x0000), 0.0f);
  EXPECT_EQ(HalfToFloat(0x0001), 5.9604644775390625e-8f);  // smallest subnormal, 2^-24
  EXPECT_EQ(HalfToFloat(0x3555), 0.333251953125f);
  EXPECT_TRUE(std::isnan(HalfToFloat(0x7e00)));
  EXPECT_TRUE(std::isinf(HalfToFloat(0x7c00)));
}

}  // namespace
}  // namespace bev::eval
