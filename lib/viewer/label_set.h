#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "core/grid.h"
#include "records/label_reader.h"

namespace bev::viewer {

// A label as the viewer holds it: one 64-bit word per cell (bit k = layer k,
// the bit after the last layer = INVALID), so 16-bit PNG labels and the .npy
// labels of larger layer sets (up to 63 layers) take the same code path.
using Label = Grid<std::uint64_t>;
inline constexpr int kMaxLayers = 63;

// The frame the label's plane lies in (views-and-layers.md, "Frames").
enum class LabelFrame {
  kCamera,  // v1 (and v2 frame "camera"): rows = camera depth z, cols = camera x (right)
  kEgo,     // v2: rows = i along ego x (forward), cols = j along ego y (left)
  kLidar,   // v2: rows = i along the LiDAR's x, cols = j along its y
};
std::string_view LabelFrameName(LabelFrame frame);  // "camera" | "ego" | "lidar"

using LabelFileKind = records::LabelFileKind;

// What a viewer needs from <out>/labels.json (records/labels_json.h writes it),
// for both formats: bevforge-labels-v1 (the paper's camera grid + classes) and
// bevforge-labels-v2 (a view, layers with their sources, an encoding).
struct LabelSetInfo {
  int format_version = 1;       // 1 | 2
  std::string dataset;          // "nuscenes" | "argoverse" | anything else
  std::string dataset_version;  // "v1.0-mini", ...
  LabelFrame frame = LabelFrame::kCamera;
  // The label's cells: row r, col c. v1: GridSpec as written. v2: row = i
  // (view x from x_min_m), col = j (view y from y_min_m); the GridSpec's x axis
  // (columns) is the view's y and its z axis (rows) the view's x, as
  // geom::GroundGrid::AsGridSpec.
  GridSpec grid;
  LabelFileKind file_kind = LabelFileKind::kPng16;
  std::string dtype = "uint16";  // "uint16" | "uint32" | "uint64"
  std::vector<std::string> class_names;  // index == bit
  // Per layer: true when it is drawn from boxes only (objects), which the
  // composite draws over map and raster layers. v1: empty (index order).
  std::vector<bool> object_layer;
  std::vector<std::string> cameras;  // labels.json "cameras", as written
  int num_classes() const { return static_cast<int>(class_names.size()); }
  int invalid_bit() const { return num_classes(); }
  bool ground_view() const { return frame != LabelFrame::kCamera; }
  // ".png" | ".npy"
  const char* extension() const { return file_kind == LabelFileKind::kNpy ? ".npy" : ".png"; }
};

// Parses labels.json text with records::ParseLabelSetSpec (the one reader;
// its errors name the file, record and field).
LabelSetInfo ParseLabelSetJson(std::string_view json_text, const std::filesystem::path& source);
LabelSetInfo ReadLabelSetJson(const std::filesystem::path& path);

// The labels.json that describes `label_file`: the first one found in its
// folder or a parent (nuScenes labels sit next to it, Argoverse labels 2 or 3
// folders below). Throws InputError naming the file when there is none.
std::filesystem::path FindLabelSetJson(const std::filesystem::path& label_file);

// Reads one label file of `info`: a 16-bit single-channel PNG of the grid's
// size (png16), or a C-order '<u4'/'<u8' .npy of shape (rows, cols) (npy).
// Throws InputError naming the file when it is the other kind, the wrong size,
// truncated, or has a bit set above INVALID (a foreign image).
Label ReadLabel(const std::filesystem::path& label_file, const LabelSetInfo& info);

// A 16-bit label widened to the viewer's 64-bit cells (same bits).
Label WidenLabel(const LabelBits& label);

// Every label file with `extension` (".png" | ".npy") under `out_dir`
// (recursively, temp files skipped), as paths relative to `out_dir` in byte
// order of their generic form: the "sorted by name" order of `view --grid N`.
std::vector<std::filesystem::path> ListLabelFiles(const std::filesystem::path& out_dir,
                                                  std::string_view extension);
inline std::vector<std::filesystem::path> ListLabelPngs(const std::filesystem::path& out_dir) {
  return ListLabelFiles(out_dir, ".png");
}

}  // namespace bev::viewer
