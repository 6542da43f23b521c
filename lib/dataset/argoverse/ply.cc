#include "dataset/argoverse/ply.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <string_view>

#include "core/files.h"
#include "core/input_error.h"

namespace bev::dataset::argoverse {
namespace {

constexpr std::string_view kEndHeader = "end_header\n";
// Real headers are a few hundred bytes; a missing end_header must not make us
// scan a whole binary body.
constexpr std::size_t kMaxHeaderBytes = 64 * 1024;

std::optional<PlyType> TypeFromName(std::string_view name) {
  if (name == "char" || name == "int8") return PlyType::kInt8;
  if (name == "uchar" || name == "uint8") return PlyType::kUint8;
  if (name == "short" || name == "int16") return PlyType::kInt16;
  if (name == "ushort" || name == "uint16") return PlyType::kUint16;
  if (name == "int" || name == "int32") return PlyType::kInt32;
  if (name == "uint" || name == "uint32") return PlyType::kUint32;
  if (name == "float" || name == "float32") return PlyType::kFloat32;
  if (name == "double" || name == "float64") return PlyType::kFloat64;
  return std::nullopt;
}

std::size_t TypeSize(PlyType type) {
  switch (type) {
    case PlyType::kInt8:
    case PlyType::kUint8:
      return 1;
    case PlyType::kInt16:
    case PlyType::kUint16:
      return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32:
      return 4;
    case PlyType::kFloat64:
      return 8;
  }
  return 0;
}

std::vector<std::string_view> SplitWords(std::string_view line) {
  std::vector<std::string_view> words;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (i > start) words.push_back(line.substr(start, i - start));
  }
  return words;
}

struct Element {
  std::string name;
  std::size_t count = 0;
  std::size_t stride = 0;
  bool has_list = false;
  std::vector<PlyProperty> properties;
};

// Reads `count` values of type Src at `base + i * stride` and stores Convert(v)
// into out[i]. memcpy keeps it legal for unaligned records (15-byte stride) and
// compiles to a plain load.
template <typename Src, typename Dst, typename Convert>
void ExtractColumn(const std::uint8_t* base, std::size_t stride, std::size_t count, Dst* out,
                   Convert convert) {
  for (std::size_t i = 0; i < count; ++i) {
    Src value;
    std::memcpy(&value, base + i * stride, sizeof(Src));
    out[i] = convert(value);
  }
}

template <typename Dst, typename Convert>
void ExtractAny(PlyType type, const std::uint8_t* base, std::size_t stride, std::size_t count,
                Dst* out, Convert convert) {
  switch (type) {
    case PlyType::kInt8: return ExtractColumn<std::int8_t>(base, stride, count, out, convert);
    case PlyType::kUint8: return ExtractColumn<std::uint8_t>(base, stride, count, out, convert);
    case PlyType::kInt16: return ExtractColumn<std::int16_t>(base, stride, count, out, convert);
    case PlyType::kUint16: return ExtractColumn<std::uint16_t>(base, stride, count, out, convert);
    case PlyType::kInt32: return ExtractColumn<std::int32_t>(base, stride, count, out, convert);
    case PlyType::kUint32: return ExtractColumn<std::uint32_t>(base, stride, count, out, convert);
    case PlyType::kFloat32: return ExtractColumn<float>(base, stride, count, out, convert);
    case PlyType::kFloat64: return ExtractColumn<double>(base, stride, count, out, convert);
  }
}

// Integer outputs: a value outside Dst's range (or non-integral) is bad data,
// not something to wrap silently. Reported after the pass to keep the loop tight.
template <typename Dst>
void ExtractInteger(const PlyProperty& property, const std::uint8_t* base, std::size_t stride,
                    std::size_t count, std::vector<Dst>* out, const std::filesystem::path& source) {
  out->resize(count);
  bool bad = false;
  ExtractAny(property.type, base + property.offset_bytes, stride, count, out->data(),
             [&bad](auto value) {
               const double v = static_cast<double>(value);
               if (!(v >= 0 && v <= std::numeric_limits<Dst>::max()) || v != std::floor(v)) {
                 bad = true;
                 return Dst{0};
               }
               return static_cast<Dst>(value);
             });
  if (bad)
    throw InputError(source, "vertex", property.name,
                     "value outside 0.." + std::to_string(std::numeric_limits<Dst>::max()));
}

}  // namespace

