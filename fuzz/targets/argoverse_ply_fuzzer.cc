// Binary PLY LiDAR sweeps (dataset/argoverse/ply.h).
#include <cstring>

#include "dataset/argoverse/ply.h"
#include "fuzz_support.h"

namespace {

// Bit for bit, so that NaN coordinates compare too.
bool SamePoints(const std::vector<Eigen::Vector3f>& a, const std::vector<Eigen::Vector3f>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using bev::dataset::argoverse::LidarSweep;
  using bev::dataset::argoverse::ParsePly;
  using bev::dataset::argoverse::PlyColumns;
  bev::fuzz::ExpectOnlyInputErrors([&] {
    const LidarSweep sweep = ParsePly({data, size}, "sweep.ply");
    // Every column is as long as the point list.
    if ((!sweep.intensity.empty() && sweep.intensity.size() != sweep.points.size()) ||
        (!sweep.laser_number.empty() && sweep.laser_number.size() != sweep.points.size()))
      std::abort();
    // The labels' points-only read takes what the full read takes, with the same points.
    const LidarSweep points = ParsePly({data, size}, "sweep.ply", PlyColumns::kPointsOnly);
    if (!SamePoints(points.points, sweep.points) || !points.intensity.empty()) std::abort();
  });
  return 0;
}
