// <out>/labels.json, through both of its readers: the viewer's
// (viewer/label_set.h) and the one `bevforge stats` uses (records/class_stats.h,
// which reads it before counting the labels of an output directory).
#include "fuzz_support.h"
#include "records/class_stats.h"
#include "viewer/label_set.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  bev::fuzz::ExpectOnlyInputErrors([&] {
    const bev::viewer::LabelSetInfo info =
        bev::viewer::ParseLabelSetJson(bev::fuzz::AsText(data, size), "labels.json");
    if (info.invalid_bit() > 15 || info.grid.rows <= 0 || info.grid.cols <= 0) std::abort();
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
