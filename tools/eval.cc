#include <algorithm>
#include <iostream>
#include <set>

#include "core/files.h"
#include "core/input_error.h"
#include "eval/evaluate.h"
#include "eval/plots.h"
#include "eval/report.h"
#include "pipeline/dataset_source.h"
#include "pipeline/name_list.h"
#include "splits/scene_info.h"
#include "tools/subcommands.h"

namespace bev::tools {
namespace {

namespace fs = std::filesystem;

struct EvalFlags {
  std::string labels_dir;
  std::string pred_dir;
  std::string protocol = "all";
  std::string split_name;
  std::string scenes_file;
  double threshold = 0.5;
  std::string json_file;
  std::string plots_dir;
  int jobs = 0;
  bool allow_missing = false;
  std::string dataroot;
  std::string version;
  double distance_bin_m = 5.0;
};

// Scene, location and conditions of every label key a dataset copy can have
// (nuScenes: keyframe camera images and samples, the keys of v1 and v2 labels).
std::map<std::string, eval::SampleTags> SceneTags(pipeline::DatasetSource& source) {
  std::vector<eval::SampleTags> by_scene;
  for (const pipeline::GroupInfo& group : source.Groups()) {
    eval::SampleTags tags;
    tags.scene = group.name;
    tags.location = group.location;
    const std::vector<std::string> words =
        splits::ConditionWordsIn(group.description, splits::DefaultConditionWords());
    tags.night = std::find(words.begin(), words.end(), "night") != words.end();
    tags.rain = std::find(words.begin(), words.end(), "rain") != words.end();
    tags.has_conditions = true;
    by_scene.push_back(std::move(tags));
  }
  std::map<std::string, eval::SampleTags> tags;
  for (const auto& [key, scene] : source.KeyGroups()) tags[key] = by_scene[scene];
  return tags;
}

int RunEval(const EvalFlags& flags) {
  const fs::path labels_dir = flags.labels_dir;
  eval::EvalOptions options;
  options.pon = flags.protocol != "bevfusion";
  options.bevfusion = flags.protocol != "pon";
  options.threshold = flags.threshold;
  options.allow_missing = flags.allow_missing;
  options.pr_curves = !flags.plots_dir.empty();
  options.distance_bin_m = flags.distance_bin_m;
  options.jobs = flags.jobs;
  const records::LabelSetSpec spec = records::ReadLabelSetSpec(labels_dir / "labels.json");
  if (!flags.dataroot.empty()) {
    if (spec.dataset != "nuscenes")
      throw std::invalid_argument("--dataroot reads nuScenes scene tables; these labels are " +
                                  spec.dataset);
    const std::string version = flags.version.empty() ? spec.dataset_version : flags.version;
    const std::unique_ptr<pipeline::DatasetSource> source = pipeline::OpenDatasetSource(
        {.dataset = spec.dataset, .root = flags.dataroot, .version = version,
         .labels_json = labels_dir / "labels.json"});
    options.tags = SceneTags(*source);
  }
  if (!flags.split_name.empty() || !flags.scenes_file.empty()) {
    const fs::path file = flags.scenes_file.empty() ? pipeline::SplitFile(spec.dataset, flags.split_name)
                                                    : fs::path(flags.scenes_file);
    const std::vector<std::string> names = pipeline::ReadNameList(file).names();
    options.scenes = std::set<std::string>(names.begin(), names.end());
  }
  const eval::EvalResult result = eval::Evaluate(labels_dir, flags.pred_dir, options);
  std::cout << eval::EvalTable(result);
  if (!flags.json_file.empty()) {
    WriteFileAtomic(flags.json_file, eval::EvalJson(result));
    std::cout << "wrote " << flags.json_file << "\n";
  }
  if (!flags.plots_dir.empty())
    for (const fs::path& path : eval::WriteEvalPlots(result, flags.plots_dir))
      std::cout << "wrote " << path.string() << "\n";
  return 0;
}

}  // namespace

void RegisterEval(CLI::App& app, Action* action) {
  static EvalFlags flags_storage;
  EvalFlags* flags = &flags_storage;
  CLI::App* sub = app.add_subcommand(
      "eval",
      "Score predictions against bevforge labels with the PON and BEVFusion protocols: per-class "
      "tables, the papers' means, breakdowns by distance / scene / location / conditions, "
      "--json, --plots");
  sub->add_option("--labels", flags->labels_dir, "A bevforge output (labels.json; PNG layout or shards)")
      ->required()
      ->check(CLI::ExistingDirectory);
  sub->add_option("--pred", flags->pred_dir,
                  "Predictions keyed like the labels: <key>.npy (float [layers, rows, cols]), "
                  "<key>.<layer>.png (8-bit), or binary labels; a folder, tar shards or a bevforge output")
      ->required()
      ->check(CLI::ExistingDirectory);
  sub->add_option("--protocol", flags->protocol, "pon, bevfusion or all")
      ->check(CLI::IsMember({"pon", "bevfusion", "all"}))
      ->capture_default_str();
  auto* scenes = sub->add_option("--scenes", flags->scenes_file, "File with one scene name a line to score");
  sub->add_option("--split", flags->split_name, "A shipped split list (splits/<dataset>/<NAME>.txt)")
      ->excludes(scenes);
  sub->add_option("--threshold", flags->threshold, "PON: a cell is predicted when its score > T")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  sub->add_option("--json", flags->json_file, "Write every number to this JSON file");
  sub->add_option("--plots", flags->plots_dir, "Write PR curves and IoU-vs-distance figures (PNG) here");
  sub->add_option("--jobs", flags->jobs, "Worker threads (0 = every core)")->check(CLI::NonNegativeNumber);
  sub->add_flag("--allow-missing", flags->allow_missing,
                "Count and skip labels without predictions (and predictions without labels)");
  sub->add_option("--dataroot", flags->dataroot,
                  "nuScenes dataroot: scene, location and night/rain of each key for the breakdowns")
      ->check(CLI::ExistingDirectory);
  sub->add_option("--version", flags->version, "nuScenes version (default: the labels' dataset_version)");
  sub->add_option("--distance-bin", flags->distance_bin_m, "Width of the distance bins in metres")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->callback([=] { *action = [=] { return RunEval(*flags); }; });
}

}  // namespace bev::tools
