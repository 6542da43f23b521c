// The nuScenes DatasetSource: the only place the pipeline and the tools learn
// nuScenes' layout (tables, keyframes, tokens as label names).
#include <algorithm>
#include <exception>
#include <map>
#include <memory>
#include <set>

#include <nlohmann/json.hpp>

#include "core/files.h"
#include "core/input_error.h"
#include "dataset/class_tables.h"
#include "dataset/nuscenes/map_expansion.h"
#include "dataset/nuscenes/sample_builder.h"
#include "dataset/nuscenes/tables.h"
#include "pipeline/generate_nuscenes.h"

namespace bev::pipeline {
namespace {

namespace fs = std::filesystem;
namespace nu = bev::dataset::nuscenes;

// The names in scene.json (a small table), to check a scene list line by line
// before the big tables are read.
std::vector<std::string> SceneNames(const fs::path& dataroot, const std::string& version) {
  const fs::path path = dataroot / version / "scene.json";
  nlohmann::json scenes;
  try {
    scenes = nlohmann::json::parse(ReadFileText(path));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, std::string("not valid JSON: ") + e.what());
  }
  if (!scenes.is_array()) throw InputError(path, "not a JSON array of scene records");
  std::vector<std::string> names;
  for (std::size_t i = 0; i < scenes.size(); ++i) {
    const auto it = scenes[i].find("name");
    if (!scenes[i].is_object() || it == scenes[i].end() || !it->is_string())
      throw InputError(path, i, "name", "missing");
    names.push_back(*it);
  }
  return names;
}

geom::Rigid3 PoseOf(const std::array<double, 4>& rotation_wxyz, const std::array<double, 3>& t) {
  return geom::MakeRigid3(rotation_wxyz, Eigen::Vector3d(t[0], t[1], t[2]));
}

Eigen::Matrix3d IntrinsicsOf(const nu::CalibratedSensor& sensor) {
  Eigen::Matrix3d k;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) k(r, c) = sensor.intrinsics_rowmajor[r * 3 + c];
  return k;
}

class NuScenesSource final : public DatasetSource {
 public:
  NuScenesSource(NuScenesGenerateOptions options, fs::path labels_json)
      : options_(std::move(options)), labels_json_(std::move(labels_json)) {}

  std::string dataset() const override { return "nuscenes"; }
  std::string version() const override { return options_.version; }
  std::string group_unit() const override { return "scene"; }
  std::string item_kind() const override { return "samples"; }

  std::vector<std::string> SelectGroups(const LabelRunOptions& run) override {
    run_ = &run;
    nu::LoadOptions load;
    if (options_.scene_list) {
      RequireKnownNames(*options_.scene_list, SceneNames(options_.dataroot, options_.version),
                        "scene");
      load.scene_names = options_.scene_list->names();
    }
    // The maps are read while the large tables are: they need only the
    // selected scenes' logs.
    if (!options_.without_map) load.alongside_large_tables = [this](const nu::Tables& t) { LoadMaps(t); };
    tables_ = nu::LoadTables(options_.dataroot, options_.version, load);
    if (!run.cameras.empty()) sample_options_.cameras = run.cameras;
    sample_options_.lidar_sweeps =
        run.semantics == labels::Semantics::kDefault ? options_.lidar_sweeps : 0;
    // BEVFusion's map targets need the LiDAR's pose, not its points.
    sample_options_.load_points = run.semantics != labels::Semantics::kBevfusion;
    // The requested channels in the canonical order (BuildSample's order too).
    for (const std::string& channel : nu::AllCameraChannels())
      if (std::find(sample_options_.cameras.begin(), sample_options_.cameras.end(), channel) !=
          sample_options_.cameras.end())
        cameras_.push_back(channel);
    std::vector<std::string> names;
    for (nu::Index scene : tables_->selected_scenes) names.push_back(tables_->scenes[scene].name);
    return names;
  }

