#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace bev::dataset::argoverse {

// Scalar types a PLY property may have; names as in the PLY spec (both the
// classic "uchar" and the sized "uint8" spellings are accepted).
enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;
  std::size_t offset_bytes = 0;  // within one vertex record
};

// What the header of a binary_little_endian PLY says about its vertex element.
struct PlyHeader {
  std::size_t vertex_count = 0;
  std::size_t vertex_stride_bytes = 0;     // bytes per vertex, no padding
  std::size_t vertex_data_offset = 0;      // from the start of the file
  std::vector<PlyProperty> vertex_properties;  // in file order
  // The property called `name`, or nullptr.
  const PlyProperty* Find(const std::string& name) const;
};

// One Argoverse LiDAR sweep, in the frame the file stores (the egovehicle frame:
// x forward, y left, z up, metres). intensity / laser_number are empty when the
// file has no such property.
struct LidarSweep {
  std::vector<Eigen::Vector3f> points;
  std::vector<std::uint8_t> intensity;       // 0..255
  std::vector<std::uint16_t> laser_number;   // beam index
};

// Parses the header, driven only by what it declares: properties may come in any
// order and with any scalar type; elements before the vertex element are skipped
// (scalar properties only), later ones ignored. Throws InputError naming `source`
// for ASCII / big-endian files, list properties before or in the vertex element,
// a missing end_header, or a body shorter than the header promises.
PlyHeader ParsePlyHeader(std::span<const std::uint8_t> bytes, const std::filesystem::path& source);

// Which columns ParsePly reads.
enum class PlyColumns {
  kAll,         // x, y, z, and intensity and laser_number where present
  kPointsOnly,  // x, y, z: what labels use (the other columns are not checked)
};

// Header + body. x, y, z are required (any numeric type, converted to float);
// intensity and laser_number are read when present (kAll) and must fit their
// types. Cost: one strided pass per property, O(vertices); one pass for
// x, y, z when they are consecutive float32s, as Argoverse writes them.
LidarSweep ParsePly(std::span<const std::uint8_t> bytes, const std::filesystem::path& source,
                    PlyColumns columns = PlyColumns::kAll);
LidarSweep ReadPly(const std::filesystem::path& path, PlyColumns columns = PlyColumns::kAll);

}  // namespace bev::dataset::argoverse
