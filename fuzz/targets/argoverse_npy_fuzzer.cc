// .npy arrays (dataset/argoverse/npy.h): the SE(2) matrix and the drivable-area
// raster readers, from memory and through the memory-mapped file path.
#include "dataset/argoverse/log.h"
#include "dataset/argoverse/npy.h"
#include "fuzz_support.h"

namespace {

using bev::dataset::argoverse::NpyArray;

void Consume(const NpyArray& array) {
  // Touch the first and last element: data() must cover the whole shape.
  const std::size_t n = array.num_elements();
  if (array.data().size() != n * static_cast<std::size_t>(array.dtype().item_size)) std::abort();
  if (n > 0) (void)(array.ValueAsDouble(0) + array.ValueAsDouble(n - 1));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  bev::fuzz::ExpectOnlyInputErrors([&] {
    const NpyArray array = NpyArray::Parse({data, data + size}, "array.npy");
    Consume(array);
    bev::fuzz::ExpectOnlyInputErrors(
        [&] { (void)bev::dataset::argoverse::Se2MatrixFromNpy(array); });
    bev::fuzz::ExpectOnlyInputErrors([&] {
      (void)bev::dataset::argoverse::MakeDrivableRaster(array, Eigen::Matrix3d::Identity());
    });
  });
  // The mmap reader must accept exactly what the in-memory one does.
  const bool parsed = bev::fuzz::ExpectOnlyInputErrors(
      [&] { (void)NpyArray::Parse({data, data + size}, "array.npy"); });
  const bool mapped = bev::fuzz::ExpectOnlyInputErrors(
      [&] { Consume(NpyArray::Read(bev::fuzz::InputAsFile(data, size, "array.npy"))); });
  if (parsed != mapped) std::abort();
  return 0;
}
