#include "records/label_reader.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <nlohmann/json.hpp>

#include "core/files.h"
#include "core/input_error.h"
#include "core/npy.h"
#include "imageio/png.h"
#include "records/json_integer.h"
#include "records/shard_manifest.h"

namespace bev::records {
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
  // Not get<int>(): a double such as 1e300 would be undefined, 2^32 + 196 wrap to 196.
  const std::optional<int> value = internal::JsonInteger<int>(Require(object, field, source, record));
  if (!value) throw InputError(source, record, field, "expected an integer in range");
  return *value;
}

std::string RequireString(const json& object, const char* field,
                          const std::filesystem::path& source, const std::string& record) {
  const json& value = Require(object, field, source, record);
  if (!value.is_string()) throw InputError(source, record, field, "expected a string");
  return value.get<std::string>();
}

std::string OptionalString(const json& object, const char* field,
                           const std::filesystem::path& source, const std::string& record) {
  return object.contains(field) ? RequireString(object, field, source, record) : "";
}

// The layer list of either format: "classes" (v1) or "layers" (v2), each
// {name, bit} with bits 0..n-1 in order.
void ParseLayers(const json& root, const char* field, const std::filesystem::path& source,
                 LabelSetSpec* spec) {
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
    spec->layer_names.push_back(name);
    if (spec->format_version == 2) {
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
      spec->object_layer.push_back(boxes && !other);
    }
  }
}

void CheckSide(int cells, const char* field, const std::filesystem::path& source,
               const std::string& record) {
  // 4096 cells a side is far beyond any BEV grid (generate refuses more
  // without --force-grid); the bound keeps readers and figures sane.
  if (cells <= 0 || cells > 4096) throw InputError(source, record, field, "must be in 1..4096");
}

void ParseV1Grid(const json& root, const std::filesystem::path& source, LabelSetSpec* spec) {
  const json& grid = Require(root, "grid", source, "labels");
  if (!grid.is_object()) throw InputError(source, "labels", "grid", "expected an object");
  // Rows run along depth z, columns along camera x.
  spec->frame = "camera";
  spec->col_min_m = RequireNumber(grid, "x_min_m", source, "grid");
  spec->row_min_m = RequireNumber(grid, "z_min_m", source, "grid");
  spec->resolution_m = RequireNumber(grid, "resolution_m", source, "grid");
  spec->rows = RequireInt(grid, "rows", source, "grid");
  spec->cols = RequireInt(grid, "cols", source, "grid");
  if (!(spec->resolution_m > 0)) throw InputError(source, "grid", "resolution_m", "must be positive");
  CheckSide(spec->rows, "rows", source, "grid");
  CheckSide(spec->cols, "cols", source, "grid");
  spec->file_kind = LabelFileKind::kPng16;
  spec->word_bytes = 2;
}

void ParseV2View(const json& root, const std::filesystem::path& source, LabelSetSpec* spec) {
  const json& view = Require(root, "view", source, "labels");
  if (!view.is_object()) throw InputError(source, "labels", "view", "expected an object");
  spec->frame = RequireString(view, "frame", source, "view");
  if (spec->frame != "ego" && spec->frame != "lidar" && spec->frame != "camera")
    throw InputError(source, "view", "frame", "'" + spec->frame + "' is not ego, lidar or camera");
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
  // Row = i along x, col = j along y.
  spec->row_min_m = x_min;
  spec->col_min_m = y_min;
  spec->resolution_m = resolution;
  spec->rows = nx;
  spec->cols = ny;

  const json& encoding = Require(root, "encoding", source, "labels");
  if (!encoding.is_object()) throw InputError(source, "labels", "encoding", "expected an object");
  const std::string kind = RequireString(encoding, "kind", source, "encoding");
  const std::string dtype = encoding.contains("dtype") || kind != "png16"
                                ? RequireString(encoding, "dtype", source, "encoding")
                                : "uint16";
  if (kind == "png16") {
    spec->file_kind = LabelFileKind::kPng16;
    if (dtype != "uint16")
      throw InputError(source, "encoding", "dtype", "png16 labels are uint16, not " + dtype);
    spec->word_bytes = 2;
  } else if (kind == "npy") {
    spec->file_kind = LabelFileKind::kNpy;
    if (dtype == "uint16") spec->word_bytes = 2;
    else if (dtype == "uint32") spec->word_bytes = 4;
    else if (dtype == "uint64") spec->word_bytes = 8;
    else throw InputError(source, "encoding", "dtype", "'" + dtype + "' is not uint16, uint32 or uint64");
  } else {
    throw InputError(source, "encoding", "kind", "'" + kind + "' is not png16 or npy");
  }
  if (spec->invalid_bit >= spec->word_bytes * 8)
    throw InputError(source, "encoding", "dtype",
                     spec->dtype() + " cannot hold " + std::to_string(spec->num_layers()) +
                         " layers and INVALID");
}

}  // namespace

