#include <algorithm>
#include <filesystem>
#include <iostream>
#include <map>
#include <set>

#include "dataset/class_tables.h"
#include "core/files.h"
#include "core/input_error.h"
#include "dataset/argoverse/log.h"
#include "dataset/argoverse/log_files.h"
#include "dataset/nuscenes/tables.h"
#include "fusemap/split_overlap.h"
#include "pipeline/name_list.h"
#include "splits/assign.h"
#include "splits/overlap.h"
#include "splits/region.h"
#include "splits/report.h"
#include "tools/subcommands.h"

namespace bev::tools {
namespace {

namespace fs = std::filesystem;
namespace nu = dataset::nuscenes;
namespace av = dataset::argoverse;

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

// nuScenes: every keyframe's camera images, each through its own ego pose
// (world_from_camera = global_from_ego * ego_from_camera, as the labels).
std::vector<splits::SceneInfo> NuScenesScenes(const DatasetFlags& flags) {
  const nu::Tables t = nu::LoadTables(flags.dataroot, flags.version);
  std::vector<nu::Index> cameras;
  for (std::size_t s = 0; s < t.sensors.size(); ++s)
    if (t.sensors[s].modality == "camera") cameras.push_back(static_cast<nu::Index>(s));
  std::vector<splits::SceneInfo> scenes;
  scenes.reserve(t.scenes.size());
  for (const nu::Scene& scene : t.scenes) {
    splits::SceneInfo info;
    info.name = scene.name;
    info.location = t.logs[scene.log].location;
    info.class_counts.assign(dataset::kNuScenesClasses.names.size(), 0);
    info.conditions = splits::ConditionWordsIn(scene.description, splits::DefaultConditionWords());
    for (const nu::Index s : scene.samples) {
      const nu::SampleRecord& sample = t.samples[s];
      for (const nu::Index sensor : cameras) {
        if (sensor >= sample.data_by_sensor.size() || sample.data_by_sensor[sensor] == nu::kNone)
          continue;
        const nu::SampleData& data = t.sample_data[sample.data_by_sensor[sensor]];
        const nu::EgoPose& ego = t.ego_poses[data.ego_pose];
        const nu::CalibratedSensor& cs = t.calibrated_sensors[data.calibrated_sensor];
        const geom::Rigid3 world_from_camera =
            geom::MakeRigid3(ego.rotation_wxyz, Eigen::Vector3d(ego.translation.data())) *
            geom::MakeRigid3(cs.rotation_wxyz, Eigen::Vector3d(cs.translation.data()));
        info.ground_quads_world.push_back(splits::CameraGroundQuad(world_from_camera));
      }
      for (const nu::Index a : sample.annotations) {
        const int c = t.categories[t.annotations[a].category].class_index;
        if (c >= 0) info.class_counts[c]++;
      }
    }
    scenes.push_back(std::move(info));
  }
  return scenes;
}

// The split folders of an Argoverse root (train1..4, val, test, ...): every
// subfolder holding a log. log id -> folder.
std::map<std::string, std::string> ArgoverseLogFolders(const fs::path& root) {
  std::map<std::string, std::string> folder_of;
  std::vector<fs::path> dirs;
  for (const fs::directory_entry& entry : fs::directory_iterator(root))
    if (entry.is_directory()) dirs.push_back(entry.path());
  std::sort(dirs.begin(), dirs.end());
  for (const fs::path& dir : dirs) {
    const std::string split = dir.filename().string();
    for (const std::string& log_id : av::ListLogIds(root, split)) {
      const auto [it, inserted] = folder_of.emplace(log_id, split);
      if (!inserted)
        throw InputError(dir / log_id, "log id also in split folder " + it->second);
    }
  }
  return folder_of;
}

// Argoverse: every `sweep_stride`-th LiDAR sweep, the ring cameras with an
// image in time (as the labels), posed at the LiDAR time. Object counts are
// those of the same sweeps. Logs have no description: no conditions.
std::vector<splits::SceneInfo> ArgoverseScenes(const DatasetFlags& flags) {
  std::vector<splits::SceneInfo> scenes;
  const av::SampleOptions sample_options;
  for (const auto& [log_id, split] : ArgoverseLogFolders(flags.dataroot)) {
    const av::Log log = av::OpenLog(flags.dataroot, split, log_id);
    splits::SceneInfo info;
    info.name = log_id;
    info.location = log.city;
    info.class_counts.assign(dataset::kArgoverseClasses.names.size(), 0);
    for (std::size_t k = 0; k < log.lidar_timestamps_ns.size();
         k += static_cast<std::size_t>(flags.sweep_stride)) {
      const std::int64_t lidar_ns = log.lidar_timestamps_ns[k];
      const std::string ts = std::to_string(lidar_ns);
      const geom::Rigid3 city_from_ego =
          av::ReadCityFromEgo(log.dir() / "poses" / ("city_SE3_egovehicle_" + ts + ".json"));
      for (const std::string& name : sample_options.cameras) {
        const av::CameraCalibration* calibration = log.calibration.Find(name);
        const auto stamps = log.camera_timestamps_ns.find(name);
        if (calibration == nullptr || stamps == log.camera_timestamps_ns.end()) continue;
        if (!av::NearestTimestamp(stamps->second, lidar_ns, sample_options.max_camera_offset_ns))
          continue;
        info.ground_quads_world.push_back(
            splits::CameraGroundQuad(city_from_ego * calibration->ego_from_camera));
      }
      const fs::path labels =
          log.dir() / "per_sweep_annotations_amodal" / ("tracked_object_labels_" + ts + ".json");
      if (!fs::exists(labels)) continue;
      for (const av::TrackedObject& object : av::ReadTrackedObjects(labels)) {
        const int c = av::ArgoverseClassIndex(object.label_class);
        if (c >= 0) info.class_counts[c]++;
      }
    }
    scenes.push_back(std::move(info));
  }
  return scenes;
}

std::vector<splits::SceneInfo> LoadScenes(const DatasetFlags& flags) {
  return flags.dataset == "nuscenes" ? NuScenesScenes(flags) : ArgoverseScenes(flags);
}

std::vector<std::string_view> ClassNames(const std::string& dataset) {
  const dataset::ClassList& list = dataset == "nuscenes" ? dataset::kNuScenesClasses : dataset::kArgoverseClasses;
  return {list.names.begin(), list.names.end()};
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
                    const std::map<std::string, std::string>& argoverse_folder) {
  TrainVal out;
  if (flags.data.dataset == "argoverse" && flags.preset == "official") {
    // Argoverse's own split is its folders: train1..4 and val.
    for (const auto& [log_id, folder] : argoverse_folder) {
      if (folder.rfind("train", 0) == 0) out.train.push_back(log_id);
      if (folder == "val") out.val.push_back(log_id);
    }
    return out;
  }
  std::string train_name = flags.preset + "-train", val_name = flags.preset + "-val";
  if (flags.data.dataset == "nuscenes" && flags.preset == "official" &&
      flags.data.version == "v1.0-mini") {
    train_name = "official-mini_train";
    val_name = "official-mini_val";
  }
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
  keep(train_name, &out.train);
  keep(val_name, &out.val);
  std::cout << "preset " << train_name << " / " << val_name << ": " << out.train.size()
            << " train, " << out.val.size() << " val";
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
  const std::vector<splits::SceneInfo> scenes = LoadScenes(flags.data);
  const std::vector<std::string> known = Names(scenes);
  const std::string unit = flags.data.dataset == "nuscenes" ? "scene" : "log";
  const TrainVal lists =
      flags.preset.empty()
          ? ReadUserLists(flags, known, unit)
          : ReadPreset(flags, known,
                       flags.data.dataset == "argoverse" ? ArgoverseLogFolders(flags.data.dataroot)
                                                         : std::map<std::string, std::string>{});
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
  const std::vector<splits::SceneInfo> scenes = LoadScenes(flags.data);
  const std::vector<splits::Region> footprints = splits::SceneFootprints(scenes);
  const std::vector<std::vector<int>> groups =
      splits::GroupOverlappingScenes(scenes, footprints, flags.data.tolerance_m2);
  splits::AssignOptions options;
  options.val_fraction = flags.val_fraction;
  options.seed = flags.seed;
  // Argoverse logs carry no description to find weather or time words in.
  if (flags.data.dataset == "argoverse") options.condition_words.clear();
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
  summary.balance = splits::MeasureBalance(scenes, assignment.is_val, ClassNames(flags.data.dataset),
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
