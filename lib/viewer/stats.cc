#include "viewer/stats.h"

#include <cstdio>

#include "core/check.h"

namespace bev::viewer {

ClassStats CountClasses(const Label& label, int num_classes) {
  ClassStats stats;
  stats.class_names.resize(static_cast<std::size_t>(num_classes));
  records::AddLabel({label.data(), label.size()}, &stats);
  return stats;
}

std::string FormatStatsTable(const ClassStats& stats, std::span<const std::string> class_names) {
  BEV_CHECK(class_names.size() == stats.positive.size());
  std::string out;
  char line[160];
  std::snprintf(line, sizeof line, "%-4s %-22s %12s %10s\n", "bit", "class", "cells",
                "%visible");
  out += line;
  for (std::size_t c = 0; c < class_names.size(); ++c) {
    std::snprintf(line, sizeof line, "%-4zu %-22s %12lld %9.3f%%\n", c, class_names[c].c_str(),
                  static_cast<long long>(stats.positive[c]),
                  100.0 * stats.ClassFraction(c));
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
                static_cast<long long>(stats.labels),
                static_cast<long long>(stats.total_cells));
  out += line;
  return out;
}

}  // namespace bev::viewer
