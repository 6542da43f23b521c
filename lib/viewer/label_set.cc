#include "viewer/label_set.h"

#include <algorithm>
#include <nlohmann/json.hpp>

#include "core/files.h"
#include "core/input_error.h"
#include "records/label_png.h"

namespace bev::viewer {
namespace {

using nlohmann::json;

const json& Require(const json& object, const char* field, const std::filesystem::path& source,
                    const std::string& record) {
  const auto it = object.find(field);
  if (it == object.end()) throw InputError(source, record, field, "missing");
  return *it;
}

double RequireNumber(const json& object, const char* field, const std::filesystem::path& source,
                     const std::string& record) {
  const json& value = Require(object, field, source, record);
  if (!value.is_number()) throw InputError(source, record, field, "expected a number");
  return value.get<double>();
}

int RequireInt(const json& object, const char* field, const std::filesystem::path& source,
               const std::string& record) {
  const json& value = Require(object, field, source, record);
  if (!value.is_number_integer()) throw InputError(source, record, field, "expected an integer");
  return value.get<int>();
}

std::string RequireString(const json& object, const char* field,
                          const std::filesystem::path& source, const std::string& record) {
  const json& value = Require(object, field, source, record);
  if (!value.is_string()) throw InputError(source, record, field, "expected a string");
  return value.get<std::string>();
}

}  // namespace

LabelSetInfo ParseLabelSetJson(std::string_view json_text, const std::filesystem::path& source) {
  const json root = json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (root.is_discarded()) throw InputError(source, "not valid JSON");
  if (!root.is_object()) throw InputError(source, "expected a JSON object");
  LabelSetInfo info;
  info.dataset = RequireString(root, "dataset", source, "labels");
  // Older or hand-written files may lack the version; only the nuScenes camera
  // lookup needs it, and it says so there.
  if (root.contains("dataset_version"))
    info.dataset_version = RequireString(root, "dataset_version", source, "labels");

  const json& grid = Require(root, "grid", source, "labels");
  if (!grid.is_object()) throw InputError(source, "labels", "grid", "expected an object");
  info.grid.x_min_m = RequireNumber(grid, "x_min_m", source, "grid");
  info.grid.z_min_m = RequireNumber(grid, "z_min_m", source, "grid");
  info.grid.resolution_m = RequireNumber(grid, "resolution_m", source, "grid");
  info.grid.rows = RequireInt(grid, "rows", source, "grid");
  info.grid.cols = RequireInt(grid, "cols", source, "grid");
  if (!(info.grid.resolution_m > 0))
    throw InputError(source, "grid", "resolution_m", "must be positive");
  // 4096 cells a side is far beyond any BEV grid; the bound keeps figures sane.
  if (info.grid.rows <= 0 || info.grid.rows > 4096)
    throw InputError(source, "grid", "rows", "must be in 1..4096");
  if (info.grid.cols <= 0 || info.grid.cols > 4096)
    throw InputError(source, "grid", "cols", "must be in 1..4096");

  const json& classes = Require(root, "classes", source, "labels");
  if (!classes.is_array() || classes.empty())
    throw InputError(source, "labels", "classes", "expected a non-empty array");
  for (std::size_t i = 0; i < classes.size(); ++i) {
    const std::string record = "classes[" + std::to_string(i) + "]";
    if (!classes[i].is_object()) throw InputError(source, record, "", "expected an object");
    const std::string name = RequireString(classes[i], "name", source, record);
    const int bit = RequireInt(classes[i], "bit", source, record);
    if (bit != static_cast<int>(i))
      throw InputError(source, record, "bit",
                       "expected " + std::to_string(i) + " (classes in bit order), found " +
                           std::to_string(bit));
    info.class_names.push_back(name);
  }
  const int invalid_bit = RequireInt(root, "invalid_bit", source, "labels");
  if (invalid_bit != info.num_classes())
    throw InputError(source, "labels", "invalid_bit",
                     "expected " + std::to_string(info.num_classes()) + " (after the last class)");
  if (invalid_bit > 15)
    throw InputError(source, "labels", "invalid_bit", "does not fit a 16-bit label");
  return info;
}

LabelSetInfo ReadLabelSetJson(const std::filesystem::path& path) {
  return ParseLabelSetJson(ReadFileText(path), path);
}

std::filesystem::path FindLabelSetJson(const std::filesystem::path& label_png) {
  std::filesystem::path dir = std::filesystem::absolute(label_png).parent_path();
  while (true) {
    const std::filesystem::path candidate = dir / "labels.json";
    std::error_code error;
    if (std::filesystem::is_regular_file(candidate, error)) return candidate;
    if (dir == dir.root_path() || dir.empty()) break;
    dir = dir.parent_path();
  }
  throw InputError(label_png, "no labels.json in its folder or any parent folder");
}

LabelBits ReadLabel(const std::filesystem::path& label_png, const LabelSetInfo& info) {
  LabelBits label = records::ReadLabelPng(label_png, info.grid);
  const std::uint32_t allowed = (1u << (info.invalid_bit() + 1)) - 1;
  for (int row = 0; row < info.grid.rows; ++row) {
    const std::uint16_t* values = label.row_data(row);
    for (int col = 0; col < info.grid.cols; ++col) {
      if ((values[col] & ~allowed) != 0)
        throw InputError(label_png, "row " + std::to_string(row) + " col " + std::to_string(col),
                         "value",
                         std::to_string(values[col]) + " sets a bit above INVALID (bit " +
                             std::to_string(info.invalid_bit()) + "): not a " + info.dataset +
                             " label");
    }
  }
  return label;
}

std::vector<std::filesystem::path> ListLabelPngs(const std::filesystem::path& out_dir) {
  if (!std::filesystem::is_directory(out_dir)) throw InputError(out_dir, "not a directory");
  std::vector<std::filesystem::path> labels;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(out_dir)) {
    if (!entry.is_regular_file() || entry.path().extension() != ".png") continue;
    if (IsAtomicTempName(entry.path())) continue;
    labels.push_back(entry.path().lexically_relative(out_dir));
  }
  // Directory iteration order is unspecified; sort for a deterministic list.
  std::sort(labels.begin(), labels.end(), [](const auto& a, const auto& b) {
    return a.generic_string() < b.generic_string();
  });
  return labels;
}

}  // namespace bev::viewer
