// nuScenes map expansion files, maps/expansion/<location>.json
// (dataset/nuscenes/map_expansion.h).
#include "dataset/nuscenes/map_expansion.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  bev::fuzz::ExpectOnlyInputErrors([&] {
    const auto path = bev::fuzz::InputAsFile(data, size, "boston-seaport.json");
    (void)bev::dataset::nuscenes::LoadMapExpansion(path);
    // Every optional layer and the record fields layer sets filter on.
    (void)bev::dataset::nuscenes::LoadMapLayers(
        path, {.polygon_layers = {"road_segment", "road_block", "lane", "stop_line"},
               .line_layers = {"road_divider", "lane_divider"},
               .record_fields = {"is_intersection", "stop_line_type", "lane_type"}});
  });
  return 0;
}
