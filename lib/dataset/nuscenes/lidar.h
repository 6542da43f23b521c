#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <vector>

namespace bev::dataset::nuscenes {

// A nuScenes LiDAR sweep, in the LIDAR_TOP sensor frame (metres).
struct PointCloud {
  std::vector<Eigen::Vector3f> points;
  std::vector<float> intensity;  // one per point, as stored (0 .. 255)
};

// Reads a `.pcd.bin`: little-endian float32 records of (x, y, z, intensity,
// ring index), 20 bytes each. Throws InputError "corrupt/truncated" when the
// size is not a multiple of 20, or when the file cannot be read.
PointCloud ReadPcdBin(const std::filesystem::path& path);
// The same without the intensities: what a label reads.
std::vector<Eigen::Vector3f> ReadPcdBinPoints(const std::filesystem::path& path);

}  // namespace bev::dataset::nuscenes
