// Label PNGs: the PNG decoder (imageio/png.h) and the label readers on top of
// it (records/label_png.h), including the resume check.
#include "core/grid_spec.h"
#include "fuzz_support.h"
#include "imageio/png.h"
#include "records/label_png.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  bool decoded = false;
  bev::fuzz::ExpectOnlyInputErrors([&] {
    const bev::imageio::Image image = bev::imageio::DecodePng({data, size}, "label.png");
    if (image.samples.size() !=
        static_cast<std::size_t>(image.width) * image.height * image.channels)
      std::abort();
    decoded = true;
  });
  const std::filesystem::path path = bev::fuzz::InputAsFile(data, size, "label.png");
  const bev::GridSpec grid;  // the default 196 x 200 grid
  const bool read = bev::fuzz::ExpectOnlyInputErrors([&] { (void)bev::records::ReadLabelPng(path, grid); });
  // The resume check trusts exactly the labels ReadLabelPng accepts.
  if (bev::records::IsCompleteLabelPng(path, grid) != read) std::abort();
  if (read && !decoded) std::abort();
  return 0;
}
