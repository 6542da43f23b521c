#include "viewer/stats.h"

#include <cstdio>

#include "core/check.h"

namespace bev::viewer {

ClassStats CountClasses(const Label& label, int num_classes) {
  ClassStats stats;
  stats.num_labels = 1;
  stats.class_cells.assign(static_cast<std::size_t>(num_classes), 0);
  stats.total_cells = static_cast<std::int64_t>(label.size());
  const std::uint64_t invalid_mask = std::uint64_t{1} << num_classes;
  const std::uint64_t* values = label.data();
  for (std::size_t i = 0; i < label.size(); ++i) {
    if (values[i] & invalid_mask) continue;
    ++stats.visible_cells;
    for (int c = 0; c < num_classes; ++c)
      if (values[i] & (std::uint64_t{1} << c)) ++stats.class_cells[static_cast<std::size_t>(c)];
  }
  return stats;
}

void Accumulate(const ClassStats& more, ClassStats* total) {
  if (total->class_cells.empty()) total->class_cells.assign(more.class_cells.size(), 0);
  BEV_CHECK(total->class_cells.size() == more.class_cells.size());
  total->num_labels += more.num_labels;
  total->total_cells += more.total_cells;
  total->visible_cells += more.visible_cells;
  for (std::size_t c = 0; c < more.class_cells.size(); ++c)
    total->class_cells[c] += more.class_cells[c];
}

std::string FormatStatsTable(const ClassStats& stats, std::span<const std::string> class_names) {
  BEV_CHECK(class_names.size() == stats.class_cells.size());
  std::string out;
  char line[160];
  std::snprintf(line, sizeof line, "%-4s %-22s %12s %10s\n", "bit", "class", "cells",
                "%visible");
  out += line;
  for (std::size_t c = 0; c < class_names.size(); ++c) {
    std::snprintf(line, sizeof line, "%-4zu %-22s %12lld %9.3f%%\n", c, class_names[c].c_str(),
                  static_cast<long long>(stats.class_cells[c]),
                  100.0 * stats.ClassFraction(static_cast<int>(c)));
    out += line;
  }
  std::snprintf(line, sizeof line, "%-4zu %-22s %12lld %9.3f%% of all cells\n",
                class_names.size(), "INVALID",
                static_cast<long long>(stats.total_cells - stats.visible_cells),
                stats.total_cells == 0 ? 0.0 : 100.0 - 100.0 * stats.VisibleFraction());
  out += line;
  std::snprintf(line, sizeof line, "%-4s %-22s %12lld %9.3f%% of all cells\n", "", "visible",
                static_cast<long long>(stats.visible_cells), 100.0 * stats.VisibleFraction());
  out += line;
  std::snprintf(line, sizeof line, "labels: %lld, cells: %lld\n",
                static_cast<long long>(stats.num_labels),
                static_cast<long long>(stats.total_cells));
  out += line;
  return out;
}

}  // namespace bev::viewer
