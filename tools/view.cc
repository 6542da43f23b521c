#include <cmath>
#include <iostream>
#include <map>
#include <optional>
#include <stdexcept>

#include "core/files.h"
#include "core/input_error.h"
#include "dataset/argoverse/calibration.h"
#include "dataset/nuscenes/tables.h"
#include "tools/subcommands.h"
#include "viewer/gallery.h"
#include "viewer/label_set.h"
#include "viewer/render.h"
#include "viewer/stats.h"

namespace bev::tools {
namespace {

namespace fs = std::filesystem;

struct ViewFlags {
  std::vector<std::string> inputs;  // LABEL.png | OUTDIR, then optional keys
  std::string dataroot;
  std::string out_file;
  std::string layers;  // comma-separated class names or bits
  int grid = 0;
  int columns = 0;
  std::string html_dir;
  bool stats = false;
};

// One label to show: its file and its key (path under the label folder, no .png).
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

 private:
  viewer::CameraModel FindNuScenes(const Item& item) {
    namespace nu = dataset::nuscenes;
    if (!tables_) {
      if (info_.dataset_version.empty())
        throw InputError(labels_json_, "labels", "dataset_version",
                         "missing: --dataroot needs it to find the nuScenes tables");
      tables_ = nu::LoadTables(dataroot_, info_.dataset_version);
      for (nu::Index i = 0; i < tables_->sample_data.size(); ++i)
        by_token_.emplace(tables_->sample_data[i].token, i);
    }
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
    auto it = calibrations_.find(log_dir.string());
    if (it == calibrations_.end())
      it = calibrations_
               .emplace(log_dir.string(), dataset::argoverse::ReadVehicleCalibration(
                                              log_dir / "vehicle_calibration_info.json"))
               .first;
    const dataset::argoverse::CameraCalibration* calibration = it->second.Find(parts[2]);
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
      if (png.extension() != ".png") png += ".png";
      items.push_back({png, KeyOf(fs::path(key).replace_extension())});
    }
  } else if (input_is_dir) {
    std::vector<fs::path> all = viewer::ListLabelPngs(label_dir);
    // A gallery written inside the label folder holds figure PNGs, not labels.
    if (!flags.html_dir.empty() && fs::exists(flags.html_dir))
      std::erase_if(all, [&](const fs::path& p) { return IsUnder(label_dir / p, flags.html_dir); });
    if (all.empty()) throw InputError(label_dir, "no label PNGs in this folder");
    std::size_t count = 1;
    if (flags.grid > 0)
      count = std::min<std::size_t>(static_cast<std::size_t>(flags.grid), all.size());
    else if (!flags.html_dir.empty() || flags.stats)
      count = all.size();
    for (std::size_t i = 0; i < count; ++i) items.push_back({label_dir / all[i], KeyOf(all[i])});
  }
  const bool sheet = items.size() > 1 && (flags.grid > 0 || !keys.empty());

  viewer::FigureOptions options;
  options.layers = ParseLayers(flags.layers, info);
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
  for (std::size_t i = 0; i < items.size(); ++i) {
    const Item& item = items[i];
    const LabelBits label = viewer::ReadLabel(item.png, info);
    viewer::Accumulate(viewer::CountClasses(label, info.num_classes()), &stats);
    if (!want_figures) continue;
    std::optional<viewer::CameraModel> camera;
    if (finder) camera = finder->Find(item);
    options.title = item.key + "  [" + info.dataset + "]";
    viewer::RgbImage figure =
        viewer::RenderFigure(label, info.class_names, options, camera ? &*camera : nullptr);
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
      "view", "Render labels as figures: BEV map (far at the top) + legend + camera overlay");
  sub->add_option("inputs", flags->inputs,
                  "LABEL.png or OUTDIR (the folder with labels.json), then optional label keys "
                  "(paths under OUTDIR, .png optional) for a contact sheet")
      ->required();
  sub->add_option("--dataroot", flags->dataroot,
                  "Dataset root: project the label onto its camera image (nuscenes: the PNG stem "
                  "is the sample_data token; argoverse: <split>/<log>/<camera>/...)")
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
  sub->add_flag("--stats", flags->stats,
                "Print per-class cell counts and the visible fraction (of all labels of OUTDIR)");
  sub->callback([action, flags] { *action = [flags] { return RunView(*flags); }; });
}

}  // namespace bev::tools
