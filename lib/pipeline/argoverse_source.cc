// The Argoverse 1.1 DatasetSource: the only place the pipeline and the tools
// learn Argoverse's layout (split folders, log folders, timestamped files,
// the reference's label paths).
#include <algorithm>
#include <stdexcept>
#include <atomic>
#include <map>

#include "core/files.h"
#include "core/input_error.h"
#include "dataset/argoverse/log.h"
#include "dataset/argoverse/log_files.h"
#include "dataset/class_tables.h"
#include "imageio/jpeg.h"
#include "pipeline/generate_argoverse.h"

namespace bev::pipeline {
namespace {

namespace fs = std::filesystem;
namespace av = bev::dataset::argoverse;

struct SweepItem {
  std::size_t log = 0;  // into the opened logs
  std::int64_t lidar_timestamp_ns = 0;
};

// The parts of a label key: <split>/<log>/<camera>/<camera>_<ts> (camera
// views) or <split>/<log>/<log>_<ts> (ground views).
std::vector<std::string> KeyParts(const std::string& key) {
  std::vector<std::string> parts;
  for (const fs::path& part : fs::path(key)) parts.push_back(part.string());
  return parts;
}

class ArgoverseSource final : public DatasetSource {
 public:
  explicit ArgoverseSource(ArgoverseGenerateOptions options) : options_(std::move(options)) {}

  std::string dataset() const override { return "argoverse"; }
  std::string version() const override { return "argoverse-1.1"; }
  std::string group_unit() const override { return "log"; }
  std::string item_kind() const override { return "sweeps"; }

  std::vector<std::string> SelectGroups(const LabelRunOptions& run) override {
    run_ = &run;
    // Logs of every split, sorted by split then id, so work order never
    // depends on the file system.
    std::vector<std::string> all_ids;
    for (const std::string& split : options_.splits)
      for (const std::string& id : av::ListLogIds(options_.root, split)) {
        split_logs_.emplace_back(split, id);
        all_ids.push_back(id);
      }
    if (split_logs_.empty())
      throw InputError(options_.root, "no Argoverse logs under the splits given (--splits)");
    if (options_.log_list) {
      RequireKnownNames(*options_.log_list, all_ids, "log");
      const std::vector<std::string> wanted = options_.log_list->names();
      std::erase_if(split_logs_, [&](const auto& entry) {
        return std::find(wanted.begin(), wanted.end(), entry.second) == wanted.end();
      });
    }
    sample_options_.max_camera_offset_ns = options_.max_camera_offset_ns;
    if (!run.cameras.empty()) {
      for (const std::string& camera : run.cameras)
        if (std::find(av::kRingCameras.begin(), av::kRingCameras.end(), camera) ==
            av::kRingCameras.end())
          throw std::invalid_argument("unknown Argoverse ring camera '" + camera + "'");
      sample_options_.cameras.clear();
      for (std::string_view camera : av::kRingCameras)  // keep the reference's order
        if (std::find(run.cameras.begin(), run.cameras.end(), camera) != run.cameras.end())
          sample_options_.cameras.emplace_back(camera);
    }
    std::vector<std::string> names;
    for (const auto& entry : split_logs_) names.push_back(entry.second);
    return names;
  }

  void Open(const std::vector<bool>& in_partition, GenerateSummary*) override {
    // Whole logs per partition.
    for (std::size_t g = 0; g < split_logs_.size(); ++g) {
      if (!in_partition[g]) continue;
      const auto& [split, id] = split_logs_[g];
      logs_.push_back(av::OpenLog(options_.root, split, id));
      log_group_.push_back(g);
      for (std::int64_t ts : logs_.back().lidar_timestamps_ns) work_.push_back({logs_.size() - 1, ts});
    }
    maps_.emplace(options_.map_dir.empty() ? options_.root / "map_files" : options_.map_dir);
  }

  std::vector<std::string> cameras() const override { return sample_options_.cameras; }
  std::string LayoutStem(bool camera_view) const override {
    return camera_view ? "<out>/<split>/<log>/<camera>/<camera>_<image timestamp>"
                       : "<out>/<split>/<log>/<log>_<lidar timestamp>";
  }
  std::vector<std::string> DescribeOptions() const override {
    return {"unmapped=" + std::string(run_->unmapped == labels::UnmappedPolicy::kInvalid ? "invalid"
                                                                                       : "drop"),
            "max_camera_offset_ns=" + std::to_string(options_.max_camera_offset_ns),
            "drivable_area=" + std::string(run_->semantics == labels::Semantics::kDefault
                                               ? "bilinear, threshold 0.5, cell centres"
                                               : "cubic B-spline at cell corners (reference)")};
  }
  std::string timestamp_unit() const override { return "ns"; }
  fs::path root() const override { return options_.root; }
  void ConfigureContext(labels::LabelContext* context) override {
    context->prepared_rasters = &prepared_rasters_;  // the spline of each city, once
    context->box_corners = run_->semantics == labels::Semantics::kRoddick
                               ? labels::BoxCornerRule::kTopThroughExtrinsic
                               : labels::BoxCornerRule::kBottomThroughBevAffine;
  }

