#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "fuse/log_odds.h"

namespace bev::fuse {
namespace {

// A label of rows x cols cells at 1 m, label plane == world (identity pose),
// its (row, col) centre at world (row + .5, col + .5) shifted by the origin.
LabelFootprint IdentityFootprint(int rows, int cols, double row_min = 0, double col_min = 0) {
  LabelFootprint f;
  f.rows = rows;
  f.cols = cols;
  f.row_min_m = row_min;
  f.col_min_m = col_min;
  f.resolution_m = 1;
  return f;
}

// One-cell map at 1 m covering world [0, 1) x [0, 1).
MapGrid OneCellGrid() {
  MapGrid g;
  g.x_min_m = 0;
  g.y_max_m = 1;
  g.resolution_m = 1;
  g.width = g.height = 1;
  return g;
}

LabelEvidence OneCellLabel(bool set, bool invalid, const FusionParams& params) {
  const std::uint64_t word = (set ? 1u : 0u) | (invalid ? 2u : 0u);
  const std::vector<std::uint64_t> cells = {word};
  const std::vector<int> bits = {0};
  LabelEvidence e;
  BinaryEvidence(cells, bits, /*invalid_bit=*/1, params, &e);
  return e;
}

double FusedProbability(const FusionParams& params, const std::vector<std::pair<bool, bool>>& obs,
                        std::uint32_t* count = nullptr) {
  LogOddsBlock block(OneCellGrid(), 0, 0, 1, 1, 1, params);
  for (const auto& [set, invalid] : obs) block.Add(IdentityFootprint(1, 1), OneCellLabel(set, invalid, params));
  if (count) *count = block.count(0, 0);
  return Probability(block.log_odds(0, 0, 0));
}

TEST(LogOdds, TwoHitsAtEvenPriorMultiplyTheOdds) {
  // Odds 7/3 twice: (7/3)^2 = 49/9, p = 49 / 58.
  FusionParams params;  // prior 0.5, hit 0.7, miss 0.3
  std::uint32_t count = 0;
  EXPECT_NEAR(FusedProbability(params, {{true, false}, {true, false}}, &count), 49.0 / 58.0, 1e-6);
  EXPECT_EQ(count, 2u);
}

TEST(LogOdds, HitThenMissUnderAPriorCancelToOneMinusThePrior) {
  // l0 = ln(2/3); l = l0 + (ln(7/3) - l0) + (ln(3/7) - l0) = -l0 = ln(3/2): p = 0.6.
  FusionParams params;
  params.prior = 0.4;
  EXPECT_NEAR(FusedProbability(params, {{true, false}, {false, false}}), 0.6, 1e-6);
}

TEST(LogOdds, InvalidObservationLeavesThePrior) {
  FusionParams params;
  params.prior = 0.2;
  std::uint32_t count = 7;
  EXPECT_NEAR(FusedProbability(params, {{true, true}, {false, true}}, &count), 0.2, 1e-6);
  EXPECT_EQ(count, 0u);
  // And among valid ones it changes nothing: one hit at prior 0.2 is p = 0.7.
  EXPECT_NEAR(FusedProbability(params, {{true, true}, {true, false}, {false, true}}), 0.7, 1e-6);
}

TEST(LogOdds, ClampedAfterEveryUpdate) {
  FusionParams params;
  params.clamp = 1.0;
  // Three hits: 3 ln(7/3) = 2.54 is held at 1: p = 1 / (1 + e^-1).
  EXPECT_NEAR(FusedProbability(params, {{true, false}, {true, false}, {true, false}}),
              1 / (1 + std::exp(-1.0)), 1e-6);
  // Two hits (held at 1), then a miss: 1 - ln(7/3) = 0.152702, not 2 ln(7/3) - ln(7/3).
  EXPECT_NEAR(FusedProbability(params, {{true, false}, {true, false}, {false, false}}),
              1 / (1 + std::exp(-0.1527021)), 1e-6);
  // Symmetric at the bottom.
  EXPECT_NEAR(FusedProbability(params, {{false, false}, {false, false}, {false, false}}),
              1 / (1 + std::exp(1.0)), 1e-6);
}

TEST(LogOdds, ScoresAsEvidence) {
  FusionParams params;  // prior 0.5
  LogOddsBlock block(OneCellGrid(), 0, 0, 1, 1, 2, params);
  const std::vector<float> scores = {0.8f, 0.0f};  // a hard 0 is floored at 1e-4
  const std::vector<std::uint8_t> valid = {1};
  LabelEvidence e;
  ProbabilityEvidence(scores, valid, 2, params, &e);
  block.Add(IdentityFootprint(1, 1), e);
  block.Add(IdentityFootprint(1, 1), e);
  // Odds 4 twice = 16: p = 16 / 17. ln(1e-4 / (1 - 1e-4)) twice = -18.42, clamped at -10.
  EXPECT_NEAR(Probability(block.log_odds(0, 0, 0)), 16.0 / 17.0, 1e-6);
  EXPECT_NEAR(block.log_odds(1, 0, 0), -10.0, 1e-6);
}

TEST(Placement, RotatedLabelLandsOnTheWorldCellsItCovers) {
  // A 2 x 3 label at 1 m whose rows run along world -x and columns along world
  // +y (a 90 deg turn), its origin at world (10, 20): label point (u, v) is at
  // world (10 - u, 20 + v). Label cell (r, c) centre: (9.5 - r, 20.5 + c).
  LabelFootprint f = IdentityFootprint(2, 3);
  f.world_from_label.linear << -1, 0, 0, 1;
  f.world_from_label.translation << 10, 20;
  const MapGrid grid = GridCovering(std::span(&f, 1), 1.0);
  EXPECT_DOUBLE_EQ(grid.x_min_m, 8);
  EXPECT_DOUBLE_EQ(grid.y_max_m, 23);
  EXPECT_EQ(grid.width, 2);
  EXPECT_EQ(grid.height, 3);
  // Only label cell (1, 2) is set; it is at world (8.5, 22.5): map column 0, row 0.
  std::vector<std::uint64_t> cells(6, 0);
  cells[1 * 3 + 2] = 1;
  cells[0] = 2;  // (0, 0) INVALID: world (9.5, 20.5) = map row 2, column 1
  const std::vector<int> bits = {0};
  FusionParams params;
  LabelEvidence e;
  BinaryEvidence(cells, bits, 1, params, &e);
  LogOddsBlock block(grid, 0, 0, grid.height, grid.width, 1, params);
  block.Add(f, e);
  const float hit = static_cast<float>(LogOdds(0.7)), miss = static_cast<float>(LogOdds(0.3));
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 2; ++c) {
      SCOPED_TRACE(testing::Message() << "map cell " << r << "," << c);
      if (r == 2 && c == 1) {
        EXPECT_EQ(block.count(r, c), 0u);
        EXPECT_FLOAT_EQ(block.log_odds(0, r, c), 0.0f);
      } else {
        EXPECT_EQ(block.count(r, c), 1u);
        EXPECT_FLOAT_EQ(block.log_odds(0, r, c), r == 0 && c == 0 ? hit : miss);
      }
    }
}

TEST(Placement, GridEdgesSnapToTheResolution) {
  LabelFootprint f = IdentityFootprint(1, 1, 0.3, -0.6);  // world [0.3, 1.3] x [-0.6, 0.4]
  const MapGrid grid = GridCovering(std::span(&f, 1), 0.5);
  EXPECT_DOUBLE_EQ(grid.x_min_m, 0.0);
  EXPECT_DOUBLE_EQ(grid.x_max_m(), 1.5);
  EXPECT_DOUBLE_EQ(grid.y_min_m(), -1.0);
  EXPECT_DOUBLE_EQ(grid.y_max_m, 0.5);
}

TEST(Blocks, BlockSizeDoesNotChangeTheMap) {
  // Two overlapping 5 x 7 labels, one shifted; a patterned bit.
  std::vector<LabelFootprint> footprints = {IdentityFootprint(5, 7), IdentityFootprint(5, 7, 2, 3)};
  footprints[1].world_from_label.linear << 0, -1, 1, 0;
  const MapGrid grid = GridCovering(footprints, 1.0);
  FusionParams params;
  const auto evidence_of = [&](std::size_t i, LabelEvidence* e) {
    std::vector<std::uint64_t> cells(35);
    for (std::size_t k = 0; k < cells.size(); ++k) cells[k] = ((k + i) % 3 == 0) | ((k % 11 == 0) << 1);
    const std::vector<int> bits = {0};
    BinaryEvidence(cells, bits, 1, params, e);
  };
  const auto fuse = [&](int block_cells) {
    std::vector<float> map(grid.num_cells(), NAN);
    std::vector<std::uint32_t> counts(grid.num_cells(), 99);
    FuseInBlocks(grid, footprints, 1, params, block_cells, evidence_of, [&](const LogOddsBlock& b) {
      for (int r = 0; r < b.rows(); ++r)
        for (int c = 0; c < b.cols(); ++c) {
          const std::size_t at = static_cast<std::size_t>(b.row0() + r) * grid.width + b.col0() + c;
          map[at] = b.log_odds(0, r, c);
          counts[at] = b.count(r, c);
        }
    });
    return std::make_pair(map, counts);
  };
  const auto whole = fuse(1000);
  const auto tiled = fuse(3);
  EXPECT_EQ(whole.first, tiled.first);
  EXPECT_EQ(whole.second, tiled.second);
  std::uint32_t total = 0;
  for (std::uint32_t c : whole.second) total += c;
  EXPECT_EQ(total, 2u * 35u - 2u * 4u);  // every valid label cell once; 4 INVALID per label
}

TEST(Params, RefusesWhatHasNoMeaning) {
  FusionParams p;
  p.prior = 1.0;
  EXPECT_THROW(CheckFusionParams(p), std::invalid_argument);
  p = {};
  p.clamp = 0;
  EXPECT_THROW(CheckFusionParams(p), std::invalid_argument);
  p = {};
  p.hit = 0.3;
  p.miss = 0.7;
  EXPECT_THROW(CheckFusionParams(p), std::invalid_argument);
  EXPECT_NO_THROW(CheckFusionParams(FusionParams{}));
}

}  // namespace
}  // namespace bev::fuse
