#include "splits/assign.h"

#include <algorithm>
#include <map>
#include <numeric>
#include <random>

#include "core/check.h"

namespace bev::splits {
namespace {

constexpr double kLocationWeight = 100.0;
// A change must gain more than rounding noise, or the search could cycle.
constexpr double kMinGain = 1e-12;

// Per-group totals in dense index spaces, and the running val sums, so one
// move costs O(locations + classes + conditions).
class Objective {
 public:
  Objective(std::span<const SceneInfo> scenes, std::span<const std::vector<int>> groups,
            const AssignOptions& options)
      : fraction_(options.val_fraction) {
    std::map<std::string, int> location_index;
    for (const SceneInfo& s : scenes) location_index.emplace(s.location, 0);
    int next = 0;
    for (auto& [name, index] : location_index) index = next++;
    std::size_t num_classes = 0;
    for (const SceneInfo& s : scenes) num_classes = std::max(num_classes, s.class_counts.size());
    const std::size_t num_conditions = options.condition_words.size();

    group_location_.resize(groups.size());
    group_classes_.assign(groups.size(), std::vector<double>(num_classes, 0.0));
    group_conditions_.assign(groups.size(), std::vector<double>(num_conditions, 0.0));
    group_size_.assign(groups.size(), 0.0);
    location_total_.assign(location_index.size(), 0.0);
    class_total_.assign(num_classes, 0.0);
    condition_total_.assign(num_conditions, 0.0);
    for (std::size_t g = 0; g < groups.size(); ++g) {
      BEV_CHECK(!groups[g].empty());
      group_location_[g] = location_index.at(scenes[groups[g].front()].location);
      for (const int i : groups[g]) {
        const SceneInfo& s = scenes[i];
        BEV_CHECK(location_index.at(s.location) == group_location_[g]);
        group_size_[g] += 1;
        for (std::size_t c = 0; c < s.class_counts.size(); ++c)
          group_classes_[g][c] += static_cast<double>(s.class_counts[c]);
        for (std::size_t k = 0; k < num_conditions; ++k)
          if (std::find(s.conditions.begin(), s.conditions.end(), options.condition_words[k]) !=
              s.conditions.end())
            group_conditions_[g][k] += 1;
      }
      location_total_[group_location_[g]] += group_size_[g];
      for (std::size_t c = 0; c < num_classes; ++c) class_total_[c] += group_classes_[g][c];
      for (std::size_t k = 0; k < num_conditions; ++k) condition_total_[k] += group_conditions_[g][k];
    }
    location_val_.assign(location_total_.size(), 0.0);
    class_val_.assign(num_classes, 0.0);
    condition_val_.assign(num_conditions, 0.0);
    is_val_.assign(groups.size(), false);
  }

  bool is_val(std::size_t g) const { return is_val_[g]; }
  int location(std::size_t g) const { return group_location_[g]; }
  double size(std::size_t g) const { return group_size_[g]; }

  void Flip(std::size_t g) {
    const double sign = is_val_[g] ? -1.0 : 1.0;
    is_val_[g] = !is_val_[g];
    location_val_[group_location_[g]] += sign * group_size_[g];
    for (std::size_t c = 0; c < class_val_.size(); ++c) class_val_[c] += sign * group_classes_[g][c];
    for (std::size_t k = 0; k < condition_val_.size(); ++k)
      condition_val_[k] += sign * group_conditions_[g][k];
  }

  double Value() const {
    double location_term = 0;
    for (std::size_t l = 0; l < location_total_.size(); ++l) {
      const double d = location_val_[l] - fraction_ * location_total_[l];
      location_term += d * d;
    }
    return kLocationWeight * location_term + MeanSquaredFractionError(class_val_, class_total_) +
           MeanSquaredFractionError(condition_val_, condition_total_);
  }

 private:
  double MeanSquaredFractionError(const std::vector<double>& val,
                                  const std::vector<double>& total) const {
    double sum = 0;
    int used = 0;
    for (std::size_t i = 0; i < total.size(); ++i) {
      if (total[i] <= 0) continue;
      const double d = val[i] / total[i] - fraction_;
      sum += d * d;
      ++used;
    }
    return used > 0 ? sum / used : 0.0;
  }

