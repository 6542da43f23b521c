#include <algorithm>
#include <filesystem>
#include <iostream>
#include <map>
#include <set>

#include "core/files.h"
#include "core/input_error.h"
#include "fusemap/split_overlap.h"
#include "pipeline/dataset_source.h"
#include "pipeline/name_list.h"
#include "splits/assign.h"
#include "splits/overlap.h"
#include "splits/region.h"
#include "splits/report.h"
#include "tools/subcommands.h"

namespace bev::tools {
namespace {

namespace fs = std::filesystem;

struct DatasetFlags {
  std::string dataset = "nuscenes";
  fs::path dataroot;
  std::string version = "v1.0-trainval";
  // Argoverse: use every Nth LiDAR sweep (10 Hz) for footprints and counts.
  int sweep_stride = 5;
  double tolerance_m2 = 1.0;
};

struct CheckFlags {
  DatasetFlags data;
  fs::path train_file, val_file;
  std::string preset;
  fs::path json_out;
  fs::path maps_dir;      // fused per-scene maps (bevforge fuse) to draw the overlap on
  fs::path figures_dir;   // where overlap-<location>.png go (default: maps_dir)
  bool fail_on_overlap = false;
};

struct MakeFlags {
  DatasetFlags data;
  std::string name;
  fs::path out_dir;
  double val_fraction = 0.2;
  std::uint64_t seed = 0;
};

// The scenes (nuScenes) or logs (Argoverse) as the split tools see them.
std::vector<splits::SceneInfo> LoadScenes(pipeline::DatasetSource& source, const DatasetFlags& flags) {
  std::vector<splits::SceneInfo> scenes;
  for (pipeline::GroupSummary& group : source.SummarizeGroups(flags.sweep_stride)) {
    splits::SceneInfo info;
    info.name = std::move(group.info.name);
    info.location = std::move(group.info.location);
    info.class_counts = std::move(group.class_counts);
    info.conditions =
        splits::ConditionWordsIn(group.info.description, splits::DefaultConditionWords());
    info.ground_quads_world.reserve(group.world_from_cameras.size());
    for (const geom::Rigid3& world_from_camera : group.world_from_cameras)
      info.ground_quads_world.push_back(splits::CameraGroundQuad(world_from_camera));
    scenes.push_back(std::move(info));
  }
  return scenes;
}

std::unique_ptr<pipeline::DatasetSource> OpenSource(const DatasetFlags& flags) {
  return pipeline::OpenDatasetSource(
      {.dataset = flags.dataset, .root = flags.dataroot, .version = flags.version, .labels_json = {}});
}

// Indices of `names` in `scenes`; every name must be known (RequireKnownNames did that).
std::vector<int> IndicesOf(const std::vector<splits::SceneInfo>& scenes,
                           const std::vector<std::string>& names) {
  std::map<std::string, int> index;
  for (std::size_t i = 0; i < scenes.size(); ++i) index.emplace(scenes[i].name, static_cast<int>(i));
  std::vector<int> out;
  out.reserve(names.size());
  for (const std::string& name : names) out.push_back(index.at(name));
  return out;
}

struct TrainVal {
  std::vector<std::string> train, val;
};

// A user's lists: every name must be a scene of the dataset, and no scene in both.
TrainVal ReadUserLists(const CheckFlags& flags, const std::vector<std::string>& known,
                       const std::string& unit) {
  const pipeline::NameList train = pipeline::ReadNameList(flags.train_file);
  const pipeline::NameList val = pipeline::ReadNameList(flags.val_file);
  pipeline::RequireKnownNames(train, known, unit);
  pipeline::RequireKnownNames(val, known, unit);
  const std::vector<std::string> train_names = train.names();
  const std::set<std::string> train_set(train_names.begin(), train_names.end());
  for (const pipeline::NameListEntry& entry : val.entries)
    if (train_set.count(entry.name))
      throw InputError(val.file, "line " + std::to_string(entry.line), "",
                       unit + " '" + entry.name + "' is also in " + flags.train_file.string());
  return {train_names, val.names()};
}

// A shipped split, restricted to the scenes this dataset copy has (a mini or
// partial download): the skipped count is printed.
TrainVal ReadPreset(const CheckFlags& flags, const std::vector<std::string>& known,
                    pipeline::DatasetSource& source) {
  const pipeline::PresetSplit preset = source.ResolvePreset(flags.preset);
  if (preset.from_folders) return {preset.train, preset.val};
  TrainVal out;
  const std::set<std::string> known_set(known.begin(), known.end());
  int skipped = 0;
  const auto keep = [&](const std::string& split, std::vector<std::string>* names) {
    for (const std::string& name :
         pipeline::ReadNameList(pipeline::SplitFile(flags.data.dataset, split)).names()) {
      if (known_set.count(name)) {
        names->push_back(name);
      } else {
        ++skipped;
      }
    }
  };
  keep(preset.train_list, &out.train);
  keep(preset.val_list, &out.val);
  std::cout << "preset " << preset.train_list << " / " << preset.val_list << ": "
            << out.train.size() << " train, " << out.val.size() << " val";
  if (skipped > 0) std::cout << " (" << skipped << " listed names not in this dataset, skipped)";
  std::cout << "\n";
  return out;
}

std::vector<std::string> Names(const std::vector<splits::SceneInfo>& scenes) {
  std::vector<std::string> names;
  names.reserve(scenes.size());
  for (const splits::SceneInfo& s : scenes) names.push_back(s.name);
  return names;
}

int RunCheck(const CheckFlags& flags) {
  const std::unique_ptr<pipeline::DatasetSource> source = OpenSource(flags.data);
  const std::vector<splits::SceneInfo> scenes = LoadScenes(*source, flags.data);
  const std::vector<std::string> known = Names(scenes);
  const TrainVal lists = flags.preset.empty() ? ReadUserLists(flags, known, source->group_unit())
                                              : ReadPreset(flags, known, *source);
  const std::vector<splits::Region> footprints = splits::SceneFootprints(scenes);
  const splits::OverlapReport report =
      splits::MeasureOverlap(scenes, footprints, IndicesOf(scenes, lists.train),
                             IndicesOf(scenes, lists.val), flags.data.tolerance_m2);
  std::cout << splits::OverlapReportTable(report);
  if (!flags.json_out.empty()) WriteFileAtomic(flags.json_out, splits::OverlapReportJson(report));
  if (!flags.maps_dir.empty()) {
    const fs::path figures = flags.figures_dir.empty() ? flags.maps_dir : flags.figures_dir;
    const auto overlaps = fusemap::DrawSplitOverlap(
        flags.maps_dir, std::set<std::string>(lists.train.begin(), lists.train.end()),
        std::set<std::string>(lists.val.begin(), lists.val.end()));
    for (const fusemap::LocationOverlap& o : overlaps) {
      const fs::path file = figures / ("overlap-" + o.location + ".png");
      WriteFileAtomic(file, o.figure_png);
      std::cout << "wrote " << file.string() << " (" << o.location << ": " << o.train_maps << " train, "
                << o.val_maps << " val maps; observed val " << o.val_m2 << " m2, also by train " << o.both_m2
                << " m2)\n";
    }
    if (overlaps.empty())
      std::cout << "no location of " << flags.maps_dir.string()
                << " has fused maps of both train and val scenes (bevforge fuse, one map per scene)\n";
  }
  return flags.fail_on_overlap && report.ExceedsTolerance() ? 3 : 0;
}

int RunMake(const MakeFlags& flags) {
  const std::unique_ptr<pipeline::DatasetSource> source = OpenSource(flags.data);
  const std::vector<splits::SceneInfo> scenes = LoadScenes(*source, flags.data);
  const std::vector<splits::Region> footprints = splits::SceneFootprints(scenes);
  const std::vector<std::vector<int>> groups =
      splits::GroupOverlappingScenes(scenes, footprints, flags.data.tolerance_m2);
  splits::AssignOptions options;
  options.val_fraction = flags.val_fraction;
  options.seed = flags.seed;
  // Logs without a description (Argoverse) have no weather or time words.
  if (!source->has_descriptions()) options.condition_words.clear();
  const splits::Assignment assignment = splits::AssignGroups(scenes, groups, options);

  splits::SplitSummary summary;
  summary.dataset = flags.data.dataset;
  summary.name = flags.name;
  summary.val_fraction_target = flags.val_fraction;
  summary.seed = flags.seed;
  summary.tolerance_m2 = flags.data.tolerance_m2;
  summary.objective = assignment.objective;
  std::vector<int> train, val;
  for (std::size_t i = 0; i < scenes.size(); ++i) {
    (assignment.is_val[i] ? val : train).push_back(static_cast<int>(i));
    (assignment.is_val[i] ? summary.val : summary.train).push_back(scenes[i].name);
  }
  std::sort(summary.train.begin(), summary.train.end());
  std::sort(summary.val.begin(), summary.val.end());
  for (const std::vector<int>& group : groups) {
    std::vector<std::string> names;
    for (const int i : group) names.push_back(scenes[i].name);
    summary.groups.push_back(std::move(names));
  }
  summary.overlap_area_m2 =
      splits::MeasureOverlap(scenes, footprints, train, val, flags.data.tolerance_m2).overlap_area_m2;
  summary.balance = splits::MeasureBalance(scenes, assignment.is_val, source->ClassNames(),
                                           options.condition_words);

  const auto list_text = [](const std::vector<std::string>& names) {
    std::string text;
    for (const std::string& name : names) text += name + "\n";
    return text;
  };
  WriteFileAtomic(flags.out_dir / (flags.name + "-train.txt"), list_text(summary.train));
  WriteFileAtomic(flags.out_dir / (flags.name + "-val.txt"), list_text(summary.val));
  WriteFileAtomic(flags.out_dir / (flags.name + "-report.json"), splits::SplitSummaryJson(summary));

  std::size_t largest = 0;
  for (const std::vector<int>& group : groups) largest = std::max(largest, group.size());
  std::cout << scenes.size() << " scenes in " << groups.size() << " groups (largest " << largest
            << "), " << summary.train.size() << " train, " << summary.val.size() << " val; "
            << "val area also in train: " << summary.overlap_area_m2 << " m2\n"
            << splits::BalanceTable(summary.balance) << "wrote " << flags.out_dir.string() << "/"
            << flags.name << "-{train,val}.txt and " << flags.name << "-report.json\n";
  return 0;
}

void AddDatasetFlags(CLI::App* sub, DatasetFlags* flags) {
  sub->add_option("--dataset", flags->dataset, "nuscenes or argoverse")
      ->check(CLI::IsMember({"nuscenes", "argoverse"}))
      ->capture_default_str();
  sub->add_option("--dataroot", flags->dataroot,
                  "nuScenes root (holds <version>/), or Argoverse tracking root (holds <split>/<log>/)")
      ->required()
      ->check(CLI::ExistingDirectory);
  sub->add_option("--version", flags->version, "nuScenes table version")->capture_default_str();
  sub->add_option("--sweep-stride", flags->sweep_stride,
                  "Argoverse: use every Nth LiDAR sweep (10 Hz) for footprints and counts")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_option("--tolerance-m2", flags->tolerance_m2,
                  "Shared ground area (m2) below which two scenes do not count as overlapping")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
}

}  // namespace

void RegisterSplits(CLI::App& app, Action* action) {
  CLI::App* splits = app.add_subcommand(
      "splits", "Check or make train/val splits whose val roads train never saw");
  splits->require_subcommand(1);

  // Flags outlive the parse: the action reads them after CLI11 returns.
  static CheckFlags check_storage;
  CheckFlags* check_flags = &check_storage;
  CLI::App* check = splits->add_subcommand(
      "check",
      "How much val ground area (union of its camera grids) train also covers; exit 3 with "
      "--fail-on-overlap when that exceeds the tolerance");
  AddDatasetFlags(check, &check_flags->data);
  auto* train = check->add_option("--train", check_flags->train_file, "Train list, one name a line");
  auto* val = check->add_option("--val", check_flags->val_file, "Val list, one name a line");
  train->needs(val);
  val->needs(train);
  check->add_option("--preset", check_flags->preset,
                    "A shipped split: official (nuScenes devkit / Argoverse folders) or roddick")
      ->check(CLI::IsMember({"official", "roddick"}))
      ->excludes(train)
      ->excludes(val);
  check->add_option("--json", check_flags->json_out, "Also write the report as JSON here");
  check->add_option("--maps", check_flags->maps_dir,
                    "Fused per-scene maps (bevforge fuse MAPDIR): draw where train and val were both "
                    "observed, one overlap-<location>.png per location")
      ->check(CLI::ExistingDirectory);
  check->add_option("--maps-out", check_flags->figures_dir, "Where the overlap figures go (default: --maps)");
  check->add_flag("--fail-on-overlap", check_flags->fail_on_overlap,
                  "Exit 3 when the overlap exceeds --tolerance-m2");
  check->callback([=] {
    if (check_flags->preset.empty() && check_flags->train_file.empty())
      throw CLI::RequiredError("--train/--val or --preset");
    *action = [=] { return RunCheck(*check_flags); };
  });

  static MakeFlags make_storage;
  MakeFlags* make_flags = &make_storage;
  CLI::App* make = splits->add_subcommand(
      "make",
      "Split so that no val scene shares ground with train: overlapping scenes move together, "
      "groups balance val fraction per location, classes and rain/night");
  AddDatasetFlags(make, &make_flags->data);
  make->add_option("--name", make_flags->name, "Output names: <out>/<name>-{train,val}.txt, -report.json")
      ->required()
      ->check([](const std::string& name) {
        return name.empty() || name.find('/') != std::string::npos ? "a file name without '/'"
                                                                   : std::string();
      });
  make->add_option("--out", make_flags->out_dir, "Output directory")->required();
  make->add_option("--val-fraction", make_flags->val_fraction, "Target val share of each location's scenes")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  make->add_option("--seed", make_flags->seed, "Seed of the search; same seed, same split")
      ->capture_default_str();
  make->callback([=] { *action = [=] { return RunMake(*make_flags); }; });
}

}  // namespace bev::tools