  void Open(const std::vector<bool>& in_partition, GenerateSummary* summary) override {
    const nu::Tables& t = *tables_;
    // A map's error is reported here, where it was before the maps were read
    // alongside the tables: after every check that runs before Open.
    if (map_error_) std::rethrow_exception(map_error_);
    summary->map_polygons_invalid += map_polygons_invalid_;
    // Whole scenes per partition.
    for (std::size_t g = 0; g < t.selected_scenes.size(); ++g) {
      if (!in_partition[g]) continue;
      for (nu::Index sample : t.scenes[t.selected_scenes[g]].samples) {
        work_.push_back(sample);
        work_group_.push_back(g);
      }
    }
  }

  std::vector<std::string> cameras() const override { return cameras_; }
  std::string LayoutStem(bool camera_view) const override {
    return camera_view ? "<out>/<camera sample_data token>" : "<out>/<sample token>";
  }
  std::vector<std::string> DescribeOptions() const override {
    return {"unmapped=" + std::string(run_->unmapped == labels::UnmappedPolicy::kInvalid ? "invalid"
                                                                                       : "drop"),
            "min_lidar_points=" + std::to_string(run_->min_lidar_points),
            "lidar_sweeps=" + std::to_string(sample_options_.lidar_sweeps),
            "boxes=sample annotations at the LiDAR keyframe time",
            std::string("map=") + (options_.without_map ? "none (map layers empty)" : "expansion")};
  }
  std::string timestamp_unit() const override { return "us"; }
  fs::path root() const override { return options_.dataroot; }
  void ConfigureContext(labels::LabelContext* context) override {
    context->box_corners = labels::BoxCornerRule::kBottomThroughBevAffine;
    context->num_previous_sweeps = sample_options_.lidar_sweeps;
  }

  std::size_t num_items() const override { return work_.size(); }
  std::size_t ItemGroup(std::size_t i) const override { return work_group_[i]; }
  std::string ItemName(std::size_t i) const override {
    return "sample " + tables_->samples[work_[i]].token.Hex();
  }
  ItemLabels ItemLabelsOf(std::size_t i, bool camera_view) const override {
    ItemLabels out;
    if (!camera_view) {
      const std::string key = tables_->samples[work_[i]].token.Hex();
      out.labels.push_back({key, key});
      return out;
    }
    for (const std::string& channel : cameras_) {
      const nu::Index data = tables_->SampleDataOf(work_[i], channel);
      // Unknown without the record: BuildSample reports the missing keyframe.
      if (data == nu::kNone) {
        out.unnamed = true;
        continue;
      }
      const std::string key = tables_->sample_data[data].token.Hex();
      out.labels.push_back({key, key});
    }
    return out;
  }
  scene::Sample BuildSample(std::size_t i) const override {
    return nu::BuildSample(*tables_, work_[i], sample_options_);
  }
  std::string SampleKey(std::size_t i) const override {
    return tables_->samples[work_[i]].token.Hex();
  }
  fs::path LabelStem(std::size_t, const std::string& key, const scene::Camera*) const override {
    return key;  // the camera's sample_data token, or the sample token
  }
  void ContextForSample(const scene::Sample& sample, labels::LabelContext* context) const override {
    const auto index = map_indices_.find(sample.location);
    context->map = index == map_indices_.end() ? nullptr : index->second.get();
  }

  std::vector<GroupInfo> Groups() override {
    const nu::Tables& t = AllTables();
    std::vector<GroupInfo> groups;
    groups.reserve(t.scenes.size());
    for (const nu::Scene& scene : t.scenes)
      groups.push_back({scene.name, scene.log != nu::kNone ? t.logs[scene.log].location : "",
                        scene.description, ""});
    return groups;
  }

