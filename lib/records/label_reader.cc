#include "records/label_reader.h"

#include <algorithm>
#include <cstring>
#include <map>
#include <nlohmann/json.hpp>

#include "core/files.h"
#include "core/input_error.h"
#include "core/npy.h"
#include "imageio/png.h"
#include "records/shard_manifest.h"

namespace bev::records {
namespace {

void ReadLayers(const nlohmann::json& list, const char* field, const std::filesystem::path& source,
                LabelSetSpec* spec) {
  for (std::size_t i = 0; i < list.size(); ++i) {
    if (list[i].at("bit").get<std::size_t>() != i)
      throw InputError(source, i, field, "layers must be listed in bit order 0, 1, ...");
    spec->layer_names.push_back(list[i].at("name").get<std::string>());
  }
}

LabelSetSpec ParseV1(const nlohmann::json& j, const std::filesystem::path& source) {
  LabelSetSpec spec;
  spec.format_version = 1;
  spec.frame = "camera";
  const nlohmann::json& grid = j.at("grid");
  // Rows run along depth z, columns along camera x.
  spec.row_min_m = grid.at("z_min_m").get<double>();
  spec.col_min_m = grid.at("x_min_m").get<double>();
  spec.resolution_m = grid.at("resolution_m").get<double>();
  spec.rows = grid.at("rows").get<int>();
  spec.cols = grid.at("cols").get<int>();
  ReadLayers(j.at("classes"), "classes", source, &spec);
  spec.file_kind = LabelFileKind::kPng16;
  spec.word_bytes = 2;
  return spec;
}

LabelSetSpec ParseV2(const nlohmann::json& j, const std::filesystem::path& source) {
  LabelSetSpec spec;
  spec.format_version = 2;
  const nlohmann::json& view = j.at("view");
  spec.frame = view.at("frame").get<std::string>();
  if (spec.frame != "ego" && spec.frame != "lidar" && spec.frame != "camera")
    throw InputError(source, "view", "frame", "expected ego, lidar or camera, got " + spec.frame);
  spec.row_min_m = view.at("x_min_m").get<double>();
  spec.col_min_m = view.at("y_min_m").get<double>();
  spec.resolution_m = view.at("resolution_m").get<double>();
  spec.rows = view.at("nx").get<int>();
  spec.cols = view.at("ny").get<int>();
  ReadLayers(j.at("layers"), "layers", source, &spec);
  const nlohmann::json& encoding = j.at("encoding");
  const std::string kind = encoding.at("kind").get<std::string>();
  const std::string dtype = encoding.value("dtype", kind == "png16" ? "uint16" : "");
  if (kind == "png16") {
    spec.file_kind = LabelFileKind::kPng16;
    spec.word_bytes = 2;
    if (dtype != "uint16") throw InputError(source, "encoding", "dtype", "png16 labels are uint16");
  } else if (kind == "npy") {
    spec.file_kind = LabelFileKind::kNpy;
    if (dtype == "uint16") spec.word_bytes = 2;
    else if (dtype == "uint32") spec.word_bytes = 4;
    else if (dtype == "uint64") spec.word_bytes = 8;
    else throw InputError(source, "encoding", "dtype", "expected uint16, uint32 or uint64, got " + dtype);
  } else {
    throw InputError(source, "encoding", "kind", "expected png16 or npy, got " + kind);
  }
  return spec;
}

}  // namespace

LabelSetSpec ParseLabelSetSpec(const std::string& json_text, const std::filesystem::path& source) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(json_text);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(source, std::string("not valid JSON: ") + e.what());
  }
  LabelSetSpec spec;
  try {
    const std::string format = j.at("format").get<std::string>();
    if (format == "bevforge-labels-v1") spec = ParseV1(j, source);
    else if (format == "bevforge-labels-v2") spec = ParseV2(j, source);
    else throw InputError(source, "labels", "format", "unknown format " + format);
    spec.dataset = j.value("dataset", "");
    spec.dataset_version = j.value("dataset_version", "");
    spec.semantics = j.value("semantics", "");
    spec.invalid_bit = j.at("invalid_bit").get<int>();
  } catch (const nlohmann::json::exception& e) {
    throw InputError(source, "labels", "view/grid/layers", e.what());
  }
  if (spec.invalid_bit != spec.num_layers())
    throw InputError(source, "labels", "invalid_bit", "expected the bit after the last layer");
  if (spec.invalid_bit >= spec.word_bytes * 8)
    throw InputError(source, "labels", "invalid_bit", "does not fit the label's word size");
  if (spec.rows <= 0 || spec.cols <= 0 || !(spec.resolution_m > 0))
    throw InputError(source, "labels", "grid", "empty grid or resolution <= 0");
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
