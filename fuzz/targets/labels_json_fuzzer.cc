// <out>/labels.json through its one reader (records/label_reader.h
// ParseLabelSetSpec), as the viewer maps it (viewer/label_set.h) and as
// `bevforge stats` uses it before counting an output directory's labels
// (records/class_stats.h).
#include "fuzz_support.h"
#include "records/class_stats.h"
#include "viewer/label_set.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  bev::fuzz::ExpectOnlyInputErrors([&] {
    const bev::viewer::LabelSetInfo info =
        bev::viewer::ParseLabelSetJson(bev::fuzz::AsText(data, size), "labels.json");
    const int max_invalid_bit = info.format_version == 1 ? 15 : 63;
    if (info.invalid_bit() > max_invalid_bit || info.grid.rows <= 0 || info.grid.cols <= 0) std::abort();
  });
  static const std::filesystem::path out_dir = [] {
    const std::filesystem::path dir = bev::fuzz::ScratchDir() / "out";
    std::filesystem::create_directories(dir);
    return dir;
  }();
  bev::fuzz::WriteBytes(out_dir / "labels.json", {data, size});
  bev::fuzz::ExpectOnlyInputErrors([&] { (void)bev::records::CountOutputDir(out_dir); });
  return 0;
}