  // Every keyframe's camera images, each through its own ego pose
  // (world_from_camera = global_from_ego * ego_from_camera, as the labels).
  std::vector<GroupSummary> SummarizeGroups(int) override {
    const nu::Tables& t = AllTables();
    std::vector<nu::Index> cameras;
    for (std::size_t s = 0; s < t.sensors.size(); ++s)
      if (t.sensors[s].modality == "camera") cameras.push_back(static_cast<nu::Index>(s));
    std::vector<GroupInfo> groups = Groups();
    std::vector<GroupSummary> summaries;
    summaries.reserve(t.scenes.size());
    for (std::size_t g = 0; g < t.scenes.size(); ++g) {
      GroupSummary summary;
      summary.info = std::move(groups[g]);
      summary.class_counts.assign(dataset::kNuScenesClasses.names.size(), 0);
      for (const nu::Index s : t.scenes[g].samples) {
        const nu::SampleRecord& sample = t.samples[s];
        for (const nu::Index sensor : cameras) {
          if (sensor >= sample.data_by_sensor.size() || sample.data_by_sensor[sensor] == nu::kNone)
            continue;
          const nu::SampleData& data = t.sample_data[sample.data_by_sensor[sensor]];
          const nu::EgoPose& ego = t.ego_poses[data.ego_pose];
          const nu::CalibratedSensor& cs = t.calibrated_sensors[data.calibrated_sensor];
          summary.world_from_cameras.push_back(PoseOf(ego.rotation_wxyz, ego.translation) *
                                               PoseOf(cs.rotation_wxyz, cs.translation));
        }
        for (const nu::Index a : sample.annotations) {
          const int c = t.categories[t.annotations[a].category].class_index;
          if (c >= 0) summary.class_counts[c]++;
        }
      }
      summaries.push_back(std::move(summary));
    }
    return summaries;
  }

  bool has_descriptions() const override { return true; }

  std::vector<std::string_view> ClassNames() const override {
    return {dataset::kNuScenesClasses.names.begin(), dataset::kNuScenesClasses.names.end()};
  }

  PresetSplit ResolvePreset(const std::string& preset) override {
    PresetSplit split;
    split.train_list = preset + "-train";
    split.val_list = preset + "-val";
    if (preset == "official" && options_.version == "v1.0-mini") {
      split.train_list = "official-mini_train";
      split.val_list = "official-mini_val";
    }
    return split;
  }

  std::map<std::string, std::size_t> KeyGroups() override {
    const nu::Tables& t = AllTables();
    std::map<std::string, std::size_t> groups;
    for (const nu::SampleRecord& sample : t.samples)
      if (sample.scene != nu::kNone) groups[sample.token.Hex()] = sample.scene;
    for (const nu::SampleData& data : t.sample_data)
      if (data.sample != nu::kNone && t.samples[data.sample].scene != nu::kNone)
        groups[data.token.Hex()] = t.samples[data.sample].scene;
    return groups;
  }

  // nuScenes camera labels are named <camera sample_data token>.png.
  CameraLookup FindCamera(const LabelRef& label) override {
    const nu::Tables& t = AllTables();
    const std::string stem = label.file.stem().string();
    const std::optional<nu::Token> token = nu::Token::FromHex(stem);
    if (!token) throw InputError(label.file, "file name is not a nuScenes sample_data token");
    const auto it = data_by_token_.find(*token);
    if (it == data_by_token_.end())
      throw InputError(label.file, "no keyframe sample_data " + stem + " in " +
                                       (options_.dataroot / options_.version).string());
    const nu::SampleData& data = t.sample_data[it->second];
    const nu::CalibratedSensor& sensor = t.calibrated_sensors[data.calibrated_sensor];
    if (!sensor.has_intrinsics)
      throw InputError(options_.dataroot / options_.version / "calibrated_sensor.json",
                       sensor.token.Hex(), "camera_intrinsic", "empty: not a camera");
    CameraLookup camera;
    camera.intrinsics = IntrinsicsOf(sensor);
    camera.width_px = data.width_px;
    camera.height_px = data.height_px;
    camera.ego_from_camera = PoseOf(sensor.rotation_wxyz, sensor.translation);
    const std::string filename(t.Filename(data));
    if (!ResolvesInside(options_.dataroot, filename))
      throw InputError(options_.dataroot / options_.version / "sample_data.json",
                       "(token " + data.token.Hex() + ")", "filename",
                       "\"" + filename + "\" resolves outside the dataroot");
    camera.image = options_.dataroot / filename;
    return camera;
  }

