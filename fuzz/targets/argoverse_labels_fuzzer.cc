// per_sweep_annotations_amodal/tracked_object_labels_<ts>.json (dataset/argoverse/log_files.h).
#include "dataset/argoverse/log_files.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  bev::fuzz::ExpectOnlyInputErrors([&] {
    for (const auto& object : bev::dataset::argoverse::ParseTrackedObjects(
             bev::fuzz::AsText(data, size), "tracked_object_labels_0.json"))
      (void)bev::dataset::argoverse::ArgoverseClassIndex(object.label_class);
  });
  return 0;
}
