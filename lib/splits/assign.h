#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "splits/scene_info.h"

namespace bev::splits {

struct AssignOptions {
  double val_fraction = 0.2;  // target share of each location's scenes in val
  std::uint64_t seed = 0;
  // The condition words balanced across the halves.
  std::vector<std::string> condition_words = DefaultConditionWords();
  // Local-search passes over all groups; each pass that improves nothing ends the search.
  int max_passes = 200;
};

// The split of scenes into two halves, by whole groups.
struct Assignment {
  std::vector<bool> is_val;  // per scene
  // The objective (see AssignGroups) of this assignment.
  double objective = 0;
};

// Puts each group (GroupOverlappingScenes) wholly in train or in val,
// minimising
//   J = 100 * Σ_location (V_loc - f·N_loc)²          scenes, f = val_fraction
//     + mean over classes      (V_c / N_c - f)²      annotation counts
//     + mean over conditions   (V_k / N_k - f)²      scenes with the word
// where V is the val part of each total N (classes and conditions with N = 0
// are left out). The balance terms are at most 1 each, so they only choose
// among assignments whose location fit is within 0.02 scene² of each other:
// the per-location target comes first.
// Search, deterministic for a seed: the groups in a seeded shuffle, stably
// sorted by size (largest first), are placed greedily on the side that lowers
// J; then passes in a fresh seeded order try moving each group to the other
// side and swapping it with each group of the same location on the other side,
// keeping any change that lowers J, until a pass changes nothing.
Assignment AssignGroups(std::span<const SceneInfo> scenes,
                        std::span<const std::vector<int>> groups, const AssignOptions& options);

// Train and val totals of one location, class or condition.
struct BalanceRow {
  std::string name;
  std::int64_t train = 0;
  std::int64_t val = 0;
  double val_fraction() const {
    return train + val > 0 ? static_cast<double>(val) / static_cast<double>(train + val) : 0.0;
  }
};

// The balance an assignment achieves: scenes per location (sorted by name),
// annotations per class (class order; classes with no annotation left out),
// scenes per condition word (in `condition_words` order, all listed).
struct Balance {
  std::vector<BalanceRow> locations;
  std::vector<BalanceRow> classes;
  std::vector<BalanceRow> conditions;
};
Balance MeasureBalance(std::span<const SceneInfo> scenes, const std::vector<bool>& is_val,
                       std::span<const std::string_view> class_names,
                       std::span<const std::string> condition_words);

}  // namespace bev::splits
