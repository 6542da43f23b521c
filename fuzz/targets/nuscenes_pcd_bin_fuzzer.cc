// nuScenes LiDAR sweeps, .pcd.bin (dataset/nuscenes/lidar.h).
#include "dataset/nuscenes/lidar.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  bev::fuzz::ExpectOnlyInputErrors([&] {
    const bev::dataset::nuscenes::PointCloud cloud =
        bev::dataset::nuscenes::ReadPcdBin(bev::fuzz::InputAsFile(data, size, "sweep.pcd.bin"));
    if (cloud.points.size() != cloud.intensity.size() || cloud.points.size() != size / 20)
      std::abort();
  });
  return 0;
}