  std::size_t num_items() const override { return work_.size(); }
  std::size_t ItemGroup(std::size_t i) const override { return log_group_[work_[i].log]; }
  std::string ItemName(std::size_t i) const override {
    return "log " + logs_[work_[i].log].log_id + " sweep " +
           std::to_string(work_[i].lidar_timestamp_ns);
  }
  ItemLabels ItemLabelsOf(std::size_t i, bool camera_view) const override {
    const av::Log& log = logs_[work_[i].log];
    ItemLabels out;
    if (!camera_view) {
      out.labels.push_back({SampleKey(i), SweepStem(i)});
      return out;
    }
    // The cameras with an image in time, in camera order.
    for (const std::string& camera : sample_options_.cameras) {
      const auto it = log.camera_timestamps_ns.find(camera);
      const auto image_ts =
          it == log.camera_timestamps_ns.end()
              ? std::nullopt
              : av::NearestTimestamp(it->second, work_[i].lidar_timestamp_ns,
                                     options_.max_camera_offset_ns);
      if (!image_ts) {
        ++out.images_missing;
        continue;
      }
      // scene::Camera::key of the Argoverse reader.
      out.labels.push_back({log.log_id + "_" + camera + "_" + std::to_string(*image_ts),
                            CameraStem(log, camera, *image_ts)});
    }
    return out;
  }
  scene::Sample BuildSample(std::size_t i) const override {
    return av::BuildSample(logs_[work_[i].log], work_[i].lidar_timestamp_ns, sample_options_,
                           &*maps_, nullptr);
  }
  // An ego/lidar label of sweep i: one per sweep, beside the log's cameras.
  std::string SampleKey(std::size_t i) const override {
    return logs_[work_[i].log].log_id + "_" + std::to_string(work_[i].lidar_timestamp_ns);
  }
  fs::path LabelStem(std::size_t i, const std::string&, const scene::Camera* camera) const override {
    return camera != nullptr ? CameraStem(logs_[work_[i].log], camera->channel, camera->timestamp)
                             : SweepStem(i);
  }
  void ContextForSample(const scene::Sample&, labels::LabelContext*) const override {}

  std::vector<GroupInfo> Groups() override {
    std::vector<GroupInfo> groups;
    for (const auto& [log_id, split] : LogFolders())
      groups.push_back({log_id, av::OpenLog(options_.root, split, log_id).city, "", split});
    return groups;
  }

  // Every sweep_stride-th LiDAR sweep, the ring cameras with an image in time
  // (as the labels), posed at the LiDAR time. Object counts are those of the
  // same sweeps. Logs have no description.
  std::vector<GroupSummary> SummarizeGroups(int sweep_stride) override {
    std::vector<GroupSummary> summaries;
    const av::SampleOptions sample_options;
    for (const auto& [log_id, split] : LogFolders()) {
      const av::Log log = av::OpenLog(options_.root, split, log_id);
      GroupSummary summary;
      summary.info = {log_id, log.city, "", split};
      summary.class_counts.assign(dataset::kArgoverseClasses.names.size(), 0);
      for (std::size_t k = 0; k < log.lidar_timestamps_ns.size();
           k += static_cast<std::size_t>(sweep_stride)) {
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
          summary.world_from_cameras.push_back(city_from_ego * calibration->ego_from_camera);
        }
        const fs::path labels =
            log.dir() / "per_sweep_annotations_amodal" / ("tracked_object_labels_" + ts + ".json");
        if (!fs::exists(labels)) continue;
        for (const av::TrackedObject& object : av::ReadTrackedObjects(labels)) {
          const int c = av::ArgoverseClassIndex(object.label_class);
          if (c >= 0) summary.class_counts[c]++;
        }
      }
      summaries.push_back(std::move(summary));
    }
    return summaries;
  }

  bool has_descriptions() const override { return false; }

  std::vector<std::string_view> ClassNames() const override {
    return {dataset::kArgoverseClasses.names.begin(), dataset::kArgoverseClasses.names.end()};
  }

