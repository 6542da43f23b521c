// poses/city_SE3_egovehicle_<ts>.json and city_info.json (dataset/argoverse/log_files.h):
// the same bytes go to both small-object readers.
#include "dataset/argoverse/log_files.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  bev::fuzz::ExpectOnlyInputErrors([&] {
    (void)bev::dataset::argoverse::ParseCityFromEgo(bev::fuzz::AsText(data, size),
                                                    "city_SE3_egovehicle_0.json");
  });
  bev::fuzz::ExpectOnlyInputErrors([&] {
    (void)bev::dataset::argoverse::ReadCityName(bev::fuzz::InputAsFile(data, size, "city_info.json"));
  });
  return 0;
}