const PlyProperty* PlyHeader::Find(const std::string& name) const {
  for (const PlyProperty& property : vertex_properties)
    if (property.name == name) return &property;
  return nullptr;
}

PlyHeader ParsePlyHeader(std::span<const std::uint8_t> bytes, const std::filesystem::path& source) {
  const std::string_view text(reinterpret_cast<const char*>(bytes.data()),
                              std::min(bytes.size(), kMaxHeaderBytes));
  const std::size_t end = text.find(kEndHeader);
  if (text.substr(0, 4) != "ply\n" && text.substr(0, 5) != "ply\r\n")
    throw InputError(source, "header", "magic", "not a PLY file (no 'ply' line)");
  if (end == std::string_view::npos)
    throw InputError(source, "header", "end_header", "missing within the first 64 KiB");

  std::vector<Element> elements;
  bool have_format = false;
  std::size_t line_start = text.find('\n') + 1;
  int line_number = 1;
  while (line_start < end) {
    ++line_number;
    std::size_t line_end = text.find('\n', line_start);
    std::string_view line = text.substr(line_start, line_end - line_start);
    line_start = line_end + 1;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const std::vector<std::string_view> words = SplitWords(line);
    const std::string record = "header line " + std::to_string(line_number);
    if (words.empty() || words[0] == "comment" || words[0] == "obj_info") continue;
    if (words[0] == "format") {
      if (words.size() != 3 || words[1] != "binary_little_endian")
        throw InputError(source, record, "format",
                         "only binary_little_endian is supported, got '" + std::string(line) + "'");
      have_format = true;
    } else if (words[0] == "element") {
      if (words.size() != 3) throw InputError(source, record, "element", "expected 'element NAME COUNT'");
      Element element;
      element.name = std::string(words[1]);
      const auto [ptr, ec] =
          std::from_chars(words[2].data(), words[2].data() + words[2].size(), element.count);
      if (ec != std::errc() || ptr != words[2].data() + words[2].size())
        throw InputError(source, record, element.name, "bad element count '" + std::string(words[2]) + "'");
      elements.push_back(std::move(element));
    } else if (words[0] == "property") {
      if (elements.empty()) throw InputError(source, record, "property", "property before any element");
      Element& element = elements.back();
      if (words.size() >= 2 && words[1] == "list") {
        element.has_list = true;  // variable size; fine only after the vertex element
        continue;
      }
      if (words.size() != 3) throw InputError(source, record, "property", "expected 'property TYPE NAME'");
      const std::optional<PlyType> type = TypeFromName(words[1]);
      if (!type)
        throw InputError(source, record, std::string(words[2]),
                         "unknown property type '" + std::string(words[1]) + "'");
      for (const PlyProperty& other : element.properties)
        if (other.name == words[2]) throw InputError(source, record, other.name, "duplicate property");
      element.properties.push_back({std::string(words[2]), *type, element.stride});
      element.stride += TypeSize(*type);
    } else {
      throw InputError(source, record, std::string(words[0]), "unknown header keyword");
    }
  }
  if (!have_format) throw InputError(source, "header", "format", "missing");

  PlyHeader header;
  std::size_t offset = end + kEndHeader.size();
  bool found = false;
  for (const Element& element : elements) {
    if (element.name == "vertex") {
      if (element.has_list)
        throw InputError(source, "vertex", "property list", "list properties are not supported");
      header.vertex_count = element.count;
      header.vertex_stride_bytes = element.stride;
      header.vertex_properties = element.properties;
      header.vertex_data_offset = offset;
      found = true;
      break;
    }
    if (element.has_list)
      throw InputError(source, element.name, "property list",
                       "a list element before 'vertex' has no fixed size");
    if (element.stride != 0 && element.count > (bytes.size() - offset) / element.stride)
      throw InputError(source, element.name, "", "truncated before the vertex element");
    offset += element.count * element.stride;
  }
  if (!found) throw InputError(source, "header", "element vertex", "missing");
  if (header.vertex_stride_bytes == 0 && header.vertex_count > 0)
    throw InputError(source, "vertex", "property", "vertex element has no properties");
  const std::size_t available = bytes.size() - header.vertex_data_offset;
  if (header.vertex_stride_bytes != 0 &&
      header.vertex_count > available / header.vertex_stride_bytes)
    throw InputError(source, "vertex", "",
                     "truncated: header declares " + std::to_string(header.vertex_count) +
                         " vertices of " + std::to_string(header.vertex_stride_bytes) +
                         " bytes, body has " + std::to_string(available) + " bytes");
  return header;
}

