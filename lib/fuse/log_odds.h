#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "geom/bev_frame.h"

namespace bev::fuse {

// Bayesian occupancy fusion in log-odds (the paper fuses over cameras and time
// this way; the occupancy-grid update of Elfes / Thrun):
// every layer of every map cell starts at the prior's log-odds l0; each
// observation with probability p adds logit(p) - l0, and the sum is clamped to
// [-clamp, +clamp] after every update (so a long-observed cell can still
// change). An observation of a binary label is `hit` where its bit is set and
// `miss` where it is clear; an INVALID cell is no observation.
struct FusionParams {
  double prior = 0.5;
  double clamp = 10.0;  // bound on |log-odds|, > 0
  double hit = 0.7;     // P(layer | label bit set)
  double miss = 0.3;    // P(layer | label bit clear)
};

// Throws std::invalid_argument naming the parameter: probabilities outside
// (0, 1), clamp <= 0 or not finite, hit <= miss.
void CheckFusionParams(const FusionParams& params);

double LogOdds(double probability);
double Probability(double log_odds);

// The fused map's grid: north-up, world-aligned. Cell (row, col) covers
// x in [x_min_m + col * res, x_min_m + (col + 1) * res) and
// y in (y_max_m - (row + 1) * res, y_max_m - row * res]: row 0 is the
// northern edge, as a GeoTIFF's geotransform reads.
struct MapGrid {
  double x_min_m = 0;
  double y_max_m = 0;
  double resolution_m = 0.25;
  int width = 0;   // columns (along x)
  int height = 0;  // rows (along -y)
  double x_max_m() const { return x_min_m + width * resolution_m; }
  double y_min_m() const { return y_max_m - height * resolution_m; }
  std::size_t num_cells() const { return static_cast<std::size_t>(width) * height; }
};

// World-frame bounds.
struct Bounds {
  double x_min = 0, x_max = 0, y_min = 0, y_max = 0;
};

// One label placed in the world: a [rows, cols] grid whose cell (r, c) has its
// centre at label-plane point (row_min_m + (r + .5) res, col_min_m + (c + .5)
// res), mapped to world (x, y) by world_from_label.
struct LabelFootprint {
  geom::Affine2 world_from_label;
  int rows = 0;
  int cols = 0;
  double row_min_m = 0;
  double col_min_m = 0;
  double resolution_m = 0;
};
// The world bounding box of the footprint's four corners.
Bounds FootprintBounds(const LabelFootprint& footprint);

// The smallest grid at `resolution_m` whose edges are multiples of it and
// which covers every footprint. Throws std::invalid_argument when it would
// exceed max_cells_per_side on a side (a pose far off the rest).
MapGrid GridCovering(std::span<const LabelFootprint> footprints, double resolution_m,
                     int max_cells_per_side = 200'000);

// What one label says, cell by cell, in the label's C order: valid[cell] is 0
// for an INVALID cell; evidence[cell * layers + k] = logit(p_k) - l0.
struct LabelEvidence {
  int layers = 0;
  std::vector<std::uint8_t> valid;
  std::vector<float> evidence;
};

// A binary label's evidence: `cells` bit-packed (bit layer_bits[k] -> output
// layer k, bit invalid_bit = INVALID), each layer hit where set, miss where clear.
void BinaryEvidence(std::span<const std::uint64_t> cells, std::span<const int> layer_bits,
                    int invalid_bit, const FusionParams& params, LabelEvidence* out);
// Scores in [0, 1] as evidence: probabilities[cell * layers + k]; `invalid`
// (one per cell, from the label) marks cells without an observation. Scores
// are kept within [1e-4, 1 - 1e-4] so a hard 0/1 score is strong, not infinite.
void ProbabilityEvidence(std::span<const float> probabilities, std::span<const std::uint8_t> valid,
                         int layers, const FusionParams& params, LabelEvidence* out);

// Log-odds and observation counts for a rectangle of map cells: rows
// [row0, row0 + rows) and columns [col0, col0 + cols) of `grid`. One float per
// layer per cell and one count per cell: 4 * (layers + 1) bytes a cell.
class LogOddsBlock {
 public:
  LogOddsBlock(const MapGrid& grid, int row0, int col0, int rows, int cols, int layers,
               const FusionParams& params);

  // Adds one label: every block cell whose centre falls in a label cell that
  // is valid gets that label cell's evidence (nearest label cell: each map
  // cell takes at most one observation per label).
  void Add(const LabelFootprint& footprint, const LabelEvidence& evidence);

  int row0() const { return row0_; }
  int col0() const { return col0_; }
  int rows() const { return rows_; }
  int cols() const { return cols_; }
  int layers() const { return layers_; }
  // Whether the block and the footprint's bounds overlap.
  bool Touches(const Bounds& bounds) const;
  // Layer k's log-odds of block cell (r, c), block-relative.
  float log_odds(int layer, int r, int c) const {
    return log_odds_[(static_cast<std::size_t>(r) * cols_ + c) * layers_ + layer];
  }
  std::uint32_t count(int r, int c) const { return count_[static_cast<std::size_t>(r) * cols_ + c]; }

 private:
  MapGrid grid_;
  int row0_, col0_, rows_, cols_, layers_;
  float l0_, clamp_;
  std::vector<float> log_odds_;       // [cell][layer]
  std::vector<std::uint32_t> count_;  // [cell]
};

// Fuses labels block by block over `grid` so memory stays one block whatever
// the map's size: for each block (block_cells × block_cells, row-major from
// the north-west), every label whose footprint touches it is decoded
// (`evidence_of(i, out)`, possibly once per block it touches) and added in
// index order, then `emit(block)` gets the finished block. Deterministic: the
// order of labels is the order of `footprints`.
void FuseInBlocks(const MapGrid& grid, std::span<const LabelFootprint> footprints, int layers,
                  const FusionParams& params, int block_cells,
                  const std::function<void(std::size_t, LabelEvidence*)>& evidence_of,
                  const std::function<void(const LogOddsBlock&)>& emit);

}  // namespace bev::fuse
