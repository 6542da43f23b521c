#include "drawing/drawing.h"

#include "core/loadable_module.h"

namespace bev::drawing {
namespace {

const OpenCvApi& Load() {
  const LoadableModule module{
      .what = "OpenCV",
      .file_name = kModuleFileName,
      .env_var = kModuleEnvVar,
      .build_path = BEV_OPENCV_MODULE_BUILD_PATH,
      .target = "bevforge_opencv",
      .needed_for = "drawing figures and the reference protocols' fills (view, eval, --compat)",
      .entry_symbol = kEntrySymbol,
  };
  return LoadModuleOrThrow<const OpenCvApi>(module, kInterfaceVersion);
}

// Rings as OpenCV's arrays of pointers and counts.
struct RingArrays {
  std::vector<const Point*> rings;
  std::vector<int> counts;
  explicit RingArrays(const std::vector<std::vector<Point>>& in) {
    for (const std::vector<Point>& ring : in) {
      rings.push_back(ring.data());
      counts.push_back(static_cast<int>(ring.size()));
    }
  }
};

}  // namespace

const OpenCvApi& OpenCv() {
  // A throwing initialiser leaves it unset: the next call tries again.
  static const OpenCvApi& api = Load();
  return api;
}

void FillPoly(const Canvas& canvas, const std::vector<std::vector<Point>>& rings, Colour colour, int line_type) {
  const RingArrays arrays(rings);
  OpenCv().fill_poly(canvas, arrays.rings.data(), arrays.counts.data(), static_cast<int>(rings.size()), colour,
                     line_type);
}

void Polylines(const Canvas& canvas, const std::vector<std::vector<Point>>& rings, bool closed, Colour colour,
               int thickness, int line_type) {
  const RingArrays arrays(rings);
  OpenCv().polylines(canvas, arrays.rings.data(), arrays.counts.data(), static_cast<int>(rings.size()), closed,
                     colour, thickness, line_type);
}

}  // namespace bev::drawing
