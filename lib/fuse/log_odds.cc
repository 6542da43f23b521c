#include "fuse/log_odds.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace bev::fuse {

namespace {

bool IsOpenProbability(double p) { return std::isfinite(p) && p > 0 && p < 1; }

constexpr double kScoreFloor = 1e-4;

}  // namespace

void CheckFusionParams(const FusionParams& params) {
  if (!IsOpenProbability(params.prior))
    throw std::invalid_argument("--prior must be in (0, 1), got " + std::to_string(params.prior));
  if (!IsOpenProbability(params.hit))
    throw std::invalid_argument("--hit must be in (0, 1), got " + std::to_string(params.hit));
  if (!IsOpenProbability(params.miss))
    throw std::invalid_argument("--miss must be in (0, 1), got " + std::to_string(params.miss));
  if (!(params.hit > params.miss))
    throw std::invalid_argument("--hit must be above --miss");
  if (!std::isfinite(params.clamp) || params.clamp <= 0)
    throw std::invalid_argument("--log-odds-clamp must be > 0, got " +
                                std::to_string(params.clamp));
}

double LogOdds(double probability) { return std::log(probability / (1 - probability)); }

double Probability(double log_odds) { return 1 / (1 + std::exp(-log_odds)); }

Bounds FootprintBounds(const LabelFootprint& f) {
  const double u0 = f.row_min_m, u1 = f.row_min_m + f.rows * f.resolution_m;
  const double v0 = f.col_min_m, v1 = f.col_min_m + f.cols * f.resolution_m;
  Bounds b{INFINITY, -INFINITY, INFINITY, -INFINITY};
  for (const geom::Point2& corner : {geom::Point2(u0, v0), geom::Point2(u0, v1),
                                     geom::Point2(u1, v0), geom::Point2(u1, v1)}) {
    const geom::Point2 w = f.world_from_label(corner);
    b.x_min = std::min(b.x_min, w.x());
    b.x_max = std::max(b.x_max, w.x());
    b.y_min = std::min(b.y_min, w.y());
    b.y_max = std::max(b.y_max, w.y());
  }
  return b;
}

MapGrid GridCovering(std::span<const LabelFootprint> footprints, double resolution_m,
                     int max_cells_per_side) {
  if (!(resolution_m > 0) || !std::isfinite(resolution_m))
    throw std::invalid_argument("--resolution must be > 0");
  if (footprints.empty()) throw std::invalid_argument("no labels to fuse");
  Bounds all{INFINITY, -INFINITY, INFINITY, -INFINITY};
  for (const LabelFootprint& f : footprints) {
    const Bounds b = FootprintBounds(f);
    all.x_min = std::min(all.x_min, b.x_min);
    all.x_max = std::max(all.x_max, b.x_max);
    all.y_min = std::min(all.y_min, b.y_min);
    all.y_max = std::max(all.y_max, b.y_max);
  }
  // Edges on multiples of the resolution, so maps of one location at one
  // resolution share their cell lattice.
  const double x0 = std::floor(all.x_min / resolution_m), x1 = std::ceil(all.x_max / resolution_m);
  const double y0 = std::floor(all.y_min / resolution_m), y1 = std::ceil(all.y_max / resolution_m);
  if (!(x1 - x0 <= max_cells_per_side) || !(y1 - y0 <= max_cells_per_side))
    throw std::invalid_argument("the labels span " + std::to_string(all.x_max - all.x_min) +
                                " m x " + std::to_string(all.y_max - all.y_min) +
                                " m, more than " + std::to_string(max_cells_per_side) +
                                " cells a side at this resolution");
  MapGrid grid;
  grid.resolution_m = resolution_m;
  grid.x_min_m = x0 * resolution_m;
  grid.y_max_m = y1 * resolution_m;
  grid.width = std::max(1, static_cast<int>(x1 - x0));
  grid.height = std::max(1, static_cast<int>(y1 - y0));
  return grid;
}

void BinaryEvidence(std::span<const std::uint64_t> cells, std::span<const int> layer_bits,
                    int invalid_bit, const FusionParams& params, LabelEvidence* out) {
  const int layers = static_cast<int>(layer_bits.size());
  const double l0 = LogOdds(params.prior);
  const float hit = static_cast<float>(LogOdds(params.hit) - l0);
  const float miss = static_cast<float>(LogOdds(params.miss) - l0);
  out->layers = layers;
  out->valid.resize(cells.size());
  out->evidence.resize(cells.size() * layers);
  // A two-entry table per layer, indexed by the bit: no branches in the loop.
  float* evidence = out->evidence.data();
  const float choice[2] = {miss, hit};
  std::uint8_t* valid = out->valid.data();
  for (std::size_t i = 0; i < cells.size(); ++i) {
    const std::uint64_t word = cells[i];
    valid[i] = static_cast<std::uint8_t>(((word >> invalid_bit) & 1) ^ 1);
    float* e = evidence + i * layers;
    for (int k = 0; k < layers; ++k) e[k] = choice[(word >> layer_bits[k]) & 1];
  }
}

