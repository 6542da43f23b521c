#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include "core/grid_spec.h"
#include "core/layer_set.h"
#include "geom/view.h"
#include "records/labels_json.h"

namespace bev::pipeline {

// Reads a layer set file (schemas/layer-set.schema.json): unknown keys, empty
// or duplicate names, a layer without sources, more than LayerSet::kMaxLayers
// layers, or a `dataset` other than `dataset` are InputErrors naming the file,
// the layer and the field.
LayerSet ReadLayerSetFile(const std::filesystem::path& path, const std::string& dataset);

// A shipped layer set, layersets/<name>.json.
LayerSet ShippedLayerSet(const std::string& name, const std::string& dataset);
std::filesystem::path ShippedLayerSetPath(const std::string& name);

// What a generate run labels: a view and a layer set. `preset` names the
// shipped combination it came from ("pon", "lss") or "custom".
struct LabelSpec {
  std::string preset = "pon";
  geom::ViewFrame frame = geom::ViewFrame::kCamera;
  GridSpec camera_grid;       // frame kCamera
  geom::GroundGrid ground;    // frames kEgo, kLidar
  LayerSet layers;
  // True for the paper's label exactly (camera frame, default grid, the
  // dataset's pon layer set): written as bevforge-labels-v1, unchanged.
  bool is_paper_label() const;
  bool is_camera() const { return frame == geom::ViewFrame::kCamera; }
  // The label's cells (camera grid, or the ground grid as a GridSpec).
  GridSpec label_grid() const;
  // How the labels are stored: the 16-bit PNG while the layers fit it.
  records::LabelEncoding encoding() const { return records::EncodingFor(layers.num_layers()); }
};

// Grids larger than this many cells are refused unless forced: a typo in
// --extent or --resolution must not become a 4 GB grid.
inline constexpr long long kMaxGridCells = 4096LL * 4096LL;

// The command line's choice, before it is resolved against a dataset.
struct LabelSpecRequest {
  std::string preset = "pon";
  std::optional<std::string> view;   // "camera" | "ego" | "lidar"
  std::optional<std::string> extent; // "x0,x1,y0,y1" (camera view: x = depth z, y = camera x)
  std::optional<double> resolution_m;
  std::optional<std::filesystem::path> classes_file;
  // Width of every line and boundary layer (--line-width), replacing the
  // layer set's width_m; refused for a set without such layers.
  std::optional<double> line_width_m;
  bool force_grid = false;
};

// Resolves a request for `dataset` ("nuscenes" | "argoverse"): the preset's
// view and layer set, then the overrides. Throws std::invalid_argument for bad
// combinations (unknown preset or view, an extent that is not a whole number
// of cells, a grid over kMaxGridCells without force) and InputError for a bad
// class file.
LabelSpec ResolveLabelSpec(const LabelSpecRequest& request, const std::string& dataset);

}  // namespace bev::pipeline
