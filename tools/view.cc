#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <optional>
#include <stdexcept>

#include "core/files.h"
#include "core/input_error.h"
#include "dataset/argoverse/calibration.h"
#include "dataset/nuscenes/tables.h"
#include "imageio/jpeg.h"
#include "tools/subcommands.h"
#include "viewer/gallery.h"
#include "viewer/label_set.h"
#include "viewer/render.h"
#include "viewer/stats.h"

namespace bev::tools {
namespace {

namespace fs = std::filesystem;

struct ViewFlags {
  std::vector<std::string> inputs;  // LABEL.png|.npy | OUTDIR, then optional keys
  std::string dataroot;
  std::string out_file;
  std::string layers;  // comma-separated class names or bits
  int grid = 0;
  int columns = 0;
  std::string html_dir;
  std::string scene;  // only this scene's (nuScenes) or log's (Argoverse) labels, in time order
  bool stats = false;
};

// One label to show: its file and its key (path under the label folder, no
// extension).
struct Item {
  fs::path png;
  std::string key;
};

std::string KeyOf(const fs::path& relative) {
  fs::path key = relative;
  key.replace_extension();
  return key.generic_string();
}

bool IsUnder(const fs::path& path, const fs::path& dir) {
  const fs::path relative = fs::weakly_canonical(path).lexically_relative(fs::weakly_canonical(dir));
  return !relative.empty() && *relative.begin() != "..";
}

// Finds the camera of a label in the dataset under --dataroot. This is the only
// place that knows dataset layouts; the viewer gets plain CameraModels.
class CameraFinder {
 public:
  CameraFinder(fs::path dataroot, const viewer::LabelSetInfo& info, fs::path labels_json)
      : dataroot_(std::move(dataroot)), info_(info), labels_json_(std::move(labels_json)) {}

  viewer::CameraModel Find(const Item& item) {
    if (info_.dataset == "nuscenes") return FindNuScenes(item);
    if (info_.dataset == "argoverse") return FindArgoverse(item);
    throw InputError(labels_json_, "labels", "dataset",
                     "'" + info_.dataset + "' has no camera lookup (nuscenes, argoverse)");
  }

  // The label keys of nuScenes scene `name` in time order (its samples; for
  // camera labels each sample's camera sample_data tokens in `cameras` order).
  std::vector<std::string> NuScenesSceneKeys(const std::string& name) {
    namespace nu = dataset::nuscenes;
    LoadNuScenes();
    std::string known;
    for (const nu::Scene& scene : tables_->scenes) {
      known += " " + scene.name;
      if (scene.name != name) continue;
      std::vector<std::string> keys;
      for (const nu::Index sample : scene.samples) {
        if (info_.ground_view()) {
          keys.push_back(tables_->samples[sample].token.Hex());
          continue;
        }
        std::vector<std::string> channels = info_.cameras;
        if (channels.empty())
          for (const nu::Sensor& sensor : tables_->sensors)
            if (sensor.modality == "camera") channels.push_back(sensor.channel);
        for (const std::string& channel : channels) {
          const nu::Index data = tables_->SampleDataOf(sample, channel);
          if (data != nu::kNone) keys.push_back(tables_->sample_data[data].token.Hex());
        }
      }
      return keys;
    }
    throw std::invalid_argument("--scene: no scene '" + name + "' in " +
                                (dataroot_ / info_.dataset_version).string() + "; it has:" + known);
  }

  // Ground views: the sample's cameras (as fields of view) and, for the LiDAR
  // frame, where the ego lies in it.
  viewer::GroundMarkers FindRig(const Item& item) {
    if (info_.dataset == "nuscenes") return FindNuScenesRig(item);
    if (info_.dataset == "argoverse") return FindArgoverseRig(item);
    throw InputError(labels_json_, "labels", "dataset",
                     "'" + info_.dataset + "' has no camera lookup (nuscenes, argoverse)");
  }

 private:
  void LoadNuScenes() {
    namespace nu = dataset::nuscenes;
    if (tables_) return;
    if (info_.dataset_version.empty())
      throw InputError(labels_json_, "labels", "dataset_version",
                       "missing: --dataroot needs it to find the nuScenes tables");
    tables_ = nu::LoadTables(dataroot_, info_.dataset_version);
    for (nu::Index i = 0; i < tables_->sample_data.size(); ++i)
      by_token_.emplace(tables_->sample_data[i].token, i);
    for (nu::Index i = 0; i < tables_->samples.size(); ++i)
      sample_by_token_.emplace(tables_->samples[i].token, i);
  }

