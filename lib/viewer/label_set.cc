#include "viewer/label_set.h"

#include <algorithm>

#include "core/files.h"
#include "core/input_error.h"
#include "records/label_npy.h"
#include "records/label_png.h"
#include "records/label_reader.h"

namespace bev::viewer {

std::string_view LabelFrameName(LabelFrame frame) {
  switch (frame) {
    case LabelFrame::kCamera: return "camera";
    case LabelFrame::kEgo: return "ego";
    case LabelFrame::kLidar: return "lidar";
  }
  return "?";
}

LabelSetInfo ParseLabelSetJson(std::string_view json_text, const std::filesystem::path& source) {
  const records::LabelSetSpec spec = records::ParseLabelSetSpec(json_text, source);
  LabelSetInfo info;
  info.format_version = spec.format_version;
  info.dataset = spec.dataset;
  info.dataset_version = spec.dataset_version;
  info.frame = spec.frame == "ego" ? LabelFrame::kEgo : spec.frame == "lidar" ? LabelFrame::kLidar : LabelFrame::kCamera;
  // Columns are the GridSpec's x axis (camera x, or the view's y), rows its
  // z axis (depth, or the view's x), as geom::GroundGrid::AsGridSpec.
  info.grid = GridSpec{spec.col_min_m, spec.row_min_m, spec.resolution_m, spec.rows, spec.cols};
  info.file_kind = spec.file_kind;
  info.dtype = spec.dtype();
  info.class_names = spec.layer_names;
  info.object_layer = spec.object_layer;
  info.cameras = spec.cameras;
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
