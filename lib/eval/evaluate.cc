#include "eval/evaluate.h"

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <unordered_map>

#include "core/files.h"
#include "core/input_error.h"
#include "eval/predictions.h"
#include "records/tar_shards.h"

namespace bev::eval {
namespace {

// One label with its prediction, in the order work is done.
struct WorkItem {
  const records::LabelLocation* label = nullptr;
  const PredictionLocation* prediction = nullptr;
  const SampleTags* tags = nullptr;
};

// A run of work items read together: the items of one (label tar, prediction
// tar) pair, or up to kChunk items read file by file.
struct WorkUnit {
  std::size_t begin = 0;
  std::size_t end = 0;
};
constexpr std::size_t kChunk = 32;

struct Breakdowns {
  std::map<std::string, GroupCounts> scene, location, condition;
};

void AddTo(std::map<std::string, GroupCounts>* groups, const std::string& name,
           const std::vector<ClassCounts>& counts) {
  GroupCounts& group = (*groups)[name];
  if (group.classes.empty()) {
    group.name = name;
    group.classes.resize(counts.size());
  }
  ++group.samples;
  for (std::size_t c = 0; c < counts.size(); ++c) group.classes[c] += counts[c];
}

void Merge(std::map<std::string, GroupCounts>* into, const std::map<std::string, GroupCounts>& from) {
  for (const auto& [name, group] : from) {
    GroupCounts& target = (*into)[name];
    if (target.classes.empty()) {
      target.name = name;
      target.classes.resize(group.classes.size());
    }
    target.samples += group.samples;
    for (std::size_t c = 0; c < group.classes.size(); ++c) target.classes[c] += group.classes[c];
  }
}

std::vector<GroupCounts> Values(const std::map<std::string, GroupCounts>& groups) {
  std::vector<GroupCounts> out;
  for (const auto& [name, group] : groups) out.push_back(group);
  return out;
}

// What one worker keeps between units.
struct Worker {
  CountTotals totals;
  Breakdowns breakdowns;
  std::vector<std::uint64_t> label_words;
  std::vector<std::uint64_t> scratch_words;
  std::vector<std::uint8_t> levels;
  std::vector<std::uint8_t> mask;
  std::vector<std::uint8_t> file_bytes;
  std::vector<ClassCounts> sample;
  PredictionMembers file_members;
};

std::string SuffixAfterKey(const std::filesystem::path& file) {
  const std::string name = file.filename().string();
  const std::size_t dot = name.find('.');
  return dot == std::string::npos ? "" : name.substr(dot + 1);
}

}  // namespace

EvalResult Evaluate(const std::filesystem::path& labels_dir, const std::filesystem::path& pred_dir,
                    const EvalOptions& options) {
  EvalResult result;
  result.options = options;
  result.spec = records::ReadLabelSetSpec(labels_dir / "labels.json");
  const records::LabelSetSpec& spec = result.spec;
  const records::LabelListing listing = records::ListLabels(labels_dir, spec);
  result.labels_source = listing.from_shards ? "shards" : "PNG layout";
  result.labels_listed = listing.labels.size();

  // Tags per label: given ones, else the shard group as the scene.
  std::vector<SampleTags> tags(listing.labels.size());
  std::size_t with_scene = 0, with_location = 0, with_conditions = 0;
  for (std::size_t i = 0; i < listing.labels.size(); ++i) {
    const auto given = options.tags.find(listing.labels[i].key);
    if (given != options.tags.end()) tags[i] = given->second;
    if (tags[i].scene.empty()) tags[i].scene = listing.labels[i].group;
    with_scene += !tags[i].scene.empty();
    with_location += !tags[i].location.empty();
    with_conditions += tags[i].has_conditions;
  }
  const std::size_t n = listing.labels.size();
  result.has_scenes = n > 0 && with_scene == n;
  result.has_locations = n > 0 && with_location == n;
  result.has_conditions = n > 0 && with_conditions == n;

  const PredictionSet predictions = IndexPredictions(pred_dir);
  result.predictions_source = predictions.description;

  std::vector<WorkItem> items;
  std::set<std::string> label_keys;
  for (std::size_t i = 0; i < listing.labels.size(); ++i) {
    const records::LabelLocation& label = listing.labels[i];
    label_keys.insert(label.key);
    if (options.scenes) {
      if (tags[i].scene.empty())
        throw InputError(label.file, label.key, "scene",
                         "no scene known for this label, so --split/--scenes cannot select it "
                         "(give --dataroot, or score shards whose manifest names the scenes)");
      if (!options.scenes->contains(tags[i].scene)) {
        result.unscored_by_filter.push_back(label.key);
        continue;
      }
    }
    const auto prediction = predictions.by_key.find(label.key);
    if (prediction == predictions.by_key.end()) {
      result.missing_keys.push_back(label.key);
      continue;
    }
    items.push_back({&label, &prediction->second, &tags[i]});
  }
  for (const auto& [key, location] : predictions.by_key)
    if (!label_keys.contains(key)) result.extra_keys.push_back(key);
  if (!options.allow_missing) {
    if (!result.missing_keys.empty())
      throw InputError(pred_dir, result.missing_keys.front(), "key",
                       "no prediction for this label (" + std::to_string(result.missing_keys.size()) +
                           " label(s) without one; --allow-missing counts and skips them)");
    if (!result.extra_keys.empty())
      throw InputError(pred_dir, result.extra_keys.front(), "key",
                       "prediction for a key with no label in " + labels_dir.string() + " (" +
                           std::to_string(result.extra_keys.size()) +
                           " such key(s); --allow-missing counts and ignores them)");
  }

  // Items of one tar pair together, so each tar is read once per pair.
  auto label_tar = [&](const WorkItem& item) {
    return listing.from_shards ? item.label->file : std::filesystem::path();
  };
  std::stable_sort(items.begin(), items.end(), [&](const WorkItem& a, const WorkItem& b) {
    const auto ta = label_tar(a), tb = label_tar(b);
    if (ta != tb) return ta < tb;
    return a.prediction->tar < b.prediction->tar;
  });
  std::vector<WorkUnit> units;
  for (std::size_t i = 0; i < items.size(); ++i) {
    const bool same_pair = !units.empty() && label_tar(items[i]) == label_tar(items[units.back().begin]) &&
                           items[i].prediction->tar == items[units.back().begin].prediction->tar;
    const bool any_tar = listing.from_shards || !items[i].prediction->tar.empty();
    if (same_pair && (any_tar || i - units.back().begin < kChunk)) units.back().end = i + 1;
    else units.push_back({i, i + 1});
  }

  const ScoreCuts byte_cuts = ByteScoreCuts(options.threshold);
  const ScoreCuts float_cuts = FloatScoreCuts(options.threshold);
  std::vector<double> row_centre(spec.rows), col_centre(spec.cols);
  for (int r = 0; r < spec.rows; ++r) row_centre[r] = spec.RowCentreM(r);
  for (int c = 0; c < spec.cols; ++c) col_centre[c] = spec.ColCentreM(c);
  const DistancePlan plan = PlanDistanceBins(row_centre, col_centre, options.distance_bin_m);
  const CountOptions count_options{.bevfusion = options.bevfusion, .pr_histogram = options.pr_curves};
  const std::size_t num_classes = spec.num_layers();
  const std::string label_member = "labels." + spec.file_extension();

  auto run_unit = [&](const WorkUnit& unit, Worker* w) {
    std::unordered_map<std::string, std::vector<std::uint8_t>> label_members;
    std::unordered_map<std::string, PredictionMembers> prediction_members;
    const WorkItem& first = items[unit.begin];
    if (listing.from_shards) {
      for (records::ShardSample& sample :
           records::GroupTarSamples(first.label->file, records::ReadTar(first.label->file)))
        for (records::ShardMember& member : sample.members)
          if (member.suffix == label_member) label_members[sample.key] = std::move(member.bytes);
    }
    if (!first.prediction->tar.empty()) {
      for (records::ShardSample& sample : records::GroupTarSamples(
               first.prediction->tar, records::ReadTar(first.prediction->tar))) {
        PredictionMembers& members = prediction_members[sample.key];
        for (records::ShardMember& member : sample.members)
          members.emplace_back(member.suffix, std::move(member.bytes));
      }
    }
    for (std::size_t i = unit.begin; i < unit.end; ++i) {
      const WorkItem& item = items[i];
      const std::string& key = item.label->key;
      std::string label_source;
      if (listing.from_shards) {
        label_source = item.label->file.string() + ":" + key + "." + label_member;
        const auto found = label_members.find(key);
        if (found == label_members.end())
          throw InputError(item.label->file, key, label_member, "the manifest lists it but the tar has no such member");
        records::DecodeLabel(found->second, spec, label_source, &w->label_words);
      } else {
        label_source = item.label->file.string();
        ReadFileInto(item.label->file, &w->file_bytes);
        records::DecodeLabel(w->file_bytes, spec, label_source, &w->label_words);
      }
      const PredictionMembers* members = &w->file_members;
      std::string pred_source;
      if (!item.prediction->tar.empty()) {
        pred_source = item.prediction->tar.string();
        members = &prediction_members.at(key);
      } else {
        pred_source = pred_dir.string();
        // Reused buffers: a fresh one per file costs a zero-fill and page faults.
        const auto& files = item.prediction->files;
        w->file_members.resize(files.size());
        for (std::size_t f = 0; f < files.size(); ++f) {
          w->file_members[f].first = item.prediction->label_file ? label_member : SuffixAfterKey(files[f]);
          ReadFileInto(files[f], &w->file_members[f].second);
        }
      }
      const ScoreCuts* cuts = DecodePredictionLevels(*members, key, pred_source, spec, byte_cuts,
                                                     float_cuts, &w->levels, &w->scratch_words);
      CountSample(w->label_words, spec.num_layers(), spec.invalid_bit, w->levels, *cuts, plan,
                  count_options, &w->totals, &w->sample, &w->mask);
      const SampleTags& t = *item.tags;
      if (!t.scene.empty()) AddTo(&w->breakdowns.scene, t.scene, w->sample);
      if (!t.location.empty()) AddTo(&w->breakdowns.location, t.location, w->sample);
      if (t.has_conditions) {
        AddTo(&w->breakdowns.condition, t.night ? "night" : "day", w->sample);
        AddTo(&w->breakdowns.condition, t.rain ? "rain" : "no rain", w->sample);
      }
    }
  };

  const int jobs = options.jobs > 0 ? options.jobs
                                    : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  std::vector<Worker> workers(std::max(1, std::min<int>(jobs, static_cast<int>(units.size()))));
  for (Worker& w : workers) w.totals.Resize(num_classes, plan.num_bins);
  std::atomic<std::size_t> next_unit{0};
  std::atomic<bool> failed{false};
  // The error of the earliest unit wins, so the message does not depend on timing.
  std::mutex error_mutex;
  std::size_t error_unit = units.size();
  std::exception_ptr error;
  auto work = [&](Worker* w) {
    for (;;) {
      const std::size_t u = next_unit.fetch_add(1);
      if (u >= units.size() || failed.load()) return;
      try {
        run_unit(units[u], w);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (u < error_unit) {
          error_unit = u;
          error = std::current_exception();
        }
        failed = true;
      }
    }
  };
  std::vector<std::thread> threads;
  for (std::size_t t = 1; t < workers.size(); ++t) threads.emplace_back(work, &workers[t]);
  work(&workers[0]);
  for (std::thread& t : threads) t.join();
  if (error) std::rethrow_exception(error);

  result.samples = items.size();
  result.totals.Resize(num_classes, plan.num_bins);
  Breakdowns all;
  for (const Worker& w : workers) {
    result.totals += w.totals;
    Merge(&all.scene, w.breakdowns.scene);
    Merge(&all.location, w.breakdowns.location);
    Merge(&all.condition, w.breakdowns.condition);
  }
  if (!options.pr_curves) result.totals.pr.clear();
  if (result.has_scenes) result.by_scene = Values(all.scene);
  if (result.has_locations) result.by_location = Values(all.location);
  if (result.has_conditions) result.by_condition = Values(all.condition);
  return result;
}

}  // namespace bev::eval