  PresetSplit ResolvePreset(const std::string& preset) override {
    PresetSplit split;
    if (preset == "official") {
      // Argoverse's own split is its folders: train1..4 and val.
      split.from_folders = true;
      for (const auto& [log_id, folder] : LogFolders()) {
        if (folder.rfind("train", 0) == 0) split.train.push_back(log_id);
        if (folder == "val") split.val.push_back(log_id);
      }
      return split;
    }
    split.train_list = preset + "-train";
    split.val_list = preset + "-val";
    return split;
  }

  std::map<std::string, std::size_t> KeyGroups() override {
    throw std::invalid_argument("scene tags by label key are read from nuScenes tables only");
  }

  // <split>/<log>/<camera>/<camera>_<ts>.png, as the generator writes them.
  CameraLookup FindCamera(const LabelRef& label) override {
    const std::vector<std::string> parts = KeyParts(label.key);
    if (parts.size() != 4 || parts[3].rfind(parts[2] + "_", 0) != 0)
      throw InputError(label.file,
                       "not an Argoverse label path <split>/<log>/<camera>/<camera>_<ts>.png");
    const fs::path log_dir = options_.root / parts[0] / parts[1];
    const av::CameraCalibration* calibration = Calibration(log_dir).Find(parts[2]);
    if (calibration == nullptr)
      throw InputError(log_dir / "vehicle_calibration_info.json", "image_raw_" + parts[2],
                       "camera_data_", "no such camera");
    CameraLookup camera;
    camera.name = parts[2];
    camera.intrinsics = calibration->Intrinsics();
    camera.ego_from_camera = calibration->ego_from_camera;
    camera.image = log_dir / parts[2] / (parts[3] + ".jpg");
    return camera;
  }

  // <split>/<log>/<log>_<lidar ts>.png|.npy, as the generator writes them.
  RigLookup FindRig(const LabelRef& label, const std::vector<std::string>& wanted,
                    bool lidar_frame) override {
    const std::vector<std::string> parts = KeyParts(label.key);
    if (parts.size() != 3 || parts[2].rfind(parts[1] + "_", 0) != 0)
      throw InputError(label.file, "not an Argoverse ground label path <split>/<log>/<log>_<ts>");
    const fs::path log_dir = options_.root / parts[0] / parts[1];
    const av::VehicleCalibration& calibration = Calibration(log_dir);
    std::vector<std::string> names = wanted;
    if (names.empty())
      for (const auto& camera : calibration.cameras) names.push_back(camera.name);
    RigLookup rig;
    const std::string sweep_ts = parts[2].substr(parts[1].size() + 1);
    for (const std::string& name : names) {
      const av::CameraCalibration* found = calibration.Find(name);
      if (found == nullptr)
        throw InputError(log_dir / "vehicle_calibration_info.json", "image_raw_" + name,
                         "camera_data_", "no such camera");
      CameraLookup camera;
      camera.name = name;
      camera.intrinsics = found->Intrinsics();
      camera.ego_from_camera = found->ego_from_camera;
      camera.frustum_width_px = ImageWidth(log_dir / name, *found);
      // The camera's image nearest the sweep, when the log has images.
      camera.image = NearestImage(log_dir / name, name, sweep_ts);
      rig.cameras.push_back(std::move(camera));
    }
    if (lidar_frame) rig.lidar_from_ego = calibration.ego_from_up_lidar.inverse();
    return rig;
  }

  // An Argoverse log's labels are the ones under <split>/<log>/, whose names
  // sort by timestamp; no dataset copy needed.
  std::vector<fs::path> GroupLabels(const std::vector<fs::path>& labels, const std::string& name,
                                    bool, const std::vector<std::string>&) override {
    std::vector<fs::path> selected;
    for (const fs::path& path : labels)
      for (const fs::path& part : path.parent_path())
        if (part == name) {
          selected.push_back(path);
          break;
        }
    return selected;
  }

 private:
  fs::path SweepStem(std::size_t i) const {
    const av::Log& log = logs_[work_[i].log];
    return fs::path(log.split) / log.log_id / SampleKey(i);
  }
  static fs::path CameraStem(const av::Log& log, const std::string& camera,
                             std::int64_t image_timestamp_ns) {
    return fs::path(log.split) / log.log_id / camera /
           (camera + "_" + std::to_string(image_timestamp_ns));
  }

