#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "core/grid.h"
#include "viewer/label_set.h"

namespace bev::viewer {

// Cell counts of one label or a set of labels. A cell is visible when its
// INVALID bit is clear; class counts are over visible cells only, so
// class_cells[c] / visible_cells is the fraction a trainer learns from.
struct ClassStats {
  std::int64_t num_labels = 0;
  std::int64_t total_cells = 0;
  std::int64_t visible_cells = 0;
  std::vector<std::int64_t> class_cells;  // per class, visible cells with the bit set

  double VisibleFraction() const {
    return total_cells == 0 ? 0.0 : static_cast<double>(visible_cells) / total_cells;
  }
  // Fraction of visible cells in class c (0 when nothing is visible).
  double ClassFraction(int c) const {
    return visible_cells == 0 ? 0.0 : static_cast<double>(class_cells[c]) / visible_cells;
  }
};

ClassStats CountClasses(const Label& label, int num_classes);
// Adds `more` into `*total` (same number of classes).
void Accumulate(const ClassStats& more, ClassStats* total);

// A fixed-width text table: one line per class (bit, name, cells, fraction of
// visible cells), then INVALID and visible totals.
std::string FormatStatsTable(const ClassStats& stats, std::span<const std::string> class_names);

}  // namespace bev::viewer