LabelSetSpec ParseLabelSetSpec(std::string_view json_text, const std::filesystem::path& source) {
  const json root = json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (root.is_discarded()) throw InputError(source, "not valid JSON");
  if (!root.is_object()) throw InputError(source, "expected a JSON object");
  LabelSetSpec spec;
  // Hand-written v1 files may lack "format"; they are read as v1.
  if (root.contains("format")) {
    const std::string format = RequireString(root, "format", source, "labels");
    if (format == "bevforge-labels-v2") spec.format_version = 2;
    else if (format != "bevforge-labels-v1")
      throw InputError(source, "labels", "format",
                       "unknown format '" + format + "': this reader takes bevforge-labels-v1 and -v2");
  }
  spec.dataset = OptionalString(root, "dataset", source, "labels");
  spec.dataset_version = OptionalString(root, "dataset_version", source, "labels");
  spec.semantics = OptionalString(root, "semantics", source, "labels");
  if (const auto cameras = root.find("cameras"); cameras != root.end() && cameras->is_array())
    for (const json& camera : *cameras)
      if (camera.is_string()) spec.cameras.push_back(camera.get<std::string>());
  if (spec.format_version == 1) {
    ParseV1Grid(root, source, &spec);
    ParseLayers(root, "classes", source, &spec);
  } else {
    ParseLayers(root, "layers", source, &spec);
  }
  spec.invalid_bit = RequireInt(root, "invalid_bit", source, "labels");
  if (spec.invalid_bit != spec.num_layers())
    throw InputError(source, "labels", "invalid_bit",
                     "expected " + std::to_string(spec.num_layers()) + " (after the last class)");
  if (spec.format_version == 1) {
    if (spec.invalid_bit > 15)
      throw InputError(source, "labels", "invalid_bit", "does not fit a 16-bit label");
  } else {
    ParseV2View(root, source, &spec);
  }
  return spec;
}

LabelSetSpec ReadLabelSetSpec(const std::filesystem::path& labels_json) {
  return ParseLabelSetSpec(ReadFileText(labels_json), labels_json);
}

std::string LabelKeyOfPath(const std::filesystem::path& relative_path) {
  std::vector<std::string> parts;
  for (const auto& part : relative_path) parts.push_back(part.string());
  const std::string stem = relative_path.stem().string();
  if (stem.empty() || stem.find('.') != std::string::npos) return "";
  if (parts.size() == 1) return stem;
  if (parts.size() == 4) return parts[1] + "_" + stem;  // <split>/<log>/<camera>/<camera>_<ts>
  return "";
}