void ProbabilityEvidence(std::span<const float> probabilities, std::span<const std::uint8_t> valid,
                         int layers, const FusionParams& params, LabelEvidence* out) {
  const double l0 = LogOdds(params.prior);
  out->layers = layers;
  out->valid.assign(valid.begin(), valid.end());
  out->evidence.resize(probabilities.size());
  for (std::size_t i = 0; i < probabilities.size(); ++i) {
    const double p = std::clamp(static_cast<double>(probabilities[i]), kScoreFloor, 1 - kScoreFloor);
    out->evidence[i] = static_cast<float>(LogOdds(p) - l0);
  }
}

LogOddsBlock::LogOddsBlock(const MapGrid& grid, int row0, int col0, int rows, int cols, int layers,
                           const FusionParams& params)
    : grid_(grid),
      row0_(row0),
      col0_(col0),
      rows_(rows),
      cols_(cols),
      layers_(layers),
      l0_(static_cast<float>(LogOdds(params.prior))),
      clamp_(static_cast<float>(params.clamp)),
      log_odds_(static_cast<std::size_t>(rows) * cols * layers, l0_),
      count_(static_cast<std::size_t>(rows) * cols, 0) {}

bool LogOddsBlock::Touches(const Bounds& b) const {
  const double res = grid_.resolution_m;
  const double x0 = grid_.x_min_m + col0_ * res, x1 = x0 + cols_ * res;
  const double y1 = grid_.y_max_m - row0_ * res, y0 = y1 - rows_ * res;
  return b.x_max >= x0 && b.x_min <= x1 && b.y_max >= y0 && b.y_min <= y1;
}

void LogOddsBlock::Add(const LabelFootprint& f, const LabelEvidence& e) {
  const double res = grid_.resolution_m;
  const Bounds b = FootprintBounds(f);
  // The block cells whose centres may fall inside the footprint.
  const int c_begin = std::max(0, static_cast<int>(std::floor((b.x_min - grid_.x_min_m) / res)) - col0_);
  const int c_end = std::min(cols_, static_cast<int>(std::ceil((b.x_max - grid_.x_min_m) / res)) - col0_);
  const int r_begin = std::max(0, static_cast<int>(std::floor((grid_.y_max_m - b.y_max) / res)) - row0_);
  const int r_end = std::min(rows_, static_cast<int>(std::ceil((grid_.y_max_m - b.y_min) / res)) - row0_);
  if (c_begin >= c_end || r_begin >= r_end) return;

  // Label-plane position of a map cell centre, in label cells: affine in the
  // map cell index, so stepped rather than recomputed.
  const geom::Affine2 label_from_world = f.world_from_label.Inverse();
  const double inv = 1 / f.resolution_m;
  const Eigen::Vector2d origin(f.row_min_m, f.col_min_m);
  const auto label_cell_at = [&](int r, int c) {
    const geom::Point2 world(grid_.x_min_m + (col0_ + c + 0.5) * res,
                             grid_.y_max_m - (row0_ + r + 0.5) * res);
    return Eigen::Vector2d((label_from_world(world) - origin) * inv);
  };
  const Eigen::Vector2d step_col = label_from_world.linear.col(0) * (res * inv);
  const float* evidence = e.evidence.data();
  const int layers = layers_;
  for (int r = r_begin; r < r_end; ++r) {
    Eigen::Vector2d q = label_cell_at(r, c_begin);
    for (int c = c_begin; c < c_end; ++c, q += step_col) {
      const double fr = std::floor(q.x()), fc = std::floor(q.y());
      if (fr < 0 || fc < 0 || fr >= f.rows || fc >= f.cols) continue;
      const std::size_t cell = static_cast<std::size_t>(fr) * f.cols + static_cast<std::size_t>(fc);
      if (!e.valid[cell]) continue;
      const std::size_t at = static_cast<std::size_t>(r) * cols_ + c;
      float* l = log_odds_.data() + at * layers;
      const float* add = evidence + cell * layers;
      for (int k = 0; k < layers; ++k) l[k] = std::clamp(l[k] + add[k], -clamp_, clamp_);
      ++count_[at];
    }
  }
}

void FuseInBlocks(const MapGrid& grid, std::span<const LabelFootprint> footprints, int layers,
                  const FusionParams& params, int block_cells,
                  const std::function<void(std::size_t, LabelEvidence*)>& evidence_of,
                  const std::function<void(const LogOddsBlock&)>& emit) {
  std::vector<Bounds> bounds;
  bounds.reserve(footprints.size());
  for (const LabelFootprint& f : footprints) bounds.push_back(FootprintBounds(f));
  LabelEvidence evidence;
  for (int row0 = 0; row0 < grid.height; row0 += block_cells) {
    for (int col0 = 0; col0 < grid.width; col0 += block_cells) {
      LogOddsBlock block(grid, row0, col0, std::min(block_cells, grid.height - row0),
                         std::min(block_cells, grid.width - col0), layers, params);
      for (std::size_t i = 0; i < footprints.size(); ++i) {
        if (!block.Touches(bounds[i])) continue;
        evidence_of(i, &evidence);
        block.Add(footprints[i], evidence);
      }
      emit(block);
    }
  }
}

}  // namespace bev::fuse
