#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <optional>
#include <stdexcept>

#include "core/files.h"
#include "core/input_error.h"
#include "fusemap/fuse_run.h"
#include "pipeline/dataset_source.h"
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

// The cameras of labels in the dataset under --dataroot, from the dataset's
// source (pipeline/dataset_source.h: the only code that knows the layouts);
// the viewer gets plain CameraModels.
class CameraFinder {
 public:
  CameraFinder(pipeline::DatasetSource* source, const viewer::LabelSetInfo& info,
               fs::path labels_json)
      : source_(source), info_(info), labels_json_(std::move(labels_json)) {}

  viewer::CameraModel Find(const Item& item) {
    const pipeline::CameraLookup camera = Source().FindCamera({item.png, item.key});
    return Model(camera);
  }

  // Ground views: the sample's cameras (as fields of view) and, for the LiDAR
  // frame, where the ego lies in it.
  viewer::GroundMarkers FindRig(const Item& item) {
    const pipeline::RigLookup rig = Source().FindRig({item.png, item.key}, info_.cameras,
                                                     info_.frame == viewer::LabelFrame::kLidar);
    viewer::GroundMarkers markers;
    for (const pipeline::CameraLookup& camera : rig.cameras) {
      viewer::CameraFrustum frustum;
      frustum.name = camera.name;
      frustum.intrinsics = camera.intrinsics;
      frustum.width_px = camera.frustum_width_px;
      frustum.ego_from_camera = camera.ego_from_camera;
      if (camera.image) {
        markers.images.push_back(Model(camera));
        markers.image_names.push_back(camera.name);
      }
      markers.cameras.push_back(std::move(frustum));
    }
    if (rig.lidar_from_ego) markers.view_from_ego = *rig.lidar_from_ego;
    return markers;
  }

 private:
  pipeline::DatasetSource& Source() const {
    if (source_ == nullptr) throw NoLookup(info_, labels_json_);
    return *source_;
  }

  static viewer::CameraModel Model(const pipeline::CameraLookup& camera) {
    viewer::CameraModel model;
    model.intrinsics = camera.intrinsics;
    model.width_px = camera.width_px;
    model.height_px = camera.height_px;
    model.ego_from_camera = camera.ego_from_camera;
    if (camera.image) {
      model.jpeg_bytes = ReadFileBytes(*camera.image);
      model.jpeg_source = camera.image->string();
    }
    return model;
  }

 public:
  static InputError NoLookup(const viewer::LabelSetInfo& info, const fs::path& labels_json) {
    return InputError(labels_json, "labels", "dataset",
                      "'" + info.dataset + "' has no camera lookup (nuscenes, argoverse)");
  }

 private:
  pipeline::DatasetSource* source_;  // nullptr: a dataset without a source
  viewer::LabelSetInfo info_;
  fs::path labels_json_;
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

// The labels of --scene, in time order (the source knows how: nuScenes needs
// --dataroot for the scene's samples, an Argoverse log's are under its folder).
std::vector<fs::path> SceneLabels(const std::vector<fs::path>& all, const ViewFlags& flags,
                                  const viewer::LabelSetInfo& info, const fs::path& labels_json,
                                  pipeline::DatasetSource* source) {
  if (source == nullptr) throw CameraFinder::NoLookup(info, labels_json);
  return source->GroupLabels(all, flags.scene, info.ground_view(), info.cameras);
}

// A fused map (bevforge fuse): its figure with the ego trajectory.
int ViewFusedMap(const fs::path& tif, const ViewFlags& flags) {
  const fusemap::FusedMap map = fusemap::ReadFusedMap(tif, 2048);
  const fs::path out = flags.out_file.empty() ? fs::path("bevforge-view.png") : fs::path(flags.out_file);
  WriteFileAtomic(out, fusemap::FusedMapFigurePng(map, tif.filename().string() + "  [" +
                                                        map.Metadata("BEVFORGE_DATASET") + " " +
                                                        map.Metadata("BEVFORGE_LOCATION") + ", fused map]"));
  std::cout << "wrote " << out.string() << " (fused map " << map.grid.width << "x" << map.grid.height << ")\n";
  return 0;
}

int RunView(const ViewFlags& flags) {
  const fs::path input = flags.inputs.front();
  if (input.extension() == ".tif" || input.extension() == ".tiff") return ViewFusedMap(input, flags);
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
  // Nothing of the dataset is read until a lookup needs it.
  const std::unique_ptr<pipeline::DatasetSource> source = pipeline::OpenDatasetSource(
      {.dataset = info.dataset, .root = flags.dataroot, .version = info.dataset_version,
       .labels_json = labels_json});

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
    if (!flags.scene.empty()) all = SceneLabels(all, flags, info, labels_json, source.get());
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
  if (!flags.dataroot.empty()) finder.emplace(source.get(), info, labels_json);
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
                  "LABEL.png|.npy, OUTDIR (the folder with labels.json) or a fused MAP.tif, then optional label "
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
