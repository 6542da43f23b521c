#include "raster/devkit_draw.h"

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "core/check.h"

namespace bev::raster {
namespace {

// Canvas coordinates lie within a few pixels of the canvas (the devkit clips
// to the patch first); anything outside int's range is a caller bug.
int CheckedInt(double v) {
  BEV_CHECK(std::isfinite(v) && std::abs(v) < 1e9);
  return static_cast<int>(v);
}

std::vector<std::vector<cv::Point>> RoundedRings(const std::vector<geom::Ring>& rings) {
  std::vector<std::vector<cv::Point>> out;
  out.reserve(rings.size());
  for (const geom::Ring& ring : rings) {
    std::vector<cv::Point>& points = out.emplace_back();
    points.reserve(ring.size());
    // nearbyint in the default rounding mode is round-half-to-even, as numpy's round.
    for (const geom::Point2& p : ring)
      points.emplace_back(CheckedInt(std::nearbyint(p.x())), CheckedInt(std::nearbyint(p.y())));
  }
  return out;
}

cv::Mat MatOf(Mask* mask) { return cv::Mat(mask->spec().rows, mask->spec().cols, CV_8UC1, mask->data()); }

}  // namespace

void FillPolygonsDevkit(const std::vector<geom::Ring>& exteriors, const std::vector<geom::Ring>& holes,
                        Mask* mask) {
  cv::Mat image = MatOf(mask);
  if (!exteriors.empty()) cv::fillPoly(image, RoundedRings(exteriors), cv::Scalar(1));
  if (!holes.empty()) cv::fillPoly(image, RoundedRings(holes), cv::Scalar(0));
}

void DrawPolylineDevkit(const std::vector<geom::Point2>& points, Mask* mask) {
  std::vector<cv::Point> truncated;
  truncated.reserve(points.size());
  for (const geom::Point2& p : points) truncated.emplace_back(CheckedInt(p.x()), CheckedInt(p.y()));
  cv::Mat image = MatOf(mask);
  cv::polylines(image, std::vector<std::vector<cv::Point>>{truncated}, /*isClosed=*/false, cv::Scalar(1),
                /*thickness=*/2, cv::LINE_8);
}

}  // namespace bev::raster