LabelListing ListLabels(const std::filesystem::path& dir, const LabelSetSpec& spec) {
  LabelListing listing;
  const std::filesystem::path manifest_path = dir / "shards" / "manifest.json";
  if (std::filesystem::exists(manifest_path)) {
    listing.from_shards = true;
    const ShardManifest manifest = ReadShardManifest(manifest_path);
    std::map<std::size_t, std::string> group_names;
    for (const ManifestGroup& g : manifest.groups) group_names[g.index] = g.name;
    for (const ManifestSample& s : manifest.samples) {
      if (s.shard >= manifest.shards.size())
        throw InputError(manifest_path, s.key, "shard", "no such shard");
      const auto group = group_names.find(s.group_index);
      listing.labels.push_back({s.key, dir / "shards" / manifest.shards[s.shard].url,
                                group == group_names.end() ? "" : group->second});
    }
  } else {
    const std::string extension = "." + spec.file_extension();
    for (auto it = std::filesystem::recursive_directory_iterator(dir);
         it != std::filesystem::recursive_directory_iterator(); ++it) {
      const std::string name = it->path().filename().string();
      if (it->is_directory() && (name.starts_with(".") || name == "shards")) {
        it.disable_recursion_pending();
        continue;
      }
      if (!it->is_regular_file() || it->path().extension() != extension || IsAtomicTempName(it->path()))
        continue;
      const std::string key = LabelKeyOfPath(std::filesystem::relative(it->path(), dir));
      if (!key.empty()) listing.labels.push_back({key, it->path(), ""});
    }
  }
  std::sort(listing.labels.begin(), listing.labels.end(),
            [](const LabelLocation& a, const LabelLocation& b) { return a.key < b.key; });
  for (std::size_t i = 1; i < listing.labels.size(); ++i)
    if (listing.labels[i].key == listing.labels[i - 1].key)
      throw InputError(listing.labels[i].file, listing.labels[i].key, "key",
                       "two labels have this key (also " + listing.labels[i - 1].file.string() + ")");
  return listing;
}

void DecodeLabel(std::span<const std::uint8_t> bytes, const LabelSetSpec& spec,
                 const std::string& source, std::vector<std::uint64_t>* cells) {
  const std::size_t count = spec.num_cells();
  cells->resize(count);
  if (bytes.size() >= 8 && bytes[0] == 0x89 && bytes[1] == 'P') {
    const imageio::Image image = imageio::DecodePng(bytes, source);
    if (image.channels != 1 || image.bit_depth != 16 || image.width != spec.cols ||
        image.height != spec.rows)
      throw InputError(source, "label", "png",
                       "expected a 16-bit single-channel PNG of " + std::to_string(spec.cols) + "x" +
                           std::to_string(spec.rows) + ", got " + std::to_string(image.bit_depth) +
                           "-bit, " + std::to_string(image.channels) + " channel(s), " +
                           std::to_string(image.width) + "x" + std::to_string(image.height));
    for (std::size_t i = 0; i < count; ++i) (*cells)[i] = image.samples[i];
  } else {
    const NpyHeader npy = ParseNpyHeader(bytes, source);
    const std::size_t item_bytes = static_cast<std::size_t>(npy.dtype.item_size);
    if (npy.dtype.kind != 'u' || (item_bytes != 2 && item_bytes != 4 && item_bytes != 8))
      throw InputError(source, "label", "dtype", "expected <u2, <u4 or <u8, got " + npy.dtype.descr);
    if (npy.fortran_order)
      throw InputError(source, "npy header", "fortran_order", "only C order is supported");
    if (bytes.size() - npy.header_bytes != npy.num_items() * item_bytes)
      throw InputError(source, "npy header", "shape",
                       "data size " + std::to_string(bytes.size() - npy.header_bytes) +
                           " bytes does not match the shape");
    if (npy.shape.size() != 2 || npy.shape[0] != static_cast<std::size_t>(spec.rows) ||
        npy.shape[1] != static_cast<std::size_t>(spec.cols))
      throw InputError(source, "label", "shape",
                       "expected (" + std::to_string(spec.rows) + ", " + std::to_string(spec.cols) + ")");
    const std::uint8_t* data = bytes.data() + npy.header_bytes;
    for (std::size_t i = 0; i < count; ++i) {
      std::uint64_t word = 0;
      for (std::size_t b = 0; b < item_bytes; ++b)
        word |= static_cast<std::uint64_t>(data[i * item_bytes + b]) << (8 * b);
      (*cells)[i] = word;
    }
  }
  const int top_bit = spec.invalid_bit;
  const std::uint64_t allowed = top_bit >= 63 ? ~0ull : (2ull << top_bit) - 1;
  for (std::size_t i = 0; i < count; ++i)
    if ((*cells)[i] & ~allowed)
      throw InputError(source, "cell " + std::to_string(i), "value",
                       "bit set above INVALID (bit " + std::to_string(top_bit) + ")");
}

}  // namespace bev::records