  // Ground labels are named <sample token>.png|.npy.
  RigLookup FindRig(const LabelRef& label, const std::vector<std::string>& wanted,
                    bool lidar_frame) override {
    const nu::Tables& t = AllTables();
    const std::string stem = label.file.stem().string();
    const std::optional<nu::Token> token = nu::Token::FromHex(stem);
    if (!token) throw InputError(label.file, "file name is not a nuScenes sample token");
    const auto it = sample_by_token_.find(*token);
    if (it == sample_by_token_.end())
      throw InputError(label.file, "no sample " + stem + " in " +
                                       (options_.dataroot / options_.version).string());
    const nu::Index sample = it->second;
    std::vector<std::string> channels = wanted;
    if (channels.empty())
      for (const nu::Sensor& sensor : t.sensors)
        if (sensor.modality == "camera") channels.push_back(sensor.channel);
    RigLookup rig;
    for (const std::string& channel : channels) {
      const nu::Index data_index = t.SampleDataOf(sample, channel);
      if (data_index == nu::kNone) continue;  // a sample without this camera
      const nu::SampleData& data = t.sample_data[data_index];
      const nu::CalibratedSensor& sensor = t.calibrated_sensors[data.calibrated_sensor];
      if (!sensor.has_intrinsics) continue;
      CameraLookup camera;
      camera.name = channel;
      camera.intrinsics = IntrinsicsOf(sensor);
      camera.width_px = data.width_px;
      camera.height_px = data.height_px;
      camera.frustum_width_px = data.width_px;
      camera.ego_from_camera = PoseOf(sensor.rotation_wxyz, sensor.translation);
      camera.image = options_.dataroot / std::string(t.Filename(data));
      rig.cameras.push_back(std::move(camera));
    }
    if (lidar_frame) {
      const nu::Index lidar = t.SampleDataOf(sample, "LIDAR_TOP");
      if (lidar == nu::kNone)
        throw InputError(label.file, "sample " + stem + " has no LIDAR_TOP keyframe");
      const nu::CalibratedSensor& sensor =
          t.calibrated_sensors[t.sample_data[lidar].calibrated_sensor];
      rig.lidar_from_ego = PoseOf(sensor.rotation_wxyz, sensor.translation).inverse();
    }
    return rig;
  }

  // The scene's samples; for camera labels each sample's camera sample_data
  // tokens in `cameras` order (every camera sensor when empty).
  std::vector<fs::path> GroupLabels(const std::vector<fs::path>& labels, const std::string& name,
                                    bool ground_view,
                                    const std::vector<std::string>& cameras) override {
    if (options_.dataroot.empty())
      throw std::invalid_argument("--scene needs --dataroot for nuScenes (the scene's samples)");
    const nu::Tables& t = AllTables();
    std::map<std::string, fs::path> by_stem;
    for (const fs::path& path : labels) by_stem.emplace(path.stem().string(), path);
    std::string known;
    for (const nu::Scene& scene : t.scenes) {
      known += " " + scene.name;
      if (scene.name != name) continue;
      std::vector<std::string> keys;
      for (const nu::Index sample : scene.samples) {
        if (ground_view) {
          keys.push_back(t.samples[sample].token.Hex());
          continue;
        }
        std::vector<std::string> channels = cameras;
        if (channels.empty())
          for (const nu::Sensor& sensor : t.sensors)
            if (sensor.modality == "camera") channels.push_back(sensor.channel);
        for (const std::string& channel : channels) {
          const nu::Index data = t.SampleDataOf(sample, channel);
          if (data != nu::kNone) keys.push_back(t.sample_data[data].token.Hex());
        }
      }
      std::vector<fs::path> selected;
      for (const std::string& key : keys)
        if (const auto it = by_stem.find(key); it != by_stem.end()) selected.push_back(it->second);
      return selected;
    }
    throw std::invalid_argument("--scene: no scene '" + name + "' in " +
                                (options_.dataroot / options_.version).string() +
                                "; it has:" + known);
  }

