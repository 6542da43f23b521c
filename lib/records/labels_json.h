#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "core/class_list.h"
#include "core/grid_spec.h"

namespace bev::records {

// What produced a label directory, so a trainer never has to guess:
// written as <out>/labels.json next to the PNGs.
struct LabelSetDescription {
  std::string dataset;          // "nuscenes" | "argoverse"
  std::string dataset_version;  // "v1.0-trainval", "argoverse-1.1"
  std::string semantics;        // "bevforge" | "roddick"
  std::string tool_version;
  std::string layout;           // how PNG paths are formed
  GridSpec grid;
  ClassList classes;
  std::vector<std::string> cameras;
  std::vector<std::string> options;  // "key=value" of every option that changes the labels
};

std::string LabelSetJson(const LabelSetDescription& description);
void WriteLabelSetJson(const std::filesystem::path& path, const LabelSetDescription& description);

}  // namespace bev::records
