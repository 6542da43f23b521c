#pragma once

#include <cmath>
#include <optional>

namespace bev {

struct CellIndex {
  int row = 0;
  int col = 0;
  friend bool operator==(const CellIndex&, const CellIndex&) = default;
};

// Where a BEV grid lies in the camera frame (x right, z forward, metres).
// Row r covers z in [z_min + r*res, z_min + (r+1)*res), col c likewise from
// x_min. Squares are half-open so a shared edge belongs to exactly one cell.
// Row 0 is nearest the camera. The default is the paper's 50 m x 49 m grid.
struct GridSpec {
  double x_min_m = -25.0;
  double z_min_m = 1.0;
  double resolution_m = 0.25;
  int rows = 196;  // 49 m of depth
  int cols = 200;  // 50 m of width

  double x_max_m() const { return x_min_m + cols * resolution_m; }
  double z_max_m() const { return z_min_m + rows * resolution_m; }
  int num_cells() const { return rows * cols; }

  double CenterX(int col) const { return x_min_m + (col + 0.5) * resolution_m; }
  double CenterZ(int row) const { return z_min_m + (row + 0.5) * resolution_m; }
  // The lower corner, which the reference scripts sample instead of the centre.
  double CornerX(int col) const { return x_min_m + col * resolution_m; }
  double CornerZ(int row) const { return z_min_m + row * resolution_m; }

  // The cell containing (x, z), or nullopt if the point is outside the grid.
  std::optional<CellIndex> CellAt(double x_m, double z_m) const {
    const double col = std::floor((x_m - x_min_m) / resolution_m);
    const double row = std::floor((z_m - z_min_m) / resolution_m);
    // Range-check as doubles: rejects NaN and cannot overflow the int cast.
    if (!(row >= 0 && row < rows && col >= 0 && col < cols)) return std::nullopt;
    return CellIndex{static_cast<int>(row), static_cast<int>(col)};
  }
  friend bool operator==(const GridSpec&, const GridSpec&) = default;
};

}  // namespace bev
