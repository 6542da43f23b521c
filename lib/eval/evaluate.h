#pragma once

#include <cstddef>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "eval/metrics.h"
#include "records/label_reader.h"

namespace bev::eval {

// Where a key's sample was recorded, for the breakdowns.
struct SampleTags {
  std::string scene;
  std::string location;  // empty: unknown
  bool night = false;    // the scene description says "night"
  bool rain = false;     // ... "rain"
  bool has_conditions = false;  // night/rain known (a scene description was read)
};

struct EvalOptions {
  bool pon = true;
  bool bevfusion = true;
  double threshold = 0.5;  // PON: score > threshold
  bool allow_missing = false;
  bool pr_curves = false;  // count the PR histograms (plots)
  double distance_bin_m = 5.0;
  int jobs = 0;  // 0: every core
  // Scene / location / conditions by label key; keys absent here get the
  // shard manifest's group as scene, if any.
  std::map<std::string, SampleTags> tags;
  // Score only labels whose scene is listed (needs a scene for every key).
  std::optional<std::set<std::string>> scenes;
};

// Counts of one breakdown group (a scene, a location, "night", ...).
struct GroupCounts {
  std::string name;
  std::size_t samples = 0;
  std::vector<ClassCounts> classes;
};

struct EvalResult {
  records::LabelSetSpec spec;
  std::string labels_source;       // "PNG layout" | "shards"
  std::string predictions_source;  // PredictionSet::description
  std::size_t labels_listed = 0;   // in the output before the scene filter
  std::size_t samples = 0;         // scored
  std::vector<std::string> missing_keys;  // labels without predictions (--allow-missing)
  std::vector<std::string> extra_keys;    // predictions without a label
  std::vector<std::string> unscored_by_filter;  // (only counted)
  CountTotals totals;
  bool has_scenes = false;      // per-scene breakdown available
  bool has_locations = false;
  bool has_conditions = false;
  std::vector<GroupCounts> by_scene;
  std::vector<GroupCounts> by_location;
  std::vector<GroupCounts> by_condition;  // "day", "night", "rain", "no rain"
  EvalOptions options;
};

// Scores the predictions under `pred_dir` against the labels of `labels_dir`
// in one streaming pass (a sample's labels and predictions are read, counted
// and dropped; tar shards are read one pair at a time), on `options.jobs`
// threads. The counts are integer sums, so the result does not depend on the
// thread count. Throws InputError naming the key on a missing or extra key
// (unless allow_missing), and on any bad prediction.
EvalResult Evaluate(const std::filesystem::path& labels_dir, const std::filesystem::path& pred_dir,
                    const EvalOptions& options);

}  // namespace bev::eval
