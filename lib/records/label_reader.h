#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace bev::records {

// What a reader needs from <out>/labels.json, for both formats
// (LABEL-FORMAT-V2.md): "bevforge-labels-v1" (camera grid, 16-bit PNG) and
// "bevforge-labels-v2" (a view of any frame, png16 or npy words).
//
// A label is a [rows, cols] array in C order. v1: rows = grid.rows (depth z,
// row 0 nearest the camera), cols = grid.cols (camera x). v2: rows = view.nx
// (i along x), cols = view.ny (j along y). Either way cell (r, c) has its
// centre at (row_min_m + (r + .5) * resolution_m, col_min_m + (c + .5) *
// resolution_m) in the label's plane, whose origin is the camera (v1, v2
// "camera") or the ego / LiDAR origin (v2 "ego" / "lidar").
enum class LabelFileKind { kPng16, kNpy };

struct LabelSetSpec {
  int format_version = 1;      // 1 or 2
  std::string dataset;         // "nuscenes" | "argoverse" | ""
  std::string dataset_version;  // "v1.0-mini", ... | ""
  std::string semantics;       // "bevforge" | "roddick" | "bevfusion" | ""
  std::string frame;           // "camera" | "ego" | "lidar"
  int rows = 0;
  int cols = 0;
  double row_min_m = 0;
  double col_min_m = 0;
  double resolution_m = 0;
  std::vector<std::string> layer_names;  // index == bit
  int invalid_bit = 0;                   // == layer_names.size()
  LabelFileKind file_kind = LabelFileKind::kPng16;
  int word_bytes = 2;  // 2 (png16), 4 or 8 (npy <u4 / <u8)
  // v2: per layer, true when it is drawn from boxes only (objects), which a
  // figure draws over map and raster layers. v1: empty.
  std::vector<bool> object_layer;
  std::vector<std::string> cameras;  // "cameras", as written

  int num_layers() const { return static_cast<int>(layer_names.size()); }
  std::size_t num_cells() const { return static_cast<std::size_t>(rows) * cols; }
  // "png" or "npy": the label file's extension, and the shard member suffix
  // after "labels.".
  std::string file_extension() const { return file_kind == LabelFileKind::kPng16 ? "png" : "npy"; }
  std::string dtype() const { return word_bytes == 2 ? "uint16" : word_bytes == 4 ? "uint32" : "uint64"; }
  double RowCentreM(int row) const { return row_min_m + (row + 0.5) * resolution_m; }
  double ColCentreM(int col) const { return col_min_m + (col + 0.5) * resolution_m; }
};

// Parses labels.json text: the one reader of it (eval, stats, the viewer).
// Throws InputError naming `source`, the record and the field when a field
// is missing or wrong: classes/layers must carry bits 0..n-1 in order,
// invalid_bit must be n; v1 (or no "format"): n + 1 bits must fit 16, sides
// 1..4096; v2: the view's nx, ny must match its extent and resolution, the
// encoding must hold n + 1 bits (png16, npy uint16 / uint32 / uint64).
// Another "format" (a newer major version) is refused by name.
LabelSetSpec ParseLabelSetSpec(std::string_view json_text, const std::filesystem::path& source);
LabelSetSpec ReadLabelSetSpec(const std::filesystem::path& labels_json);

// One label of an output: its key and where its bytes are.
struct LabelLocation {
  std::string key;
  std::filesystem::path file;  // the label file (PNG layout) or the shard tar
  std::string group;           // shards: the manifest's group (scene / log); else ""
};

// Every label of an output dir, sorted by key. From the shards when
// <dir>/shards/manifest.json exists (keys and groups from the manifest, in
// manifest order then sorted), else from the PNG layout: <dir>/<key>.<ext>, or
// Argoverse v1's <dir>/<split>/<log>/<camera>/<camera>_<ts>.png whose key is
// <log>_<camera>_<ts>; hidden folders, shards/ and temp files are skipped.
// Throws InputError naming a file on a key seen twice.
struct LabelListing {
  bool from_shards = false;
  std::vector<LabelLocation> labels;
};
LabelListing ListLabels(const std::filesystem::path& dir, const LabelSetSpec& spec);

// The key of a label file of the PNG layout, relative to the output dir
// ("abc.png" -> "abc"; "train/log1/ring_front/ring_front_5.png" ->
// "log1_ring_front_5"); empty when the path fits neither layout.
std::string LabelKeyOfPath(const std::filesystem::path& relative_path);

// Decodes one label file's bytes into one word per cell (C order), bit k =
// layer k, bit invalid_bit = INVALID. Throws InputError naming `source` when
// it is not a label of the spec: wrong PNG depth / channels / size, npy dtype
// or shape, or a bit set above INVALID.
void DecodeLabel(std::span<const std::uint8_t> bytes, const LabelSetSpec& spec,
                 const std::string& source, std::vector<std::uint64_t>* cells);

}  // namespace bev::records
