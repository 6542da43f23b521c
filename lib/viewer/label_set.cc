#include "viewer/label_set.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "core/files.h"
#include "core/input_error.h"
#include "records/label_npy.h"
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

// The layer list of either format: "classes" (v1) or "layers" (v2), each
// {name, bit} with bits 0..n-1 in order.
void ParseLayers(const json& root, const char* field, const std::filesystem::path& source,
                 LabelSetInfo* info) {
  const json& layers = Require(root, field, source, "labels");
  if (!layers.is_array() || layers.empty())
    throw InputError(source, "labels", field, "expected a non-empty array");
  for (std::size_t i = 0; i < layers.size(); ++i) {
    const std::string record = std::string(field) + "[" + std::to_string(i) + "]";
    if (!layers[i].is_object()) throw InputError(source, record, "", "expected an object");
    const std::string name = RequireString(layers[i], "name", source, record);
    const int bit = RequireInt(layers[i], "bit", source, record);
    if (bit != static_cast<int>(i))
      throw InputError(source, record, "bit",
                       "expected " + std::to_string(i) + " (" + field + " in bit order), found " +
                           std::to_string(bit));
    info->class_names.push_back(name);
    if (info->format_version == 2) {
      // An object layer has box sources and nothing else.
      bool boxes = false;
      bool other = false;
      if (const auto sources = layers[i].find("sources");
          sources != layers[i].end() && sources->is_object()) {
        for (const auto& [kind, list] : sources->items()) {
          const bool some = list.is_array() && !list.empty();
          if (kind == "boxes") boxes = boxes || some;
          else other = other || some;
        }
      }
      info->object_layer.push_back(boxes && !other);
    }
  }
}

void CheckSide(int cells, const char* field, const std::filesystem::path& source,
               const std::string& record) {
  // 4096 cells a side is far beyond any BEV grid; the bound keeps figures sane.
  if (cells <= 0 || cells > 4096) throw InputError(source, record, field, "must be in 1..4096");
}

void ParseV1Grid(const json& root, const std::filesystem::path& source, LabelSetInfo* info) {
  const json& grid = Require(root, "grid", source, "labels");
  if (!grid.is_object()) throw InputError(source, "labels", "grid", "expected an object");
  info->grid.x_min_m = RequireNumber(grid, "x_min_m", source, "grid");
  info->grid.z_min_m = RequireNumber(grid, "z_min_m", source, "grid");
  info->grid.resolution_m = RequireNumber(grid, "resolution_m", source, "grid");
  info->grid.rows = RequireInt(grid, "rows", source, "grid");
  info->grid.cols = RequireInt(grid, "cols", source, "grid");
  if (!(info->grid.resolution_m > 0))
    throw InputError(source, "grid", "resolution_m", "must be positive");
  CheckSide(info->grid.rows, "rows", source, "grid");
  CheckSide(info->grid.cols, "cols", source, "grid");
}

void ParseV2View(const json& root, const std::filesystem::path& source, LabelSetInfo* info) {
  const json& view = Require(root, "view", source, "labels");
  if (!view.is_object()) throw InputError(source, "labels", "view", "expected an object");
  const std::string frame = RequireString(view, "frame", source, "view");
  if (frame == "ego") info->frame = LabelFrame::kEgo;
  else if (frame == "lidar") info->frame = LabelFrame::kLidar;
  else if (frame == "camera") info->frame = LabelFrame::kCamera;
  else throw InputError(source, "view", "frame", "'" + frame + "' is not ego, lidar or camera");
  const double x_min = RequireNumber(view, "x_min_m", source, "view");
  const double x_max = RequireNumber(view, "x_max_m", source, "view");
  const double y_min = RequireNumber(view, "y_min_m", source, "view");
  const double y_max = RequireNumber(view, "y_max_m", source, "view");
  const double resolution = RequireNumber(view, "resolution_m", source, "view");
  const int nx = RequireInt(view, "nx", source, "view");
  const int ny = RequireInt(view, "ny", source, "view");
  if (!(resolution > 0)) throw InputError(source, "view", "resolution_m", "must be positive");
  CheckSide(nx, "nx", source, "view");
  CheckSide(ny, "ny", source, "view");
  // nx cells of resolution_m must span [x_min, x_max) (to a micrometre).
  if (std::abs(x_min + nx * resolution - x_max) > 1e-6)
    throw InputError(source, "view", "nx",
                     std::to_string(nx) + " cells of " + std::to_string(resolution) +
                         " m do not span x_min_m..x_max_m");
  if (std::abs(y_min + ny * resolution - y_max) > 1e-6)
    throw InputError(source, "view", "ny",
                     std::to_string(ny) + " cells of " + std::to_string(resolution) +
                         " m do not span y_min_m..y_max_m");
  // Row = i along x, col = j along y (as geom::GroundGrid::AsGridSpec; for
  // frame camera x is the depth and y the camera's x, the v1 layout).
  info->grid = GridSpec{y_min, x_min, resolution, nx, ny};

  const json& encoding = Require(root, "encoding", source, "labels");
  if (!encoding.is_object()) throw InputError(source, "labels", "encoding", "expected an object");
  const std::string kind = RequireString(encoding, "kind", source, "encoding");
  info->dtype = RequireString(encoding, "dtype", source, "encoding");
  int bits = 0;
  if (kind == "png16") {
    info->file_kind = LabelFileKind::kPng16;
    if (info->dtype != "uint16")
      throw InputError(source, "encoding", "dtype", "png16 labels are uint16, not " + info->dtype);
    bits = 16;
  } else if (kind == "npy") {
    info->file_kind = LabelFileKind::kNpy;
    if (info->dtype == "uint32") bits = 32;
    else if (info->dtype == "uint64") bits = 64;
    else throw InputError(source, "encoding", "dtype", "'" + info->dtype + "' is not uint32 or uint64");
  } else {
    throw InputError(source, "encoding", "kind", "'" + kind + "' is not png16 or npy");
  }
  if (info->invalid_bit() >= bits)
    throw InputError(source, "encoding", "dtype",
                     info->dtype + " cannot hold " + std::to_string(info->num_classes()) +
                         " layers and INVALID");
}

}  // namespace