  // The channels to draw: labels.json's cameras, else every camera sensor.
  std::vector<std::string> CameraNames(const std::vector<std::string>& all) const {
    return info_.cameras.empty() ? all : info_.cameras;
  }

  viewer::GroundMarkers FindNuScenesRig(const Item& item) {
    namespace nu = dataset::nuscenes;
    LoadNuScenes();
    // Ground labels are named <sample token>.png|.npy.
    const std::string stem = item.png.stem().string();
    const std::optional<nu::Token> token = nu::Token::FromHex(stem);
    if (!token) throw InputError(item.png, "file name is not a nuScenes sample token");
    const auto it = sample_by_token_.find(*token);
    if (it == sample_by_token_.end())
      throw InputError(item.png, "no sample " + stem + " in " +
                                     (dataroot_ / info_.dataset_version).string());
    const nu::Index sample = it->second;
    auto ego_from = [&](const nu::CalibratedSensor& sensor) {
      return geom::MakeRigid3(sensor.rotation_wxyz,
                              Eigen::Vector3d(sensor.translation[0], sensor.translation[1],
                                              sensor.translation[2]));
    };
    viewer::GroundMarkers markers;
    std::vector<std::string> all;
    for (const nu::Sensor& sensor : tables_->sensors)
      if (sensor.modality == "camera") all.push_back(sensor.channel);
    for (const std::string& channel : CameraNames(all)) {
      const nu::Index data_index = tables_->SampleDataOf(sample, channel);
      if (data_index == nu::kNone) continue;  // a sample without this camera
      const nu::SampleData& data = tables_->sample_data[data_index];
      const nu::CalibratedSensor& sensor = tables_->calibrated_sensors[data.calibrated_sensor];
      if (!sensor.has_intrinsics) continue;
      viewer::CameraFrustum camera;
      camera.name = channel;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) camera.intrinsics(r, c) = sensor.intrinsics_rowmajor[r * 3 + c];
      camera.width_px = data.width_px;
      camera.ego_from_camera = ego_from(sensor);
      viewer::CameraModel image;
      image.intrinsics = camera.intrinsics;
      image.width_px = data.width_px;
      image.height_px = data.height_px;
      image.ego_from_camera = camera.ego_from_camera;
      const fs::path jpeg = dataroot_ / std::string(tables_->Filename(data));
      image.jpeg_bytes = ReadFileBytes(jpeg);
      image.jpeg_source = jpeg.string();
      markers.images.push_back(std::move(image));
      markers.image_names.push_back(channel);
      markers.cameras.push_back(std::move(camera));
    }
    if (info_.frame == viewer::LabelFrame::kLidar) {
      const nu::Index lidar = tables_->SampleDataOf(sample, "LIDAR_TOP");
      if (lidar == nu::kNone)
        throw InputError(item.png, "sample " + stem + " has no LIDAR_TOP keyframe");
      markers.view_from_ego =
          ego_from(tables_->calibrated_sensors[tables_->sample_data[lidar].calibrated_sensor])
              .inverse();
    }
    return markers;
  }

