#include "raster/raster_resample.h"

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "core/check.h"

namespace bev::raster {
namespace {

// The BEV point a cell is sampled at.
Eigen::Vector3d CellPointBev(const GridSpec& grid, int row, int col, CellPoint point) {
  if (point == CellPoint::kCorner) return {grid.CornerX(col), grid.CornerZ(row), 1.0};
  return {grid.CenterX(col), grid.CenterZ(row), 1.0};
}

// pixel (col, row) of a BEV point, composed in the reference's order
// (BEV -> world, then world -> pixel) so that rounding matches it closely.
Eigen::Vector2d PixelOf(const Eigen::Matrix3d& pixel_from_world,
                        const Eigen::Matrix3d& world_from_bev, const Eigen::Vector3d& bev) {
  const Eigen::Vector3d world = world_from_bev * bev;
  const Eigen::Vector3d pixel = pixel_from_world * Eigen::Vector3d(world.x(), world.y(), 1.0);
  return pixel.head<2>();
}

double ValueOrZero(const RasterView& raster, long row, long col) {
  if (row < 0 || col < 0 || row >= raster.rows || col >= raster.cols) return 0.0;
  return raster.values[static_cast<std::size_t>(row) * raster.cols + col];
}

double SampleBilinear(const RasterView& raster, double row, double col) {
  if (!(row > -1 && col > -1 && row < raster.rows && col < raster.cols)) return 0.0;
  const double r0 = std::floor(row);
  const double c0 = std::floor(col);
  const double fr = row - r0;
  const double fc = col - c0;
  const long r = static_cast<long>(r0);
  const long c = static_cast<long>(c0);
  return (1 - fr) * ((1 - fc) * ValueOrZero(raster, r, c) + fc * ValueOrZero(raster, r, c + 1)) +
         fr * ((1 - fc) * ValueOrZero(raster, r + 1, c) + fc * ValueOrZero(raster, r + 1, c + 1));
}

const double kPole = std::sqrt(3.0) - 2.0;
// (1 - z)(1 - 1/z) for z = sqrt(3) - 2.
constexpr double kGain = 6.0;
// Beyond this many samples |z|^k < 1e-15 and the causal initial sum is cut, as
// scipy does (its TOLERANCE); exact below it.
const int kHorizon = static_cast<int>(std::ceil(std::log(1e-15) / std::log(std::abs(kPole))));

// Causal initial value for the mirror boundary: sum_k z^k s[k] over the
// mirrored, infinitely repeated line; closed form when the line is short.
double CausalInit(const double* s, std::size_t stride, int n) {
  const double z = kPole;
  if (n > kHorizon) {
    double sum = s[0];
    double zk = z;
    for (int k = 1; k < kHorizon; ++k, zk *= z) sum += zk * s[k * stride];
    return sum;
  }
  const double z_n1 = std::pow(z, n - 1);
  double sum = s[0] + z_n1 * s[(n - 1) * stride];
  double zk = z;
  for (int k = 1; k < n - 1; ++k, zk *= z) sum += zk * (s[k * stride] + z_n1 * s[(n - 1 - k) * stride]);
  return sum / (1 - z_n1 * z_n1);
}

// The cubic B-spline weights of the 4 taps floor(x) - 1 .. floor(x) + 2.
void CubicWeights(double x, double weights[4]) {
  const double start = std::floor(x) - 1;
  for (int k = 0; k < 4; ++k) {
    double y = std::abs(start - x + k);
    if (y < 1.0) {
      weights[k] = (y * y * (y - 2.0) * 3.0 + 4.0) / 6.0;
    } else if (y < 2.0) {
      y = 2.0 - y;
      weights[k] = y * y * y / 6.0;
    } else {
      weights[k] = 0.0;
    }
  }
}

// Whole-sample mirror of a tap index into [0, len).
long MirrorIndex(long index, long len) {
  if (len <= 1) return 0;
  const long period = 2 * len - 2;
  index %= period;
  if (index < 0) index += period;
  return index >= len ? period - index : index;
}

}  // namespace

Mask ResampleRaster(const RasterView& raster, const Eigen::Matrix3d& world_from_bev,
                    const GridSpec& grid, const ResampleOptions& options) {
  BEV_CHECK(raster.values.size() == static_cast<std::size_t>(raster.rows) * raster.cols);
  Mask mask(grid);
  // Both maps are affine, so pixel = pixel_from_bev * (x, z, 1) with one
  // product per cell; x is computed per column, not accumulated, so no
  // rounding drifts along a row.
  const Eigen::Matrix3d pixel_from_bev = raster.pixel_from_world * world_from_bev;
  // Everything the loop reads is a local: the uint8 stores could alias any
  // member read through a reference and would force a reload per cell.
  const double col_per_x = pixel_from_bev(0, 0), row_per_x = pixel_from_bev(1, 0);
  const double offset = options.point == CellPoint::kCenter ? 0.5 : 0.0;
  const double x_min = grid.x_min_m, z_min = grid.z_min_m, res = grid.resolution_m;
  const int grid_cols = grid.cols;
  const bool nearest = options.sampling == RasterSampling::kNearest;
  const double threshold = options.threshold;
  const std::uint8_t* values = raster.values.data();
  const long cols = raster.cols;
  // Interior pixels: all taps inside, so no bounds checks per tap.
  const double last_row = raster.rows - 1, last_col = raster.cols - 1;
  const double nearest_rows = raster.rows - 0.5, nearest_cols = raster.cols - 0.5;
  // x per column, the same for every row (the same expression as per cell).
  thread_local std::vector<double> xs;
  xs.resize(static_cast<std::size_t>(grid_cols));
  for (int col = 0; col < grid_cols; ++col) xs[col] = x_min + (col + offset) * res;
  thread_local std::vector<std::int32_t> top_index;
  top_index.resize(static_cast<std::size_t>(grid_cols));
  const bool fits_int32 = static_cast<double>(raster.rows) * raster.cols < 2147483647.0;
  const double cols_f = static_cast<double>(raster.cols);
  // Whether a raster value passes the threshold.
  std::array<std::uint8_t, 256> passes;
  for (int v = 0; v < 256; ++v) passes[v] = v >= threshold ? 1 : 0;
  for (int row = 0; row < grid.rows; ++row) {
    std::uint8_t* out = mask.row_data(row);
    const double z = z_min + (row + offset) * res;
    const double col_at_z = pixel_from_bev(0, 1) * z + pixel_from_bev(0, 2);
    const double row_at_z = pixel_from_bev(1, 1) * z + pixel_from_bev(1, 2);
    auto pixel_col = [&](int col) { return col_at_z + col_per_x * xs[col]; };
    auto pixel_row = [&](int col) { return row_at_z + row_per_x * xs[col]; };
    // Along a row pc and pr are monotone (x is, and each is one rounded
    // product and sum of it), so when both ends of the row are interior,
    // every cell is: the usual case, with no bounds test per cell.
    auto interior = [&](int col) {
      const double pc = pixel_col(col), pr = pixel_row(col);
      return pr >= 0 && pc >= 0 && pr < last_row && pc < last_col;
    };
    if (!nearest && fits_int32 && grid_cols > 0 && interior(0) && interior(grid_cols - 1)) {
      // Two passes: the top-left pixel index of every cell (vectorised; the
      // integer parts are exact in double), then the reads.
      for (int col = 0; col < grid_cols; ++col) {
        const double pc = pixel_col(col), pr = pixel_row(col);
        const double r = static_cast<double>(static_cast<std::int32_t>(pr));
        const double c = static_cast<double>(static_cast<std::int32_t>(pc));
        top_index[col] = static_cast<std::int32_t>(r * cols_f + c);
      }
      for (int col = 0; col < grid_cols; ++col) {
        const std::uint8_t* top = values + top_index[col];
        const std::uint8_t* bottom = top + cols;
        std::uint16_t top_pair, bottom_pair;
        std::memcpy(&top_pair, top, 2);
        std::memcpy(&bottom_pair, bottom, 2);
        if (top_pair == bottom_pair && top[0] == top[1]) [[likely]] {
          out[col] = passes[top[0]];  // the weights sum to 1
        } else {
          const double pc = pixel_col(col), pr = pixel_row(col);
          const long r = static_cast<long>(pr), c = static_cast<long>(pc);
          const double fr = pr - r, fc = pc - c;
          const double value = (1 - fr) * ((1 - fc) * top[0] + fc * top[1]) +
                               fr * ((1 - fc) * bottom[0] + fc * bottom[1]);
          out[col] = value >= threshold ? 1 : 0;
        }
      }
      continue;
    }
    for (int col = 0; col < grid_cols; ++col) {
      const double pc = pixel_col(col), pr = pixel_row(col);
      double value;
      if (nearest) {
        // floor(v + 0.5) by truncation: v + 0.5 >= 0 here.
        value = pr >= -0.5 && pc >= -0.5 && pr < nearest_rows && pc < nearest_cols
                    ? values[static_cast<long>(pr + 0.5) * cols + static_cast<long>(pc + 0.5)]
                    : 0.0;
      } else if (pr >= 0 && pc >= 0 && pr < last_row && pc < last_col) {
        const long r = static_cast<long>(pr), c = static_cast<long>(pc);  // floor: >= 0
        const std::uint8_t* top = values + r * cols + c;
        const std::uint8_t* bottom = top + cols;
        if (top[0] == top[1] && top[0] == bottom[0] && top[0] == bottom[1]) {
          value = top[0];  // the usual case away from edges: the weights sum to 1
        } else {
          const double fr = pr - r, fc = pc - c;
          value = (1 - fr) * ((1 - fc) * top[0] + fc * top[1]) +
                  fr * ((1 - fc) * bottom[0] + fc * bottom[1]);
        }
      } else {
        value = SampleBilinear(raster, pr, pc);
      }
      out[col] = value >= threshold ? 1 : 0;
    }
  }
  return mask;
}

void CubicSplinePrefilter(std::span<double> line) {
  const int n = static_cast<int>(line.size());
  if (n <= 1) return;
  const double z = kPole;
  for (double& v : line) v *= kGain;
  line[0] = CausalInit(line.data(), 1, n);
  for (int k = 1; k < n; ++k) line[k] += z * line[k - 1];
  line[n - 1] = (z / (z * z - 1.0)) * (line[n - 1] + z * line[n - 2]);
  for (int k = n - 2; k >= 0; --k) line[k] = z * (line[k + 1] - line[k]);
}

PreparedSplineRaster::PreparedSplineRaster(const RasterView& raster)
    : rows_(raster.rows), cols_(raster.cols), pixel_from_world_(raster.pixel_from_world) {
  BEV_CHECK(raster.values.size() == static_cast<std::size_t>(rows_) * cols_);
  coefficients_.assign(raster.values.begin(), raster.values.end());
  const double z = kPole;
  const std::size_t cols = static_cast<std::size_t>(cols_);
  // Axis 0, all columns at once: the same recursion as CubicSplinePrefilter,
  // run row by row so memory is walked in order.
  if (rows_ > 1) {
    double* c = coefficients_.data();
    for (double& v : coefficients_) v *= kGain;
    std::vector<double> first(cols);
    for (std::size_t j = 0; j < cols; ++j) first[j] = CausalInit(c + j, cols, rows_);
    std::copy(first.begin(), first.end(), c);
    for (int r = 1; r < rows_; ++r) {
      double* cur = c + r * cols;
      const double* prev = cur - cols;
      for (std::size_t j = 0; j < cols; ++j) cur[j] += z * prev[j];
    }
    double* last = c + (rows_ - 1) * cols;
    const double* before_last = last - cols;
    for (std::size_t j = 0; j < cols; ++j)
      last[j] = (z / (z * z - 1.0)) * (last[j] + z * before_last[j]);
    for (int r = rows_ - 2; r >= 0; --r) {
      double* cur = c + r * cols;
      const double* next = cur + cols;
      for (std::size_t j = 0; j < cols; ++j) cur[j] = z * (next[j] - cur[j]);
    }
  }
  for (int r = 0; r < rows_; ++r)
    CubicSplinePrefilter(std::span<double>(coefficients_.data() + r * cols, cols));
}

double PreparedSplineRaster::Evaluate(double row, double col) const {
  // mode='constant': no interpolation beyond the outermost centres.
  if (!(row >= 0 && row <= rows_ - 1 && col >= 0 && col <= cols_ - 1)) return 0.0;
  double wr[4], wc[4];
  CubicWeights(row, wr);
  CubicWeights(col, wc);
  const long r0 = static_cast<long>(std::floor(row)) - 1;
  const long c0 = static_cast<long>(std::floor(col)) - 1;
  long rows_idx[4], cols_idx[4];
  for (int k = 0; k < 4; ++k) {
    rows_idx[k] = MirrorIndex(r0 + k, rows_);
    cols_idx[k] = MirrorIndex(c0 + k, cols_);
  }
  // Summed tap by tap, axis 0 outer, as coefficient * w_row * w_col: the
  // order scipy accumulates in, so near-0.5 values round the same way.
  double value = 0.0;
  for (int i = 0; i < 4; ++i) {
    const double* line = coefficients_.data() + static_cast<std::size_t>(rows_idx[i]) * cols_;
    for (int j = 0; j < 4; ++j) value += line[cols_idx[j]] * wr[i] * wc[j];
  }
  return value;
}

Mask ResampleSpline(const PreparedSplineRaster& spline, const Eigen::Matrix3d& world_from_bev,
                    const GridSpec& grid, CellPoint point) {
  Mask mask(grid);
  for (int row = 0; row < grid.rows; ++row) {
    std::uint8_t* out = mask.row_data(row);
    for (int col = 0; col < grid.cols; ++col) {
      const Eigen::Vector2d pixel =
          PixelOf(spline.pixel_from_world(), world_from_bev, CellPointBev(grid, row, col, point));
      // scipy's uint8 output: t > 0 ? (uint8)(t + 0.5) : 0, i.e. nonzero iff t >= 0.5.
      out[col] = spline.Evaluate(pixel.y(), pixel.x()) >= 0.5 ? 1 : 0;
    }
  }
  return mask;
}

}  // namespace bev::raster
