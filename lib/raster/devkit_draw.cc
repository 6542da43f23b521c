#include "raster/devkit_draw.h"

#include <cmath>

#include "core/check.h"
#include "drawing/drawing.h"

namespace bev::raster {
namespace {

// Canvas coordinates lie within a few pixels of the canvas (the devkit clips
// to the patch first); anything outside int's range is a caller bug.
int CheckedInt(double v) {
  BEV_CHECK(std::isfinite(v) && std::abs(v) < 1e9);
  return static_cast<int>(v);
}

std::vector<std::vector<drawing::Point>> RoundedRings(const std::vector<geom::Ring>& rings) {
  std::vector<std::vector<drawing::Point>> out;
  out.reserve(rings.size());
  for (const geom::Ring& ring : rings) {
    std::vector<drawing::Point>& points = out.emplace_back();
    points.reserve(ring.size());
    // nearbyint in the default rounding mode is round-half-to-even, as numpy's round.
    for (const geom::Point2& p : ring)
      points.push_back({CheckedInt(std::nearbyint(p.x())), CheckedInt(std::nearbyint(p.y()))});
  }
  return out;
}

drawing::Canvas CanvasOf(Mask* mask) {
  return {mask->data(), mask->spec().rows, mask->spec().cols, 1, static_cast<std::size_t>(mask->spec().cols)};
}

}  // namespace

void FillPolygonsDevkit(const std::vector<geom::Ring>& exteriors, const std::vector<geom::Ring>& holes,
                        Mask* mask) {
  const drawing::Canvas image = CanvasOf(mask);
  if (!exteriors.empty()) drawing::FillPoly(image, RoundedRings(exteriors), {1});
  if (!holes.empty()) drawing::FillPoly(image, RoundedRings(holes), {0});
}

void DrawPolylineDevkit(const std::vector<geom::Point2>& points, Mask* mask) {
  std::vector<drawing::Point> truncated;
  truncated.reserve(points.size());
  for (const geom::Point2& p : points) truncated.push_back({CheckedInt(p.x()), CheckedInt(p.y())});
  drawing::Polylines(CanvasOf(mask), {truncated}, /*closed=*/false, {1}, /*thickness=*/2, drawing::kLine8);
}

}  // namespace bev::raster