LidarSweep ParsePly(std::span<const std::uint8_t> bytes, const std::filesystem::path& source,
                    PlyColumns columns) {
  const PlyHeader header = ParsePlyHeader(bytes, source);
  const std::uint8_t* base = bytes.data() + header.vertex_data_offset;
  const std::size_t stride = header.vertex_stride_bytes;
  const std::size_t count = header.vertex_count;
  LidarSweep sweep;
  sweep.points.resize(count);
  float* xyz = sweep.points.empty() ? nullptr : sweep.points[0].data();
  static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float));
  const char* axes[3] = {"x", "y", "z"};
  const PlyProperty* found[3];
  for (int axis = 0; axis < 3; ++axis) {
    found[axis] = header.Find(axes[axis]);
    if (found[axis] == nullptr) throw InputError(source, "vertex", axes[axis], "missing property");
  }
  const bool packed = found[0]->type == PlyType::kFloat32 && found[1]->type == PlyType::kFloat32 &&
                      found[2]->type == PlyType::kFloat32 &&
                      found[1]->offset_bytes == found[0]->offset_bytes + 4 &&
                      found[2]->offset_bytes == found[0]->offset_bytes + 8;
  if (packed) {  // x, y, z as one 12-byte run per vertex
    const std::uint8_t* column = base + found[0]->offset_bytes;
    for (std::size_t i = 0; i < count; ++i) std::memcpy(xyz + 3 * i, column + i * stride, 3 * sizeof(float));
  }
  for (int axis = 0; axis < 3 && !packed; ++axis) {
    const PlyProperty* property = found[axis];
    // Write every third float: the columns interleave into Vector3f storage.
    const std::uint8_t* column = base + property->offset_bytes;
    switch (property->type) {
      case PlyType::kFloat32:
        for (std::size_t i = 0; i < count; ++i)
          std::memcpy(xyz + 3 * i + axis, column + i * stride, sizeof(float));
        break;
      default: {
        std::vector<float> values(count);
        ExtractAny(property->type, column, stride, count, values.data(),
                   [](auto v) { return static_cast<float>(v); });
        for (std::size_t i = 0; i < count; ++i) xyz[3 * i + axis] = values[i];
      }
    }
  }
  if (columns == PlyColumns::kPointsOnly) return sweep;
  if (const PlyProperty* property = header.Find("intensity"))
    ExtractInteger(*property, base, stride, count, &sweep.intensity, source);
  if (const PlyProperty* property = header.Find("laser_number"))
    ExtractInteger(*property, base, stride, count, &sweep.laser_number, source);
  return sweep;
}

LidarSweep ReadPly(const std::filesystem::path& path, PlyColumns columns) {
  thread_local std::vector<std::uint8_t> bytes;  // one sweep file per call on each worker
  ReadFileInto(path, &bytes);
  return ParsePly(bytes, path, columns);
}

}  // namespace bev::dataset::argoverse
