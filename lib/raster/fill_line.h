#pragma once

#include <cstdint>
#include <vector>

#include "core/grid.h"
#include "core/grid_spec.h"
#include "geom/polygon.h"

namespace bev::raster {

// Polylines in BEV metres, in the plane of GridSpec (x = columns, z = rows).
using Polyline = std::vector<geom::Point2>;

// The default line rule (views-and-layers.md): a cell is set when its CENTRE
// lies within width_m / 2 of the polyline, i.e. of any of its segments
// (distance <= half width: a centre exactly at the half width is in). A
// polyline of one vertex is a disc of that radius; one with a non-finite
// vertex sets nothing. Parts outside the grid are ignored. Cost: per
// segment, the cells of its bounding box grown by the half width.
template <typename Bits>
void OrPolyline(const Polyline& line, double width_m, Bits bits, Grid<Bits>* label);

extern template void OrPolyline<std::uint8_t>(const Polyline&, double, std::uint8_t, Grid<std::uint8_t>*);
extern template void OrPolyline<std::uint16_t>(const Polyline&, double, std::uint16_t, Grid<std::uint16_t>*);
extern template void OrPolyline<std::uint64_t>(const Polyline&, double, std::uint64_t, Grid<std::uint64_t>*);

}  // namespace bev::raster
