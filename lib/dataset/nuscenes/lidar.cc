#include "dataset/nuscenes/lidar.h"

#include <bit>
#include <cstdint>
#include <cstring>

#include "core/files.h"
#include "core/input_error.h"

namespace bev::dataset::nuscenes {

static_assert(std::endian::native == std::endian::little,
              ".pcd.bin is little-endian; a big-endian host would need byte swaps");

PointCloud ReadPcdBin(const std::filesystem::path& path) {
  constexpr std::size_t kFloatsPerPoint = 5;
  constexpr std::size_t kBytesPerPoint = kFloatsPerPoint * sizeof(float);
  // One buffer per thread, kept: a fresh vector per sweep zero-filled its
  // half megabyte before the read overwrote it.
  thread_local std::vector<std::uint8_t> bytes;
  ReadFileInto(path, &bytes);
  if (bytes.size() % kBytesPerPoint != 0)
    throw InputError(path, "corrupt/truncated: " + std::to_string(bytes.size()) +
                               " bytes is not a multiple of " + std::to_string(kBytesPerPoint) +
                               " (5 float32 per point)");
  const std::size_t count = bytes.size() / kBytesPerPoint;
  PointCloud cloud;
  cloud.points.resize(count);
  cloud.intensity.resize(count);
  for (std::size_t i = 0; i < count; ++i) {
    float values[kFloatsPerPoint];
    // memcpy: the byte buffer has no float alignment guarantee.
    std::memcpy(values, bytes.data() + i * kBytesPerPoint, kBytesPerPoint);
    cloud.points[i] = Eigen::Vector3f(values[0], values[1], values[2]);
    cloud.intensity[i] = values[3];
  }
  return cloud;
}

}  // namespace bev::dataset::nuscenes
