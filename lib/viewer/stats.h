#pragma once

#include <span>
#include <string>

#include "records/class_stats.h"
#include "viewer/label_set.h"

namespace bev::viewer {

// Cell counts of one label or a set of labels: records' ClassCounts (the one
// counting rule, shared with `bevforge stats`). A cell is visible when its
// INVALID bit is clear; class counts are over visible cells only, so
// positive[c] / visible_cells is the fraction a trainer learns from. Sets add
// with +=.
using ClassStats = records::ClassCounts;

// The counts of one label of `num_classes` classes (bit num_classes = INVALID).
ClassStats CountClasses(const Label& label, int num_classes);

// A fixed-width text table: one line per class (bit, name, cells, fraction of
// visible cells), then INVALID and visible totals.
std::string FormatStatsTable(const ClassStats& stats, std::span<const std::string> class_names);

}  // namespace bev::viewer
