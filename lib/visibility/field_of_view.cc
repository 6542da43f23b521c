#include "visibility/field_of_view.h"

#include <algorithm>
#include <cmath>

namespace bev::visibility {
namespace {

// The reference's test, same operation order: x / z * fu + cu in [0, width).
bool InView(double x, double z, double fu_px, double cu_px, int width_px) {
  const double u = x / z * fu_px + cu_px;
  return u >= 0 && u < width_px;
}

// The visible run of one row at depth z when fu > 0: u grows with x, so the
// visible cells are one run. Its ends are estimated from the inverse
// projection, then settled with the exact test so the result equals testing
// every cell.
ColumnSpan VisibleRun(const GridSpec& spec, double z, double offset, double fu_px, double cu_px, int width_px) {
  const auto x_of = [&](int col) { return spec.x_min_m + (col + offset) * spec.resolution_m; };
  const auto col_estimate = [&](double u) {
    const double x = (u - cu_px) / fu_px * z;
    const double c = std::ceil((x - spec.x_min_m) / spec.resolution_m - offset);
    return static_cast<int>(std::clamp(c, 0.0, static_cast<double>(spec.cols)));
  };
  int begin = col_estimate(0);
  while (begin > 0 && InView(x_of(begin - 1), z, fu_px, cu_px, width_px)) --begin;
  while (begin < spec.cols && !InView(x_of(begin), z, fu_px, cu_px, width_px) &&
         x_of(begin) / z * fu_px + cu_px < 0)
    ++begin;
  int end = std::max(begin, col_estimate(width_px));
  while (end < spec.cols && InView(x_of(end), z, fu_px, cu_px, width_px)) ++end;
  while (end > begin && !InView(x_of(end - 1), z, fu_px, cu_px, width_px)) --end;
  return {begin, end};
}

}  // namespace

Mask FieldOfViewMask(const GridSpec& spec, double fu_px, double cu_px, int width_px,
                     CellPoint point) {
  Mask mask(spec, 0);
  const double offset = point == CellPoint::kCenter ? 0.5 : 0.0;
  for (int row = 0; row < spec.rows; ++row) {
    const double z = spec.z_min_m + (row + offset) * spec.resolution_m;
    if (!(z > 0)) continue;
    std::uint8_t* out = mask.row_data(row);
    if (!(fu_px > 0)) {  // not monotone in x: test every cell
      for (int col = 0; col < spec.cols; ++col)
        out[col] = InView(spec.x_min_m + (col + offset) * spec.resolution_m, z, fu_px, cu_px, width_px);
      continue;
    }
    const ColumnSpan run = VisibleRun(spec, z, offset, fu_px, cu_px, width_px);
    std::fill(out + run.begin, out + run.end, std::uint8_t{1});
  }
  return mask;
}

std::vector<ColumnSpan> FieldOfViewSpans(const GridSpec& spec, double fu_px, double cu_px, int width_px,
                                         CellPoint point) {
  std::vector<ColumnSpan> spans(static_cast<std::size_t>(std::max(spec.rows, 0)));
  const double offset = point == CellPoint::kCenter ? 0.5 : 0.0;
  if (!(fu_px > 0)) {
    const Mask mask = FieldOfViewMask(spec, fu_px, cu_px, width_px, point);
    for (int row = 0; row < spec.rows; ++row) {
      const std::uint8_t* in = mask.row_data(row);
      int begin = 0, end = spec.cols;
      while (begin < end && in[begin] == 0) ++begin;
      while (end > begin && in[end - 1] == 0) --end;
      spans[row] = {begin, end};
    }
    return spans;
  }
  for (int row = 0; row < spec.rows; ++row) {
    const double z = spec.z_min_m + (row + offset) * spec.resolution_m;
    if (z > 0) spans[row] = VisibleRun(spec, z, offset, fu_px, cu_px, width_px);
  }
  return spans;
}

void MarkFieldOfView(const GridSpec& spec, const geom::Affine2& camera_from_grid, double fu_px,
                     double cu_px, int width_px, Mask* mask) {
  for (int row = 0; row < spec.rows; ++row) {
    std::uint8_t* out = mask->row_data(row);
    const double z_grid = spec.CenterZ(row);
    for (int col = 0; col < spec.cols; ++col) {
      const geom::Point2 c = camera_from_grid(geom::Point2(spec.CenterX(col), z_grid));
      if (c.y() > 0 && InView(c.x(), c.y(), fu_px, cu_px, width_px)) out[col] = 1;
    }
  }
}

}  // namespace bev::visibility
