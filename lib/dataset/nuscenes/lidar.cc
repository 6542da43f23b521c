#include "dataset/nuscenes/lidar.h"

#include <algorithm>
#include <bit>
#include <cstdint>
#include <string>

#include "core/files.h"
#include "core/input_error.h"

namespace bev::dataset::nuscenes {

static_assert(std::endian::native == std::endian::little,
              ".pcd.bin is little-endian; a big-endian host would need byte swaps");

namespace {

constexpr std::size_t kFloatsPerPoint = 5;
constexpr std::size_t kBytesPerPoint = kFloatsPerPoint * sizeof(float);
// Records a read: 320 KB, still in L2 when converted; 2 reads a 27 k-return
// sweep (80 KB reads, 7 a sweep, labelled ≈ 1 % slower on the bench data).
constexpr std::size_t kPointsPerRead = 16384;

// Reads the records of `path` a piece at a time: resize(count) once, then
// store(first, values, n) per piece, values = n records of 5 floats.
template <typename Resize, typename Store>
void ReadRecords(const std::filesystem::path& path, Resize&& resize, Store&& store) {
  SequentialFile file(path);
  if (file.size() % kBytesPerPoint != 0)
    throw InputError(path, "corrupt/truncated: " + std::to_string(file.size()) +
                               " bytes is not a multiple of " + std::to_string(kBytesPerPoint) +
                               " (5 float32 per point)");
  const std::size_t count = file.size() / kBytesPerPoint;
  resize(count);
  // Floats, read as bytes: aligned, so the records need no copy to be read.
  thread_local std::vector<float> piece(kPointsPerRead * kFloatsPerPoint);
  for (std::size_t first = 0; first < count; first += kPointsPerRead) {
    const std::size_t n = std::min(kPointsPerRead, count - first);
    file.Read({reinterpret_cast<std::uint8_t*>(piece.data()), n * kBytesPerPoint});
    store(first, piece.data(), n);
  }
}

}  // namespace

PointCloud ReadPcdBin(const std::filesystem::path& path) {
  PointCloud cloud;
  ReadRecords(
      path,
      [&](std::size_t count) {
        cloud.points.resize(count);
        cloud.intensity.resize(count);
      },
      [&](std::size_t first, const float* values, std::size_t n) {
        for (std::size_t i = 0; i < n; ++i, values += kFloatsPerPoint) {
          cloud.points[first + i] = Eigen::Vector3f(values[0], values[1], values[2]);
          cloud.intensity[first + i] = values[3];
        }
      });
  return cloud;
}

std::vector<Eigen::Vector3f> ReadPcdBinPoints(const std::filesystem::path& path) {
  std::vector<Eigen::Vector3f> points;
  ReadRecords(
      path, [&](std::size_t count) { points.resize(count); },
      [&](std::size_t first, const float* values, std::size_t n) {
        for (std::size_t i = 0; i < n; ++i, values += kFloatsPerPoint)
          points[first + i] = Eigen::Vector3f(values[0], values[1], values[2]);
      });
  return points;
}

}  // namespace bev::dataset::nuscenes
