#include "records/labels_json.h"

#include <nlohmann/json.hpp>

#include "core/files.h"

namespace bev::records {

std::string LabelSetJson(const LabelSetDescription& d) {
  nlohmann::ordered_json j;
  j["format"] = "bevforge-labels-v1";
  j["dataset"] = d.dataset;
  j["dataset_version"] = d.dataset_version;
  j["semantics"] = d.semantics;
  j["tool"] = "bevforge";
  j["tool_version"] = d.tool_version;
  j["layout"] = d.layout;
  j["encoding"] = "16-bit greyscale PNG, value = sum of 2^bit over set layers";
  j["grid"] = {{"frame", "camera: x right, z forward (depth), metres"},
               {"x_min_m", d.grid.x_min_m},
               {"x_max_m", d.grid.x_max_m()},
               {"z_min_m", d.grid.z_min_m},
               {"z_max_m", d.grid.z_max_m()},
               {"resolution_m", d.grid.resolution_m},
               {"rows", d.grid.rows},
               {"cols", d.grid.cols},
               {"row_0", "nearest depth (z_min)"},
               {"col_0", "leftmost (x_min)"}};
  nlohmann::ordered_json classes = nlohmann::ordered_json::array();
  for (int i = 0; i < d.classes.num_classes(); ++i)
    classes.push_back({{"name", std::string(d.classes.names[i])}, {"bit", i}});
  j["classes"] = classes;
  j["invalid_bit"] = d.classes.invalid_bit();
  j["cameras"] = d.cameras;
  j["options"] = d.options;
  return j.dump(2) + "\n";
}

void WriteLabelSetJson(const std::filesystem::path& path, const LabelSetDescription& description) {
  WriteFileAtomic(path, LabelSetJson(description));
}

}  // namespace bev::records
