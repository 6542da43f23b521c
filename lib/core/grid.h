#pragma once

#include <cstdint>
#include <vector>

#include "core/check.h"
#include "core/grid_spec.h"

namespace bev {

// A dense row-major raster over a GridSpec: cell (r, c) is data()[r * cols + c].
template <typename T>
class Grid {
 public:
  explicit Grid(const GridSpec& spec, T fill = T{})
      : spec_(spec), cells_(static_cast<std::size_t>(spec.num_cells()), fill) {}

  const GridSpec& spec() const { return spec_; }
  T& at(CellIndex cell) { return cells_[Offset(cell)]; }
  const T& at(CellIndex cell) const { return cells_[Offset(cell)]; }
  T& at(int row, int col) { return at(CellIndex{row, col}); }
  const T& at(int row, int col) const { return at(CellIndex{row, col}); }
  T* data() { return cells_.data(); }
  const T* data() const { return cells_.data(); }
  T* row_data(int row) { return cells_.data() + static_cast<std::size_t>(row) * spec_.cols; }
  const T* row_data(int row) const {
    return cells_.data() + static_cast<std::size_t>(row) * spec_.cols;
  }
  std::size_t size() const { return cells_.size(); }
  void Fill(T value) { std::fill(cells_.begin(), cells_.end(), value); }

  friend bool operator==(const Grid&, const Grid&) = default;

 private:
  std::size_t Offset(CellIndex cell) const {
    BEV_DCHECK(cell.row >= 0 && cell.row < spec_.rows && cell.col >= 0 && cell.col < spec_.cols);
    return static_cast<std::size_t>(cell.row) * spec_.cols + cell.col;
  }
  GridSpec spec_;
  std::vector<T> cells_;
};

// One binary layer.
using Mask = Grid<std::uint8_t>;

// The label of one camera image: bit c of a cell is class c (label-semantics.md),
// the bit after the last class is INVALID. Fits the 16-bit PNG the paper reads.
using LabelBits = Grid<std::uint16_t>;

}  // namespace bev
