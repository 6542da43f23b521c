// nuScenes map expansion files, maps/expansion/<location>.json
// (dataset/nuscenes/map_expansion.h).
#include "dataset/nuscenes/map_expansion.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  bev::fuzz::ExpectOnlyInputErrors([&] {
    (void)bev::dataset::nuscenes::LoadMapExpansion(
        bev::fuzz::InputAsFile(data, size, "boston-seaport.json"));
  });
  return 0;
}
