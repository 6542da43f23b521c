// Binary PLY LiDAR sweeps (dataset/argoverse/ply.h).
#include "dataset/argoverse/ply.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  bev::fuzz::ExpectOnlyInputErrors([&] {
    const bev::dataset::argoverse::LidarSweep sweep =
        bev::dataset::argoverse::ParsePly({data, size}, "sweep.ply");
    // Every column is as long as the point list.
    if ((!sweep.intensity.empty() && sweep.intensity.size() != sweep.points.size()) ||
        (!sweep.laser_number.empty() && sweep.laser_number.size() != sweep.points.size()))
      std::abort();
  });
  return 0;
}
