#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <vector>

#include "core/grid.h"
#include "core/grid_spec.h"

namespace bev::raster {

// A read-only class raster in world coordinates, e.g. Argoverse's drivable
// area: values row-major (rows x cols), and pixel (col, row) =
// pixel_from_world * (x, y, 1). Pixel centres sit at integer (col, row), as in
// numpy indexing; outside the raster the value is 0.
struct RasterView {
  int rows = 0;
  int cols = 0;
  std::span<const std::uint8_t> values;
  Eigen::Matrix3d pixel_from_world = Eigen::Matrix3d::Identity();
};

enum class RasterSampling {
  kNearest,   // value of the pixel whose centre is nearest (ties round up)
  kBilinear,  // bilinear between the 4 surrounding centres, 0 outside
};

// Where in a cell the raster is sampled: the cell centre (bevforge default)
// or the lower corner (x_min + c*res, z_min + r*res), which the reference uses.
enum class CellPoint { kCenter, kCorner };

struct ResampleOptions {
  RasterSampling sampling = RasterSampling::kBilinear;
  CellPoint point = CellPoint::kCenter;
  double threshold = 0.5;  // a cell is set when the sampled value >= threshold
};

// The BEV mask of `grid` for one camera: cell (r, c) is 1 when the raster
// sampled at the cell's point is >= threshold. `world_from_bev` is the 2-D
// affine camera (x, z) -> world (x, y) in homogeneous 3x3 form. O(cells).
Mask ResampleRaster(const RasterView& raster, const Eigen::Matrix3d& world_from_bev,
                    const GridSpec& grid, const ResampleOptions& options = {});

// In place: the cubic B-spline interpolation coefficients of one line of
// samples (pole sqrt(3) - 2, gain 6), with the whole-sample mirror boundary
// (s[-k] = s[k], s[n-1+k] = s[n-1-k]) that scipy.ndimage.spline_filter uses for
// mode='constant'. Afterwards (c[k-1] + 4 c[k] + c[k+1]) / 6 == s[k] for every
// k, with c mirrored the same way. n <= 1 is left unchanged.
void CubicSplinePrefilter(std::span<double> line);

// The cubic B-spline coefficients of a whole raster, computed once per city so
// each label only evaluates (16 taps per cell). Reproduces
// scipy.ndimage.map_coordinates(raster, [rows, cols], order=3, mode='constant',
// cval=0, prefilter=True). Memory: 8 bytes per pixel.
class PreparedSplineRaster {
 public:
  // Prefilters along axis 0 (down each column), then axis 1 (along each row),
  // the order scipy's spline_filter uses. O(rows * cols).
  explicit PreparedSplineRaster(const RasterView& raster);

  int rows() const { return rows_; }
  int cols() const { return cols_; }
  const Eigen::Matrix3d& pixel_from_world() const { return pixel_from_world_; }
  double coefficient(int row, int col) const {
    return coefficients_[static_cast<std::size_t>(row) * cols_ + col];
  }

  // The spline at fractional (row, col) before any rounding: 0 when either
  // coordinate lies outside [0, len - 1] (scipy's mode='constant'); otherwise
  // the 4x4 taps, with taps beyond the edge mirrored into the coefficients.
  double Evaluate(double row, double col) const;

 private:
  int rows_ = 0;
  int cols_ = 0;
  Eigen::Matrix3d pixel_from_world_ = Eigen::Matrix3d::Identity();
  std::vector<double> coefficients_;
};

// The reference's drivable-area layer: the spline sampled at each cell's
// `point` (the reference uses corners) and rounded to uint8 as scipy does
// (value + 0.5 truncated), so a cell is set when the spline value is >= 0.5.
Mask ResampleSpline(const PreparedSplineRaster& spline, const Eigen::Matrix3d& world_from_bev,
                    const GridSpec& grid, CellPoint point = CellPoint::kCorner);

}  // namespace bev::raster
