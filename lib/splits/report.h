#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "splits/assign.h"
#include "splits/overlap.h"

namespace bev::splits {

// `splits check` JSON: {"tolerance_m2", "val_area_m2", "overlap_area_m2",
// "overlap_fraction", "exceeds_tolerance", "locations": [{"location",
// "num_train", "num_val", "train_area_m2", "val_area_m2", "overlap_area_m2"}],
// "overlapping_val_scenes": [{"name", "location", "area_m2", "shared_area_m2"}]}.
std::string OverlapReportJson(const OverlapReport& report);
// The same as a fixed-width table for people.
std::string OverlapReportTable(const OverlapReport& report);

// What `splits make` decided, for its report.
struct SplitSummary {
  std::string dataset;
  std::string name;
  double val_fraction_target = 0;
  std::uint64_t seed = 0;
  double tolerance_m2 = 0;
  double objective = 0;
  // Val area the split's own train half also covers (MeasureOverlap), m²: each
  // train/val pair of scenes shares at most the tolerance, so 0 with tolerance 0.
  double overlap_area_m2 = 0;
  std::vector<std::vector<std::string>> groups;  // scene names per group, groups as grouped
  std::vector<std::string> train, val;           // sorted names
  Balance balance;
};

// `splits make` JSON: the fields of SplitSummary, "groups" holding only the
// groups of more than one scene (plus "num_groups", "largest_group"), and
// "balance": {"locations"|"classes"|"conditions": [{"name", "train", "val",
// "val_fraction"}]}.
std::string SplitSummaryJson(const SplitSummary& summary);
// The balance as a table: per location, class and condition, train vs val
// counts and the val fraction.
std::string BalanceTable(const Balance& balance);

}  // namespace bev::splits
