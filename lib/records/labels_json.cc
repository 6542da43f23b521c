#include "records/labels_json.h"

#include <nlohmann/json.hpp>

#include "core/files.h"

namespace bev::records {
namespace {

using ojson = nlohmann::ordered_json;

ojson GridJson(const GridSpec& grid) {
  return {{"frame", "camera: x right, z forward (depth), metres"},
          {"x_min_m", grid.x_min_m},
          {"x_max_m", grid.x_max_m()},
          {"z_min_m", grid.z_min_m},
          {"z_max_m", grid.z_max_m()},
          {"resolution_m", grid.resolution_m},
          {"rows", grid.rows},
          {"cols", grid.cols},
          {"row_0", "nearest depth (z_min)"},
          {"col_0", "leftmost (x_min)"}};
}

ojson ViewJson(const LabelSetDescription::View& view) {
  ojson j;
  j["frame"] = std::string(geom::ViewFrameName(view.frame));
  if (view.frame == geom::ViewFrame::kCamera) {
    const GridSpec& g = view.camera_grid;
    // The camera grid in the v2 words: x = depth (rows), y = camera x (columns).
    j["x_min_m"] = g.z_min_m;
    j["x_max_m"] = g.z_max_m();
    j["y_min_m"] = g.x_min_m;
    j["y_max_m"] = g.x_max_m();
    j["resolution_m"] = g.resolution_m;
    j["nx"] = g.rows;
    j["ny"] = g.cols;
    j["axes"] = "x = camera z (forward), y = camera x (right)";
  } else {
    const geom::GroundGrid& g = view.ground;
    j["x_min_m"] = g.x_min_m;
    j["x_max_m"] = g.x_max_m;
    j["y_min_m"] = g.y_min_m;
    j["y_max_m"] = g.y_max_m;
    j["resolution_m"] = g.resolution_m;
    j["nx"] = g.nx();
    j["ny"] = g.ny();
    j["axes"] = view.frame == geom::ViewFrame::kEgo
                    ? "ego at the LiDAR keyframe: x forward, y left; yaw only"
                    : "LiDAR sensor: its x, y; yaw only";
  }
  j["index"] = "[i, j]: i along x from x_min, j along y from y_min; cell centres";
  return j;
}

ojson EncodingJson(LabelEncoding encoding) {
  switch (encoding) {
    case LabelEncoding::kPng16:
      return {{"kind", "png16"}, {"dtype", "uint16"}, {"shape", "[nx, ny]: PNG rows = i"}};
    case LabelEncoding::kNpyU32:
      return {{"kind", "npy"}, {"dtype", "uint32"}, {"shape", "[nx, ny], C order, little-endian"}};
    case LabelEncoding::kNpyU64:
      return {{"kind", "npy"}, {"dtype", "uint64"}, {"shape", "[nx, ny], C order, little-endian"}};
  }
  return {};
}

ojson LayersJson(const LayerSet& layers) {
  ojson out = ojson::array();
  for (int k = 0; k < layers.num_layers(); ++k) {
    const LayerSources& s = layers.layers[k].sources;
    ojson sources = ojson::object();
    if (!s.map_polygons.empty()) sources["map_polygons"] = s.map_polygons;
    if (!s.boxes.empty()) sources["boxes"] = s.boxes;
    if (!s.rasters.empty()) sources["rasters"] = s.rasters;
    if (!s.map_lines.empty()) sources["map_lines"] = s.map_lines;
    if (!s.map_polygon_boundaries.empty()) sources["map_polygon_boundaries"] = s.map_polygon_boundaries;
    if (s.draws_lines()) sources["width_m"] = s.line_width_m;
    if (!s.where.empty()) {
      ojson where = ojson::object();
      for (const RecordFilter& filter : s.where) {
        ojson values = ojson::array();
        for (const RecordField& v : filter.values) {
          if (v.boolean) {
            values.push_back(v.value == "true");
          } else {
            values.push_back(v.value);
          }
        }
        where[filter.field] = values;
      }
      sources["where"] = where;
    }
    out.push_back({{"name", layers.layers[k].name}, {"bit", k}, {"sources", sources}});
  }
  return out;
}

}  // namespace

LabelEncoding EncodingFor(int num_layers) {
  if (num_layers + 1 <= 16) return LabelEncoding::kPng16;
  return num_layers + 1 <= 32 ? LabelEncoding::kNpyU32 : LabelEncoding::kNpyU64;
}

const char* EncodingExtension(LabelEncoding encoding) {
  return encoding == LabelEncoding::kPng16 ? "png" : "npy";
}

std::string LabelSetJson(const LabelSetDescription& d) {
  ojson j;
  j["format"] = d.is_v2() ? "bevforge-labels-v2" : "bevforge-labels-v1";
  j["dataset"] = d.dataset;
  j["dataset_version"] = d.dataset_version;
  j["semantics"] = d.semantics;
  j["tool"] = "bevforge";
  j["tool_version"] = d.tool_version;
  j["layout"] = d.layout;
  if (!d.is_v2()) {
    j["encoding"] = "16-bit greyscale PNG, value = sum of 2^bit over set layers";
    j["grid"] = GridJson(d.grid);
    ojson classes = ojson::array();
    for (int i = 0; i < d.layers.num_layers(); ++i)
      classes.push_back({{"name", d.layers.layers[i].name}, {"bit", i}});
    j["classes"] = classes;
  } else {
    j["preset"] = d.view->preset;
    j["layer_set"] = d.layers.name;
    j["encoding"] = EncodingJson(d.encoding());
    j["view"] = ViewJson(*d.view);
    j["layers"] = LayersJson(d.layers);
  }
  j["invalid_bit"] = d.layers.invalid_bit();
  j["cameras"] = d.cameras;
  j["options"] = d.options;
  return j.dump(2) + "\n";
}

void WriteLabelSetJson(const std::filesystem::path& path, const LabelSetDescription& description) {
  WriteFileAtomic(path, LabelSetJson(description));
}

}  // namespace bev::records