  double fraction_;
  std::vector<int> group_location_;
  std::vector<double> group_size_;
  std::vector<std::vector<double>> group_classes_, group_conditions_;
  std::vector<double> location_total_, class_total_, condition_total_;
  std::vector<double> location_val_, class_val_, condition_val_;
  std::vector<bool> is_val_;
};

}  // namespace

Assignment AssignGroups(std::span<const SceneInfo> scenes,
                        std::span<const std::vector<int>> groups, const AssignOptions& options) {
  BEV_CHECK(options.val_fraction >= 0 && options.val_fraction <= 1);
  Objective objective(scenes, groups, options);
  std::mt19937_64 rng(options.seed);

  std::vector<std::size_t> order(groups.size());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), rng);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return objective.size(a) > objective.size(b);
  });
  double value = objective.Value();
  for (const std::size_t g : order) {
    objective.Flip(g);
    const double with_val = objective.Value();
    if (with_val < value - kMinGain) {
      value = with_val;
    } else {
      objective.Flip(g);
    }
  }

  for (int pass = 0; pass < options.max_passes; ++pass) {
    bool changed = false;
    std::shuffle(order.begin(), order.end(), rng);
    for (const std::size_t g : order) {
      objective.Flip(g);
      const double moved = objective.Value();
      if (moved < value - kMinGain) {
        value = moved;
        changed = true;
        continue;
      }
      objective.Flip(g);
      // A swap keeps the location's val count when the sizes match, so it
      // can improve the balance terms where a single move cannot.
      for (const std::size_t h : order) {
        if (h == g || objective.location(h) != objective.location(g) ||
            objective.is_val(h) == objective.is_val(g))
          continue;
        objective.Flip(g);
        objective.Flip(h);
        const double swapped = objective.Value();
        if (swapped < value - kMinGain) {
          value = swapped;
          changed = true;
          break;
        }
        objective.Flip(h);
        objective.Flip(g);
      }
    }
    if (!changed) break;
  }

  Assignment assignment;
  assignment.is_val.assign(scenes.size(), false);
  for (std::size_t g = 0; g < groups.size(); ++g)
    for (const int i : groups[g]) assignment.is_val[i] = objective.is_val(g);
  assignment.objective = value;
  return assignment;
}

Balance MeasureBalance(std::span<const SceneInfo> scenes, const std::vector<bool>& is_val,
                       std::span<const std::string_view> class_names,
                       std::span<const std::string> condition_words) {
  BEV_CHECK(is_val.size() == scenes.size());
  Balance balance;
  std::map<std::string, BalanceRow> locations;
  std::vector<BalanceRow> classes(class_names.size());
  for (std::size_t c = 0; c < class_names.size(); ++c) classes[c].name = class_names[c];
  balance.conditions.resize(condition_words.size());
  for (std::size_t k = 0; k < condition_words.size(); ++k)
    balance.conditions[k].name = condition_words[k];
  const auto add = [&](BalanceRow* row, bool val, std::int64_t n) { (val ? row->val : row->train) += n; };
  for (std::size_t i = 0; i < scenes.size(); ++i) {
    const SceneInfo& s = scenes[i];
    BalanceRow& row = locations[s.location];
    row.name = s.location;
    add(&row, is_val[i], 1);
    BEV_CHECK(s.class_counts.size() <= class_names.size());
    for (std::size_t c = 0; c < s.class_counts.size(); ++c) add(&classes[c], is_val[i], s.class_counts[c]);
    for (std::size_t k = 0; k < condition_words.size(); ++k)
      if (std::find(s.conditions.begin(), s.conditions.end(), condition_words[k]) != s.conditions.end())
        add(&balance.conditions[k], is_val[i], 1);
  }
  for (auto& [name, row] : locations) balance.locations.push_back(row);
  for (BalanceRow& row : classes)
    if (row.train + row.val > 0) balance.classes.push_back(std::move(row));
  return balance;
}

}  // namespace bev::splits