 private:
  // Maps only for the locations of the selected scenes, each indexed once;
  // an error is kept for Open. Runs inside LoadTables, beside the workers
  // that parse the large tables.
  void LoadMaps(const nu::Tables& t) {
    try {
      for (nu::Index scene : t.selected_scenes) {
        const std::string& location = t.logs[t.scenes[scene].log].location;
        if (map_indices_.count(location)) continue;
        nu::MapLayers map = nu::LoadMapLayers(
            nu::MapExpansionPath(t.dataroot, location),
            {.polygon_layers = run_->spec.layers.MapPolygonSources(),
             .line_layers = run_->spec.layers.MapLineSources(),
             .record_fields = run_->spec.layers.RecordFilterFields()});
        auto index = std::make_unique<labels::MapIndex>(map.polygons, std::move(map.lines),
                                                        run_->semantics == labels::Semantics::kBevfusion);
        map_polygons_invalid_ += index->num_invalid();
        map_indices_.emplace(location, std::move(index));
      }
    } catch (...) {
      map_error_ = std::current_exception();
    }
  }

  // The tables of the whole copy (splits, eval, view), loaded once.
  const nu::Tables& AllTables() {
    if (tables_) return *tables_;
    if (options_.version.empty())
      throw InputError(labels_json_, "labels", "dataset_version",
                       "missing: --dataroot needs it to find the nuScenes tables");
    tables_ = nu::LoadTables(options_.dataroot, options_.version);
    for (nu::Index i = 0; i < tables_->sample_data.size(); ++i)
      data_by_token_.emplace(tables_->sample_data[i].token, i);
    for (nu::Index i = 0; i < tables_->samples.size(); ++i)
      sample_by_token_.emplace(tables_->samples[i].token, i);
    return *tables_;
  }

  NuScenesGenerateOptions options_;
  fs::path labels_json_;
  const LabelRunOptions* run_ = nullptr;  // SelectGroups' run
  std::optional<nu::Tables> tables_;
  nu::SampleOptions sample_options_;
  std::vector<std::string> cameras_;
  std::map<std::string, std::unique_ptr<labels::MapIndex>> map_indices_;
  int map_polygons_invalid_ = 0;
  std::exception_ptr map_error_;
  std::vector<nu::Index> work_;
  std::vector<std::size_t> work_group_;
  std::map<nu::Token, nu::Index> data_by_token_;
  std::map<nu::Token, nu::Index> sample_by_token_;
};

}  // namespace

std::unique_ptr<DatasetSource> MakeNuScenesSource(const NuScenesGenerateOptions& options,
                                                  const fs::path& labels_json) {
  return std::make_unique<NuScenesSource>(options, labels_json);
}

void CheckNuScenesCameras(const std::vector<std::string>& cameras) {
  const auto& all = nu::AllCameraChannels();
  for (const std::string& camera : cameras)
    if (std::find(all.begin(), all.end(), camera) == all.end())
      throw std::invalid_argument("unknown nuScenes camera '" + camera +
                                  "' (--cameras takes CAM_FRONT, CAM_FRONT_LEFT, "
                                  "CAM_FRONT_RIGHT, CAM_BACK_LEFT, CAM_BACK_RIGHT, CAM_BACK)");
}

GenerateSummary GenerateNuScenes(const NuScenesGenerateOptions& options) {
  const std::unique_ptr<DatasetSource> source = MakeNuScenesSource(options);
  return GenerateLabels(*source, options.run);
}

}  // namespace bev::pipeline
