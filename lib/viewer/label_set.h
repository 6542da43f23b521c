#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "core/grid.h"

namespace bev::viewer {

// What a viewer needs from <out>/labels.json (records/labels_json.h writes it):
// the grid, the class names in bit order, and the INVALID bit.
struct LabelSetInfo {
  std::string dataset;          // "nuscenes" | "argoverse" | anything else
  std::string dataset_version;  // "v1.0-mini", ...
  GridSpec grid;
  std::vector<std::string> class_names;  // index == bit
  int num_classes() const { return static_cast<int>(class_names.size()); }
  int invalid_bit() const { return num_classes(); }
};

// Parses labels.json text. Throws InputError naming `source`, the record and
// the field when a field is missing or wrong: classes must carry bits 0..n-1 in
// order, invalid_bit must be n, and n + 1 bits must fit 16.
LabelSetInfo ParseLabelSetJson(std::string_view json_text, const std::filesystem::path& source);
LabelSetInfo ReadLabelSetJson(const std::filesystem::path& path);

// The labels.json that describes `label_png`: the first one found in its folder
// or a parent (nuScenes labels sit next to it, Argoverse labels 3 folders
// below). Throws InputError naming the PNG when there is none.
std::filesystem::path FindLabelSetJson(const std::filesystem::path& label_png);

// Reads one label PNG of `info.grid`; throws InputError naming the file when it
// is not a 16-bit single-channel PNG of the grid's size, is truncated, or has a
// bit set above INVALID (a foreign image that happens to be 16-bit).
LabelBits ReadLabel(const std::filesystem::path& label_png, const LabelSetInfo& info);

// Every label PNG under `out_dir` (recursively, temp files skipped), as paths
// relative to `out_dir` in byte order of their generic form: the "sorted by
// name" order of `view --grid N`.
std::vector<std::filesystem::path> ListLabelPngs(const std::filesystem::path& out_dir);

}  // namespace bev::viewer
