#include "pipeline/label_spec.h"

#include <cmath>
#include <cstdio>
#include <set>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "core/files.h"
#include "core/input_error.h"

#ifndef BEV_LAYERSETS_DIR
#define BEV_LAYERSETS_DIR "layersets"
#endif

namespace bev::pipeline {
namespace {

using json = nlohmann::json;

std::vector<std::string> NameArray(const json& value, const std::filesystem::path& path,
                                   const std::string& record, const std::string& field) {
  if (!value.is_array() || value.empty())
    throw InputError(path, record, field, "expected a non-empty array of names");
  std::vector<std::string> names;
  for (const json& item : value) {
    if (!item.is_string() || item.get<std::string>().empty())
      throw InputError(path, record, field, "expected non-empty strings");
    names.push_back(item.get<std::string>());
  }
  return names;
}

// One value of a `where` condition: a string or a boolean.
RecordField FilterValue(const json& value, const std::string& field, const std::filesystem::path& path,
                        const std::string& record) {
  if (value.is_string()) return {field, value.get<std::string>(), false};
  if (value.is_boolean()) return {field, value.get<bool>() ? "true" : "false", true};
  throw InputError(path, record, "where." + field, "expected a string, a boolean or a non-empty array of them");
}

// `where`: {"field": value or [values], ...}.
std::vector<RecordFilter> WhereFilters(const json& value, const std::filesystem::path& path,
                                       const std::string& record) {
  if (!value.is_object() || value.empty())
    throw InputError(path, record, "where", "expected an object of record field -> value(s)");
  std::vector<RecordFilter> filters;
  for (const auto& [field, values] : value.items()) {
    if (field.empty()) throw InputError(path, record, "where", "empty field name");
    RecordFilter filter{field, {}};
    if (values.is_array()) {
      if (values.empty()) throw InputError(path, record, "where." + field, "expected a non-empty array");
      for (const json& v : values) filter.values.push_back(FilterValue(v, field, path, record));
    } else {
      filter.values.push_back(FilterValue(values, field, path, record));
    }
    filters.push_back(std::move(filter));
  }
  return filters;
}

// Parses "a,b,c,d" into four numbers.
std::array<double, 4> ParseExtent(const std::string& text) {
  std::array<double, 4> v{};
  char tail = 0;
  if (std::sscanf(text.c_str(), "%lf,%lf,%lf,%lf%c", &v[0], &v[1], &v[2], &v[3], &tail) != 4)
    throw std::invalid_argument("--extent: expected x_min,x_max,y_min,y_max in metres, got '" +
                                text + "'");
  for (double x : v)
    if (!std::isfinite(x)) throw std::invalid_argument("--extent: values must be finite");
  if (!(v[0] < v[1] && v[2] < v[3]))
    throw std::invalid_argument("--extent: expected x_min < x_max and y_min < y_max");
  return v;
}

int WholeCells(double min_m, double max_m, double resolution_m, const char* axis) {
  const double cells = (max_m - min_m) / resolution_m;
  const double rounded = std::round(cells);
  if (!(std::abs(cells - rounded) < 1e-6) || rounded < 1)
    throw std::invalid_argument(std::string("--extent/--resolution: the ") + axis +
                                " extent is not a whole number of cells");
  if (rounded > 1e6) throw std::invalid_argument("--extent/--resolution: grid too large");
  return static_cast<int>(rounded);
}

}  // namespace

LayerSet ReadLayerSetFile(const std::filesystem::path& path, const std::string& dataset) {
  json root;
  try {
    root = json::parse(ReadFileText(path));
  } catch (const json::exception& e) {
    throw InputError(path, std::string("not valid JSON: ") + e.what());
  }
  if (!root.is_object()) throw InputError(path, "layer set", "", "expected a JSON object");
  static const std::set<std::string> kTop = {"format", "name", "dataset", "description", "layers"};
  for (const auto& [key, value] : root.items())
    if (!kTop.count(key)) throw InputError(path, "layer set", key, "unknown key");
  if (root.value("format", "") != "bevforge-layer-set-v1")
    throw InputError(path, "layer set", "format", "expected \"bevforge-layer-set-v1\"");
  LayerSet set;
  if (!root.contains("name") || !root["name"].is_string() || root["name"].get<std::string>().empty())
    throw InputError(path, "layer set", "name", "expected a non-empty string");
  set.name = root["name"].get<std::string>();
  if (root.contains("dataset")) {
    if (!root["dataset"].is_string()) throw InputError(path, "layer set", "dataset", "expected a string");
    set.dataset = root["dataset"].get<std::string>();
    if (set.dataset != "nuscenes" && set.dataset != "argoverse")
      throw InputError(path, "layer set", "dataset", "expected \"nuscenes\" or \"argoverse\"");
    if (!dataset.empty() && set.dataset != dataset)
      throw InputError(path, "layer set", "dataset",
                       "is for " + set.dataset + ", not " + dataset);
  }
  if (!root.contains("layers") || !root["layers"].is_array() || root["layers"].empty())
    throw InputError(path, "layer set", "layers", "expected a non-empty array");
  const json& layers = root["layers"];
  if (layers.size() > static_cast<std::size_t>(LayerSet::kMaxLayers))
    throw InputError(path, "layer set", "layers",
                     "at most " + std::to_string(LayerSet::kMaxLayers) + " layers (+ INVALID) fit a label");
  for (std::size_t k = 0; k < layers.size(); ++k) {
    const std::string record = "layers[" + std::to_string(k) + "]";
    const json& entry = layers[k];
    if (!entry.is_object()) throw InputError(path, record, "", "expected an object");
    Layer layer;
    for (const auto& [key, value] : entry.items()) {
      if (key == "name") {
        if (!value.is_string() || value.get<std::string>().empty())
          throw InputError(path, record, "name", "expected a non-empty string");
        layer.name = value.get<std::string>();
      } else if (key == "map_polygons") {
        layer.sources.map_polygons = NameArray(value, path, record, key);
      } else if (key == "boxes") {
        layer.sources.boxes = NameArray(value, path, record, key);
      } else if (key == "rasters") {
        layer.sources.rasters = NameArray(value, path, record, key);
      } else if (key == "map_lines") {
        layer.sources.map_lines = NameArray(value, path, record, key);
      } else if (key == "map_polygon_boundaries") {
        layer.sources.map_polygon_boundaries = NameArray(value, path, record, key);
      } else if (key == "where") {
        layer.sources.where = WhereFilters(value, path, record);
      } else if (key == "width_m") {
        if (!value.is_number() || !(value.get<double>() > 0 && value.get<double>() <= 100))
          throw InputError(path, record, key, "expected a line width in metres, 0 < w <= 100");
        layer.sources.line_width_m = value.get<double>();
      } else {
        throw InputError(path, record, key,
                         "unknown key (expected name, map_polygons, map_lines, map_polygon_boundaries, "
                         "width_m, where, boxes, rasters)");
      }
    }
    if (layer.name.empty()) throw InputError(path, record, "name", "missing");
    if (entry.contains("width_m") && !layer.sources.draws_lines())
      throw InputError(path, record, "width_m",
                       "a width needs map_lines or map_polygon_boundaries to apply to");
    if (!layer.sources.where.empty() && layer.sources.map_polygons.empty() &&
        !layer.sources.draws_lines())
      throw InputError(path, record, "where", "a record filter needs map sources to apply to");
    if (layer.sources.empty())
      throw InputError(path, record, "sources", "layer '" + layer.name + "' has no source");
    if (set.IndexOf(layer.name) >= 0)
      throw InputError(path, record, "name", "duplicate layer name '" + layer.name + "'");
    set.layers.push_back(std::move(layer));
  }
  return set;
}

std::filesystem::path ShippedLayerSetPath(const std::string& name) {
  return std::filesystem::path(BEV_LAYERSETS_DIR) / (name + ".json");
}

LayerSet ShippedLayerSet(const std::string& name, const std::string& dataset) {
  return ReadLayerSetFile(ShippedLayerSetPath(name), dataset);
}

bool LabelSpec::is_paper_label() const {
  return preset == "pon" && frame == geom::ViewFrame::kCamera && camera_grid == GridSpec{} &&
         (layers.name == "nuscenes-pon" || layers.name == "argoverse-pon");
}

GridSpec LabelSpec::label_grid() const { return is_camera() ? camera_grid : ground.AsGridSpec(); }

LabelSpec ResolveLabelSpec(const LabelSpecRequest& request, const std::string& dataset) {
  LabelSpec spec;
  spec.preset = request.preset;
  std::string layer_set;
  if (request.preset == "pon") {
    spec.frame = geom::ViewFrame::kCamera;
    layer_set = dataset + "-pon";
  } else if (request.preset == "lss") {
    spec.frame = geom::ViewFrame::kEgo;
    spec.ground = geom::GroundGrid{-50, 50, -50, 50, 0.5};
    // Argoverse's LSS-style set is its own classes with the drivable raster.
    layer_set = dataset == "nuscenes" ? "nuscenes-lss" : "argoverse-pon";
  } else if (request.preset == "bevfusion-map" && dataset == "nuscenes") {
    // BEVFusion's map segmentation: the LiDAR frame, [-50, 50)^2 at 0.5 m.
    spec.frame = geom::ViewFrame::kLidar;
    spec.ground = geom::GroundGrid{-50, 50, -50, 50, 0.5};
    layer_set = "nuscenes-bevfusion-map";
  } else if (request.preset == "hdmapnet" && dataset == "nuscenes") {
    // HDMapNet's semantic map: ego frame, 60 m x 30 m at 0.15 m (400 x 200).
    spec.frame = geom::ViewFrame::kEgo;
    spec.ground = geom::GroundGrid{-30, 30, -15, 15, 0.15};
    layer_set = "nuscenes-hdmapnet";
  } else {
    throw std::invalid_argument("--preset: unknown preset '" + request.preset + "' for " + dataset +
                                " (pon, lss" + (dataset == "nuscenes" ? ", bevfusion-map, hdmapnet" : "") + ")");
  }
  const bool customised = request.view || request.extent || request.resolution_m || request.classes_file;
  if (request.view) {
    if (*request.view == "camera") {
      if (!spec.is_camera()) spec.camera_grid = GridSpec{};
      spec.frame = geom::ViewFrame::kCamera;
    } else if (*request.view == "ego" || *request.view == "lidar") {
      if (spec.is_camera()) spec.ground = geom::GroundGrid{-50, 50, -50, 50, 0.5};
      spec.frame = *request.view == "ego" ? geom::ViewFrame::kEgo : geom::ViewFrame::kLidar;
    } else {
      throw std::invalid_argument("--view: expected camera, ego or lidar, got '" + *request.view + "'");
    }
  }
  if (request.resolution_m && !(*request.resolution_m > 0 && std::isfinite(*request.resolution_m)))
    throw std::invalid_argument("--resolution: expected a positive number of metres");
  if (request.extent || request.resolution_m) {
    if (spec.is_camera()) {
      // Camera view: x = depth (z_min..z_max), y = camera x (x_min..x_max).
      const GridSpec& g = spec.camera_grid;
      std::array<double, 4> e = {g.z_min_m, g.z_max_m(), g.x_min_m, g.x_max_m()};
      if (request.extent) e = ParseExtent(*request.extent);
      if (!(e[0] > 0)) throw std::invalid_argument("--extent: a camera view starts in front of the camera (x_min > 0)");
      const double r = request.resolution_m.value_or(g.resolution_m);
      spec.camera_grid.z_min_m = e[0];
      spec.camera_grid.x_min_m = e[2];
      spec.camera_grid.resolution_m = r;
      spec.camera_grid.rows = WholeCells(e[0], e[1], r, "x (depth)");
      spec.camera_grid.cols = WholeCells(e[2], e[3], r, "y");
    } else {
      geom::GroundGrid& g = spec.ground;
      if (request.extent) {
        const std::array<double, 4> e = ParseExtent(*request.extent);
        g.x_min_m = e[0];
        g.x_max_m = e[1];
        g.y_min_m = e[2];
        g.y_max_m = e[3];
      }
      if (request.resolution_m) g.resolution_m = *request.resolution_m;
      WholeCells(g.x_min_m, g.x_max_m, g.resolution_m, "x");
      WholeCells(g.y_min_m, g.y_max_m, g.resolution_m, "y");
    }
  }
  const GridSpec grid = spec.label_grid();
  const long long cells = static_cast<long long>(grid.rows) * grid.cols;
  if (cells > kMaxGridCells && !request.force_grid)
    throw std::invalid_argument("the grid has " + std::to_string(grid.rows) + " x " +
                                std::to_string(grid.cols) + " cells (over " +
                                std::to_string(kMaxGridCells) +
                                "); check --extent/--resolution or pass --force-grid");
  spec.layers = request.classes_file ? ReadLayerSetFile(*request.classes_file, dataset)
                                     : ShippedLayerSet(layer_set, dataset);
  if (request.line_width_m) {
    const double w = *request.line_width_m;
    if (!(w > 0 && w <= 100)) throw std::invalid_argument("--line-width: expected metres, 0 < w <= 100");
    bool applied = false;
    for (Layer& layer : spec.layers.layers)
      if (layer.sources.draws_lines()) {
        layer.sources.line_width_m = w;
        applied = true;
      }
    if (!applied)
      throw std::invalid_argument("--line-width: layer set '" + spec.layers.name +
                                  "' has no line or boundary layer to apply it to");
  }
  // A preset with its view or classes changed is no longer that preset (the
  // paper's label stays "pon" when the overrides restate its defaults). The
  // line width is a knob of the preset (hdmapnet's): it is recorded in the
  // layers' sources, not in the preset's name.
  if (customised && !spec.is_paper_label()) spec.preset = "custom";
  return spec;
}

}  // namespace bev::pipeline