  viewer::GroundMarkers FindArgoverseRig(const Item& item) {
    // <split>/<log>/<log>_<lidar ts>.png|.npy, as the generator writes them.
    const fs::path key(item.key);
    std::vector<std::string> parts;
    for (const fs::path& part : key) parts.push_back(part.string());
    if (parts.size() != 3 || parts[2].rfind(parts[1] + "_", 0) != 0)
      throw InputError(item.png, "not an Argoverse ground label path <split>/<log>/<log>_<ts>");
    const fs::path log_dir = dataroot_ / parts[0] / parts[1];
    const dataset::argoverse::VehicleCalibration& calibration = Calibration(log_dir);
    viewer::GroundMarkers markers;
    std::vector<std::string> all;
    for (const auto& camera : calibration.cameras) all.push_back(camera.name);
    for (const std::string& name : CameraNames(all)) {
      const dataset::argoverse::CameraCalibration* found = calibration.Find(name);
      if (found == nullptr)
        throw InputError(log_dir / "vehicle_calibration_info.json", "image_raw_" + name,
                         "camera_data_", "no such camera");
      viewer::CameraFrustum camera;
      camera.name = name;
      camera.intrinsics = found->Intrinsics();
      camera.ego_from_camera = found->ego_from_camera;
      camera.width_px = ArgoverseImageWidth(log_dir / name, *found);
      // The camera's image nearest the sweep, when the log has images.
      const std::string sweep_ts = parts[2].substr(parts[1].size() + 1);
      if (const std::optional<fs::path> jpeg = NearestImage(log_dir / name, name, sweep_ts)) {
        viewer::CameraModel image;
        image.intrinsics = camera.intrinsics;
        image.ego_from_camera = camera.ego_from_camera;
        image.jpeg_bytes = ReadFileBytes(*jpeg);
        image.jpeg_source = jpeg->string();
        markers.images.push_back(std::move(image));
        markers.image_names.push_back(name);
      }
      markers.cameras.push_back(std::move(camera));
    }
    if (info_.frame == viewer::LabelFrame::kLidar)
      markers.view_from_ego = calibration.ego_from_up_lidar.inverse();
    return markers;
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

  // The calibration has no image size: read it from one of the camera's JPEGs.
  // A log without images (a metadata-only copy) falls back to 2 cx, the
  // centred principal point of the ring cameras.
  int ArgoverseImageWidth(const fs::path& camera_dir,
                          const dataset::argoverse::CameraCalibration& calibration) {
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

  const dataset::argoverse::VehicleCalibration& Calibration(const fs::path& log_dir) {
    auto it = calibrations_.find(log_dir.string());
    if (it == calibrations_.end())
      it = calibrations_
               .emplace(log_dir.string(), dataset::argoverse::ReadVehicleCalibration(
                                              log_dir / "vehicle_calibration_info.json"))
               .first;
    return it->second;
  }

  viewer::CameraModel FindNuScenes(const Item& item) {
    namespace nu = dataset::nuscenes;
    LoadNuScenes();
    // nuScenes labels are named <camera sample_data token>.png.
    const std::string stem = item.png.stem().string();
    const std::optional<nu::Token> token = nu::Token::FromHex(stem);
    if (!token) throw InputError(item.png, "file name is not a nuScenes sample_data token");
    const auto it = by_token_.find(*token);
    if (it == by_token_.end())
      throw InputError(item.png, "no keyframe sample_data " + stem + " in " +
                                     (dataroot_ / info_.dataset_version).string());
    const nu::SampleData& data = tables_->sample_data[it->second];
    const nu::CalibratedSensor& sensor = tables_->calibrated_sensors[data.calibrated_sensor];
    if (!sensor.has_intrinsics)
      throw InputError(dataroot_ / info_.dataset_version / "calibrated_sensor.json",
                       sensor.token.Hex(), "camera_intrinsic", "empty: not a camera");
    viewer::CameraModel camera;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) camera.intrinsics(r, c) = sensor.intrinsics_rowmajor[r * 3 + c];
    camera.width_px = data.width_px;
    camera.height_px = data.height_px;
    camera.ego_from_camera = geom::MakeRigid3(
        sensor.rotation_wxyz,
        Eigen::Vector3d(sensor.translation[0], sensor.translation[1], sensor.translation[2]));
    const std::string filename(tables_->Filename(data));
    if (!ResolvesInside(dataroot_, filename))
      throw InputError(dataroot_ / info_.dataset_version / "sample_data.json",
                       "(token " + data.token.Hex() + ")", "filename",
                       "\"" + filename + "\" resolves outside the dataroot");
    const fs::path jpeg = dataroot_ / filename;
    camera.jpeg_bytes = ReadFileBytes(jpeg);
    camera.jpeg_source = jpeg.string();
    return camera;
  }

  viewer::CameraModel FindArgoverse(const Item& item) {
    // <split>/<log>/<camera>/<camera>_<ts>.png, as the generator writes them.
    const fs::path key(item.key);
    std::vector<std::string> parts;
    for (const fs::path& part : key) parts.push_back(part.string());
    if (parts.size() != 4 || parts[3].rfind(parts[2] + "_", 0) != 0)
      throw InputError(item.png,
                       "not an Argoverse label path <split>/<log>/<camera>/<camera>_<ts>.png");
    const fs::path log_dir = dataroot_ / parts[0] / parts[1];
    const dataset::argoverse::CameraCalibration* calibration = Calibration(log_dir).Find(parts[2]);
    if (calibration == nullptr)
      throw InputError(log_dir / "vehicle_calibration_info.json", "image_raw_" + parts[2],
                       "camera_data_", "no such camera");
    viewer::CameraModel camera;
    camera.intrinsics = calibration->Intrinsics();
    camera.ego_from_camera = calibration->ego_from_camera;
    const fs::path jpeg = log_dir / parts[2] / (parts[3] + ".jpg");
    camera.jpeg_bytes = ReadFileBytes(jpeg);
    camera.jpeg_source = jpeg.string();
    return camera;
  }

  fs::path dataroot_;
  viewer::LabelSetInfo info_;
  fs::path labels_json_;
  std::optional<dataset::nuscenes::Tables> tables_;
  std::map<dataset::nuscenes::Token, dataset::nuscenes::Index> by_token_;
  std::map<dataset::nuscenes::Token, dataset::nuscenes::Index> sample_by_token_;
  std::map<std::string, int> widths_;
  std::map<std::string, dataset::argoverse::VehicleCalibration> calibrations_;
};

std::vector<int> ParseLayers(const std::string& list, const viewer::LabelSetInfo& info) {
  std::vector<int> layers;
  if (list.empty()) return layers;
  std::vector<std::string> names;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = list.find(',', start);
    names.push_back(list.substr(start, comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  for (const std::string& name : names) {
    int index = -1;
    for (int c = 0; c < info.num_classes(); ++c)
      if (info.class_names[c] == name || std::to_string(c) == name) index = c;
    if (index < 0) {
      std::string known;
      for (const std::string& n : info.class_names) known += " " + n;
      throw std::invalid_argument("--layers: unknown class '" + name + "'; " + info.dataset +
                                  " has:" + known);
    }
    layers.push_back(index);
  }
  return layers;
}

// How a label's cells go on the screen: camera labels far at the top; ego
// labels forward (x) up and left (y) left; LiDAR labels with the car's forward
// up: nuScenes LIDAR_TOP points y forward (drawn +y up, x right), Argoverse's
// up LiDAR x forward (drawn as the ego frame).
viewer::PanelStyle PanelStyleOf(const viewer::LabelSetInfo& info) {
  viewer::PanelStyle style;
  if (info.frame == viewer::LabelFrame::kEgo)
    style.orientation = viewer::PanelOrientation::kForwardX;
  else if (info.frame == viewer::LabelFrame::kLidar)
    style.orientation = info.dataset == "nuscenes" ? viewer::PanelOrientation::kForwardY
                                                   : viewer::PanelOrientation::kForwardX;
  // v2 sets may list objects before map layers (lss: vehicle is bit 0): the
  // composite stacks map and raster layers first, then objects, each in bit order.
  if (!info.object_layer.empty()) {
    for (int pass = 0; pass < 2; ++pass)
      for (int c = 0; c < info.num_classes(); ++c)
        if (info.object_layer[static_cast<std::size_t>(c)] == (pass == 1))
          style.draw_order.push_back(c);
  }
  return style;
}

// Camera thumbnails in the usual arrangement, as a driver would see them:
// nuScenes front-left, front, front-right over back-left, back, back-right;
// Argoverse's ring likewise. Other names follow in their given order.
void ArrangeThumbnails(viewer::GroundMarkers* markers) {
  static const std::vector<std::string> kOrder = {
      "CAM_FRONT_LEFT", "CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_BACK_LEFT", "CAM_BACK",
      "CAM_BACK_RIGHT", "ring_front_left", "ring_front_center", "ring_front_right",
      "ring_side_left", "ring_rear_left", "ring_rear_right", "ring_side_right"};
  auto rank = [](const std::string& name) {
    const auto it = std::find(kOrder.begin(), kOrder.end(), name);
    return static_cast<int>(it - kOrder.begin());
  };
  std::vector<std::size_t> order(markers->images.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return rank(markers->image_names[a]) < rank(markers->image_names[b]);
  });
  std::vector<viewer::CameraModel> images;
  std::vector<std::string> names;
  for (const std::size_t k : order) {
    images.push_back(std::move(markers->images[k]));
    names.push_back(markers->image_names[k]);
  }
  markers->images = std::move(images);
  markers->image_names = std::move(names);
}

std::string MarkerNote(const viewer::LabelSetInfo& info, bool have_dataset) {
  if (info.frame == viewer::LabelFrame::kLidar && !have_dataset)
    return "ego car, at the LiDAR";  // without the dataset its mount is unknown
  return "ego car, forward up";
}

// The labels of --scene, in time order: nuScenes needs --dataroot (the scene's
// samples); an Argoverse log's labels are the ones under <split>/<log>/, whose
// names sort by timestamp.
std::vector<fs::path> SceneLabels(const std::vector<fs::path>& all, const ViewFlags& flags,
                                  const viewer::LabelSetInfo& info, const fs::path& labels_json) {
  std::vector<fs::path> selected;
  if (info.dataset == "nuscenes") {
    if (flags.dataroot.empty())
      throw std::invalid_argument("--scene needs --dataroot for nuScenes (the scene's samples)");
    CameraFinder finder(flags.dataroot, info, labels_json);
    std::map<std::string, fs::path> by_stem;
    for (const fs::path& path : all) by_stem.emplace(path.stem().string(), path);
    for (const std::string& key : finder.NuScenesSceneKeys(flags.scene))
      if (const auto it = by_stem.find(key); it != by_stem.end()) selected.push_back(it->second);
    return selected;
  }
  for (const fs::path& path : all)
    for (const fs::path& part : path.parent_path())
      if (part == flags.scene) {
        selected.push_back(path);
        break;
      }
  return selected;
}

int RunView(const ViewFlags& flags) {
  const fs::path input = flags.inputs.front();
  fs::path label_dir;
  fs::path labels_json;
  std::vector<Item> items;
  const bool input_is_dir = fs::is_directory(input);
  if (input_is_dir) {
    label_dir = input;
    labels_json = label_dir / "labels.json";
  } else {
    if (!fs::exists(input)) throw InputError(input, "no such file or directory");
    labels_json = viewer::FindLabelSetJson(input);
    label_dir = labels_json.parent_path();
    items.push_back({input, KeyOf(fs::absolute(input).lexically_relative(label_dir))});
  }
  const viewer::LabelSetInfo info = viewer::ReadLabelSetJson(labels_json);

  // Which labels: keys, else --grid N, else (gallery or stats of a folder) all,
  // else the given file or the folder's first label.
  const std::vector<std::string> keys(flags.inputs.begin() + 1, flags.inputs.end());
  if (!keys.empty()) {
    items.clear();
    for (const std::string& key : keys) {
      fs::path png = label_dir / key;
      if (png.extension() != info.extension()) png += info.extension();
      items.push_back({png, KeyOf(fs::path(key).replace_extension())});
    }
  } else if (input_is_dir) {
    std::vector<fs::path> all = viewer::ListLabelFiles(label_dir, info.extension());
    // A gallery written inside the label folder holds figure PNGs, not labels.
    if (!flags.html_dir.empty() && fs::exists(flags.html_dir))
      std::erase_if(all, [&](const fs::path& p) { return IsUnder(label_dir / p, flags.html_dir); });
    if (!flags.scene.empty()) all = SceneLabels(all, flags, info, labels_json);
    if (all.empty())
      throw InputError(label_dir, (flags.scene.empty() ? std::string() : "scene " + flags.scene + ": ") +
                                      (info.file_kind == viewer::LabelFileKind::kNpy
                                           ? "no label .npy files in this folder"
                                           : "no label PNGs in this folder"));
    std::size_t count = 1;
    if (flags.grid > 0)
      count = std::min<std::size_t>(static_cast<std::size_t>(flags.grid), all.size());
    else if (!flags.html_dir.empty() || flags.stats || !flags.scene.empty())
      count = all.size();
    for (std::size_t i = 0; i < count; ++i) items.push_back({label_dir / all[i], KeyOf(all[i])});
  }
  const bool sheet = items.size() > 1 && (flags.grid > 0 || !keys.empty() || !flags.scene.empty());

  viewer::FigureOptions options;
  options.layers = ParseLayers(flags.layers, info);
  options.frame = info.frame;
  options.style = PanelStyleOf(info);
  std::optional<CameraFinder> finder;
  if (!flags.dataroot.empty()) finder.emplace(flags.dataroot, info, labels_json);
  const bool want_figures = !flags.html_dir.empty() || !flags.out_file.empty() || !flags.stats;

  viewer::ClassStats stats;
  std::vector<viewer::RgbImage> figures;
  viewer::GalleryPage page;
  page.title = "bevforge labels: " + info.dataset + " " + info.dataset_version + " (" +
               label_dir.string() + ")";
  page.grid = info.grid;
  page.class_names = info.class_names;
  page.style = options.style;
  for (std::size_t i = 0; i < items.size(); ++i) {
    const Item& item = items[i];
    const viewer::Label label = viewer::ReadLabel(item.png, info);
    stats += viewer::CountClasses(label, info.num_classes());
    if (!want_figures) continue;
    std::optional<viewer::CameraModel> camera;
    viewer::GroundMarkers markers;
    if (info.ground_view()) {
      if (finder) {
        markers = finder->FindRig(item);
        ArrangeThumbnails(&markers);
      }
      markers.note = MarkerNote(info, finder.has_value());
      options.ground = &markers;
    } else if (finder) {
      camera = finder->Find(item);
    }
    // Camera figures keep their v1 title; ground views name their frame.
    options.title = item.key + "  [" + info.dataset +
                    (info.ground_view()
                         ? ", " + std::string(viewer::LabelFrameName(info.frame)) + " frame]"
                         : "]");
    viewer::RgbImage figure =
        viewer::RenderFigure(label, info.class_names, options, camera ? &*camera : nullptr);
    options.ground = nullptr;  // `markers` ends with this iteration
    if (!flags.html_dir.empty())
      page.entries.push_back(
          viewer::WriteGalleryFigure(flags.html_dir, static_cast<int>(i), item.key, label, figure));
    if (!flags.out_file.empty() || flags.html_dir.empty()) {
      // A contact sheet of full figures gets large; halve each tile beyond 4.
      if (sheet && items.size() > 4) figure = viewer::ShrinkToWidth(figure, figure.width / 2);
      figures.push_back(std::move(figure));
    }
  }

  if (flags.stats) std::cout << viewer::FormatStatsTable(stats, info.class_names);
  if (!flags.html_dir.empty()) {
    page.stats = stats;
    viewer::WriteGalleryPage(flags.html_dir, page);
    std::cout << "wrote " << (fs::path(flags.html_dir) / "index.html").string() << " ("
              << page.entries.size() << " labels)\n";
  }
  if (!figures.empty()) {
    const int columns = flags.columns > 0 ? flags.columns
                                          : static_cast<int>(std::ceil(std::sqrt(figures.size())));
    const viewer::RgbImage image = figures.size() == 1 ? figures.front()
                                                       : viewer::TileImages(figures, columns);
    const fs::path out = flags.out_file.empty() ? fs::path("bevforge-view.png") : fs::path(flags.out_file);
    WriteFileAtomic(out, viewer::EncodeFigurePng(image));
    std::cout << "wrote " << out.string() << " (" << image.width << "x" << image.height << ", "
              << figures.size() << (figures.size() == 1 ? " label" : " labels") << ")\n";
  }
  return 0;
}

}  // namespace

void RegisterView(CLI::App& app, Action* action) {
  static ViewFlags flags_storage;
  ViewFlags* flags = &flags_storage;
  CLI::App* sub = app.add_subcommand(
      "view",
      "Render labels as figures: BEV map (camera labels far at the top, ego/lidar labels forward "
      "up with the ego car and camera fields of view) + legend (+ camera overlay)");
  sub->add_option("inputs", flags->inputs,
                  "LABEL.png|.npy or OUTDIR (the folder with labels.json), then optional label "
                  "keys (paths under OUTDIR, extension optional) for a contact sheet")
      ->required();
  sub->add_option("--dataroot", flags->dataroot,
                  "Dataset root: camera labels are projected onto their camera image (nuscenes: "
                  "the PNG stem is the sample_data token; argoverse: <split>/<log>/<camera>/...); "
                  "ego/lidar labels get the sample's camera fields of view (nuscenes: the stem "
                  "is the sample token; argoverse: <split>/<log>/<log>_<ts>)")
      ->check(CLI::ExistingDirectory);
  sub->add_option("--out", flags->out_file, "Figure PNG to write (default bevforge-view.png)");
  // One string split here: a vector option would take a following positional as a layer.
  sub->add_option("--layers", flags->layers, "Show these classes side by side: a,b,... (names or bits)");
  sub->add_option("--grid", flags->grid, "Contact sheet of the first N labels of OUTDIR (by name)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--columns", flags->columns, "Contact sheet columns (default ~sqrt(N))")
      ->check(CLI::PositiveNumber);
  sub->add_option("--html", flags->html_dir,
                  "Write a static gallery (index.html, figures/, thumbs/) into this folder");
  sub->add_option("--scene", flags->scene,
                  "Only the labels of this nuScenes scene (needs --dataroot) or Argoverse log, in "
                  "time order (with --grid N: its first N; else a sheet of all)");
  sub->add_flag("--stats", flags->stats,
                "Print per-class cell counts and the visible fraction (of all labels of OUTDIR)");
  sub->callback([action, flags] { *action = [flags] { return RunView(*flags); }; });
}

}  // namespace bev::tools
