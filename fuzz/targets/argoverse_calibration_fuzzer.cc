// vehicle_calibration_info.json (dataset/argoverse/calibration.h).
#include "dataset/argoverse/calibration.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  bev::fuzz::ExpectOnlyInputErrors([&] {
    const bev::dataset::argoverse::VehicleCalibration calibration =
        bev::dataset::argoverse::ParseVehicleCalibration(bev::fuzz::AsText(data, size),
                                                         "vehicle_calibration_info.json");
    for (const auto& camera : calibration.cameras) (void)camera.Intrinsics();
  });
  return 0;
}