  // The split folders of the root (train1..4, val, test, ...): every
  // subfolder holding a log. log id -> folder.
  const std::map<std::string, std::string>& LogFolders() {
    if (folder_of_) return *folder_of_;
    std::map<std::string, std::string> folder_of;
    std::vector<fs::path> dirs;
    for (const fs::directory_entry& entry : fs::directory_iterator(options_.root))
      if (entry.is_directory()) dirs.push_back(entry.path());
    std::sort(dirs.begin(), dirs.end());
    for (const fs::path& dir : dirs) {
      const std::string split = dir.filename().string();
      for (const std::string& log_id : av::ListLogIds(options_.root, split)) {
        const auto [it, inserted] = folder_of.emplace(log_id, split);
        if (!inserted) throw InputError(dir / log_id, "log id also in split folder " + it->second);
      }
    }
    folder_of_ = std::move(folder_of);
    return *folder_of_;
  }

  const av::VehicleCalibration& Calibration(const fs::path& log_dir) {
    auto it = calibrations_.find(log_dir.string());
    if (it == calibrations_.end())
      it = calibrations_
               .emplace(log_dir.string(),
                        av::ReadVehicleCalibration(log_dir / "vehicle_calibration_info.json"))
               .first;
    return it->second;
  }

  // <camera>_<ts>.jpg in `camera_dir` with the timestamp nearest `sweep_ts`
  // (nanoseconds), or nullopt when there is none.
  static std::optional<fs::path> NearestImage(const fs::path& camera_dir, const std::string& name,
                                              const std::string& sweep_ts) {
    std::int64_t sweep = 0;
    try {
      sweep = std::stoll(sweep_ts);
    } catch (const std::exception&) {
      return std::nullopt;
    }
    std::optional<fs::path> best;
    std::int64_t best_gap = 0;
    std::error_code error;
    for (const auto& entry : fs::directory_iterator(camera_dir, error)) {
      const std::string stem = entry.path().stem().string();
      if (entry.path().extension() != ".jpg" || stem.rfind(name + "_", 0) != 0) continue;
      std::int64_t ts = 0;
      try {
        ts = std::stoll(stem.substr(name.size() + 1));
      } catch (const std::exception&) {
        continue;
      }
      const std::int64_t gap = ts > sweep ? ts - sweep : sweep - ts;
      // Ties go to the smaller name, so the choice does not depend on listing order.
      if (!best || gap < best_gap || (gap == best_gap && entry.path() < *best)) {
        best = entry.path();
        best_gap = gap;
      }
    }
    return best;
  }

  // The calibration has no image size: read it from one of the camera's
  // JPEGs. A log without images (a metadata-only copy) falls back to 2 cx,
  // the centred principal point of the ring cameras.
  int ImageWidth(const fs::path& camera_dir, const av::CameraCalibration& calibration) {
    const auto cached = widths_.find(camera_dir.string());
    if (cached != widths_.end()) return cached->second;
    int width = static_cast<int>(std::lround(2.0 * calibration.focal_center_x_px));
    std::error_code error;
    std::vector<fs::path> jpegs;
    for (const auto& entry : fs::directory_iterator(camera_dir, error))
      if (entry.path().extension() == ".jpg") jpegs.push_back(entry.path());
    if (!jpegs.empty()) {
      const fs::path first = *std::min_element(jpegs.begin(), jpegs.end());
      width = imageio::ReadJpegInfo(ReadFileBytes(first), first.string()).width;
    }
    widths_.emplace(camera_dir.string(), width);
    return width;
  }

  ArgoverseGenerateOptions options_;
  const LabelRunOptions* run_ = nullptr;  // SelectGroups' run
  std::vector<std::pair<std::string, std::string>> split_logs_;  // selected (split, id)
  av::SampleOptions sample_options_;
  std::vector<av::Log> logs_;
  std::vector<std::size_t> log_group_;  // per opened log
  std::vector<SweepItem> work_;
  mutable std::optional<av::CityMaps> maps_;  // thread-safe, loads on first use
  labels::PreparedRasters prepared_rasters_;
  std::optional<std::map<std::string, std::string>> folder_of_;
  std::map<std::string, int> widths_;
  std::map<std::string, av::VehicleCalibration> calibrations_;
};

}  // namespace

std::unique_ptr<DatasetSource> MakeArgoverseSource(const ArgoverseGenerateOptions& options) {
  return std::make_unique<ArgoverseSource>(options);
}

GenerateSummary GenerateArgoverse(const ArgoverseGenerateOptions& options) {
  if (options.run.vectors)
    throw std::invalid_argument("--vectors: the Argoverse reader has no vector map (nuScenes only)");
  const std::unique_ptr<DatasetSource> source = MakeArgoverseSource(options);
  return GenerateLabels(*source, options.run);
}

}  // namespace bev::pipeline
