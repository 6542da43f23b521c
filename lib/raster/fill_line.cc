#include "raster/fill_line.h"

#include <algorithm>
#include <cmath>

namespace bev::raster {
namespace {

// Squared distance from p to the segment [a, b].
double SegmentDistance2(double px, double pz, double ax, double az, double bx, double bz) {
  const double dx = bx - ax, dz = bz - az;
  const double length2 = dx * dx + dz * dz;
  double t = length2 > 0 ? ((px - ax) * dx + (pz - az) * dz) / length2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  const double ex = ax + t * dx - px, ez = az + t * dz - pz;
  return ex * ex + ez * ez;
}

// First index whose cell centre is >= v, clamped to [0, count]: a far (but
// finite) vertex must not overflow the integer cast.
long FirstCentreAtOrAfter(double v, double min_m, double resolution_m, int count) {
  const double index = std::ceil((v - min_m) / resolution_m - 0.5);
  return static_cast<long>(std::clamp(index, 0.0, static_cast<double>(count)));
}

}  // namespace

template <typename Bits>
void OrPolyline(const Polyline& line, double width_m, Bits bits, Grid<Bits>* label) {
  if (line.empty() || !(width_m >= 0)) return;
  for (const geom::Point2& p : line)
    if (!std::isfinite(p.x()) || !std::isfinite(p.y())) return;
  const GridSpec& spec = label->spec();
  const double half = 0.5 * width_m;
  const double half2 = half * half;
  const std::size_t segments = line.size() == 1 ? 1 : line.size() - 1;
  for (std::size_t s = 0; s < segments; ++s) {
    const geom::Point2& a = line[s];
    const geom::Point2& b = line.size() == 1 ? line[0] : line[s + 1];
    // The cells whose centres can be within `half` of the segment.
    const double r = spec.resolution_m;
    const long col0 = FirstCentreAtOrAfter(std::min(a.x(), b.x()) - half, spec.x_min_m, r, spec.cols);
    const long col1 = std::min<long>(
        spec.cols, FirstCentreAtOrAfter(std::max(a.x(), b.x()) + half, spec.x_min_m, r, spec.cols) + 1);
    const long row0 = FirstCentreAtOrAfter(std::min(a.y(), b.y()) - half, spec.z_min_m, r, spec.rows);
    const long row1 = std::min<long>(
        spec.rows, FirstCentreAtOrAfter(std::max(a.y(), b.y()) + half, spec.z_min_m, r, spec.rows) + 1);
    for (long row = row0; row < row1; ++row) {
      const double z = spec.CenterZ(static_cast<int>(row));
      Bits* out = label->row_data(static_cast<int>(row));
      for (long col = col0; col < col1; ++col)
        if (SegmentDistance2(spec.CenterX(static_cast<int>(col)), z, a.x(), a.y(), b.x(), b.y()) <= half2)
          out[col] |= bits;
    }
  }
}

template void OrPolyline<std::uint8_t>(const Polyline&, double, std::uint8_t, Grid<std::uint8_t>*);
template void OrPolyline<std::uint16_t>(const Polyline&, double, std::uint16_t, Grid<std::uint16_t>*);
template void OrPolyline<std::uint64_t>(const Polyline&, double, std::uint64_t, Grid<std::uint64_t>*);

}  // namespace bev::raster