std::string_view LabelFrameName(LabelFrame frame) {
  switch (frame) {
    case LabelFrame::kCamera: return "camera";
    case LabelFrame::kEgo: return "ego";
    case LabelFrame::kLidar: return "lidar";
  }
  return "?";
}

LabelSetInfo ParseLabelSetJson(std::string_view json_text, const std::filesystem::path& source) {
  const json root = json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (root.is_discarded()) throw InputError(source, "not valid JSON");
  if (!root.is_object()) throw InputError(source, "expected a JSON object");
  LabelSetInfo info;
  // Hand-written v1 files may lack "format"; they are read as v1.
  if (root.contains("format")) {
    const std::string format = RequireString(root, "format", source, "labels");
    if (format == "bevforge-labels-v2") info.format_version = 2;
    else if (format != "bevforge-labels-v1")
      throw InputError(source, "labels", "format",
                       "'" + format + "': this viewer reads bevforge-labels-v1 and -v2");
  }
  info.dataset = RequireString(root, "dataset", source, "labels");
  // Older or hand-written files may lack the version; only the nuScenes camera
  // lookup needs it, and it says so there.
  if (root.contains("dataset_version"))
    info.dataset_version = RequireString(root, "dataset_version", source, "labels");
  if (const auto cameras = root.find("cameras"); cameras != root.end() && cameras->is_array())
    for (const json& camera : *cameras)
      if (camera.is_string()) info.cameras.push_back(camera.get<std::string>());

  if (info.format_version == 1) {
    ParseV1Grid(root, source, &info);
    ParseLayers(root, "classes", source, &info);
  } else {
    ParseLayers(root, "layers", source, &info);
  }
  const int invalid_bit = RequireInt(root, "invalid_bit", source, "labels");
  if (invalid_bit != info.num_classes())
    throw InputError(source, "labels", "invalid_bit",
                     "expected " + std::to_string(info.num_classes()) + " (after the last class)");
  if (info.format_version == 1) {
    if (invalid_bit > 15)
      throw InputError(source, "labels", "invalid_bit", "does not fit a 16-bit label");
  } else {
    if (invalid_bit > kMaxLayers)
      throw InputError(source, "labels", "invalid_bit", "does not fit a 64-bit label");
    ParseV2View(root, source, &info);
  }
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

Label WidenLabel(const LabelBits& label) {
  Label wide(label.spec());
  std::copy_n(label.data(), label.size(), wide.data());
  return wide;
}

Label ReadLabel(const std::filesystem::path& label_file, const LabelSetInfo& info) {
  if (label_file.extension() != info.extension())
    throw InputError(label_file, std::string("labels.json says the labels are ") +
                                     (info.file_kind == LabelFileKind::kNpy ? "npy" : "png16") +
                                     " files (" + info.extension() + ")");
  if (info.file_kind == LabelFileKind::kNpy)
    return records::DecodeLabelNpy(ReadFileBytes(label_file), info.grid, info.invalid_bit(),
                                   label_file);
  Label label = WidenLabel(records::ReadLabelPng(label_file, info.grid));
  const std::uint64_t allowed = (std::uint64_t{1} << (info.invalid_bit() + 1)) - 1;
  for (int row = 0; row < info.grid.rows; ++row) {
    const std::uint64_t* values = label.row_data(row);
    for (int col = 0; col < info.grid.cols; ++col) {
      if ((values[col] & ~allowed) != 0)
        throw InputError(label_file, "row " + std::to_string(row) + " col " + std::to_string(col),
                         "value",
                         std::to_string(values[col]) + " sets a bit above INVALID (bit " +
                             std::to_string(info.invalid_bit()) + "): not a " + info.dataset +
                             " label");
    }
  }
  return label;
}

std::vector<std::filesystem::path> ListLabelFiles(const std::filesystem::path& out_dir,
                                                  std::string_view extension) {
  if (!std::filesystem::is_directory(out_dir)) throw InputError(out_dir, "not a directory");
  std::vector<std::filesystem::path> labels;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(out_dir)) {
    if (!entry.is_regular_file() || entry.path().extension() != extension) continue;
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
