#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/grid_spec.h"
#include "core/layer_set.h"
#include "geom/view.h"

namespace bev::records {

// How a label's cells are stored: the paper's 16-bit PNG when the layers and
// INVALID fit 16 bits, else a little-endian .npy numpy, torch and webdataset
// decode without bevforge code.
enum class LabelEncoding {
  kPng16,   // single-channel 16-bit PNG, value = sum of 2^bit
  kNpyU32,  // .npy '<u4', shape [rows, cols], C order
  kNpyU64,  // .npy '<u8'
};
// The smallest encoding that holds `num_layers` + INVALID.
LabelEncoding EncodingFor(int num_layers);
const char* EncodingExtension(LabelEncoding encoding);  // "png" | "npy"

// What produced a label directory, so a trainer never has to guess:
// written as <out>/labels.json next to the labels.
//
// Two formats. bevforge-labels-v1 is the paper's camera label (the `pon`
// preset with its shipped layer set): grid + classes, its bytes unchanged
// since the first release. bevforge-labels-v2 is any other view or layer set:
// the view (frame, extent, resolution, index order), the layers with their
// sources, and the encoding.
struct LabelSetDescription {
  std::string dataset;          // "nuscenes" | "argoverse"
  std::string dataset_version;  // "v1.0-trainval", "argoverse-1.1"
  std::string semantics;        // "bevforge" | "roddick" | "bevfusion"
  std::string tool_version;
  std::string layout;           // how label paths are formed
  GridSpec grid;                // v1: the camera grid
  LayerSet layers;
  std::vector<std::string> cameras;
  std::vector<std::string> options;  // "key=value" of every option that changes the labels
  // v2 only (absent = v1):
  struct View {
    std::string preset;         // "lss", "custom", ...
    geom::ViewFrame frame = geom::ViewFrame::kEgo;
    geom::GroundGrid ground;    // ego/lidar frames
    GridSpec camera_grid;       // camera frame
  };
  std::optional<View> view;

  bool is_v2() const { return view.has_value(); }
  LabelEncoding encoding() const { return is_v2() ? EncodingFor(layers.num_layers()) : LabelEncoding::kPng16; }
};

std::string LabelSetJson(const LabelSetDescription& description);
void WriteLabelSetJson(const std::filesystem::path& path, const LabelSetDescription& description);

}  // namespace bev::records
