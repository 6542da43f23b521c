#pragma once

#include <cstdint>
#include <vector>

#include "core/grid.h"
#include "core/grid_spec.h"
#include "geom/polygon.h"

namespace bev::raster {

// Polygons here are in BEV metres: Point2 = (camera x, camera z), the plane of
// GridSpec. Parts outside the grid are ignored; a polygon (or ring) with a
// non-finite vertex fills nothing.

// A run of cells [col_begin, col_end) of one row.
struct Span {
  int row = 0;
  int col_begin = 0;
  int col_end = 0;
};

// Appends the runs of cells whose CENTRE lies inside `polygon` by the even-odd
// rule over the exterior and every hole (so concave outlines and holes are
// exact). A centre on an edge is inside when the edge is the left or lower
// one of the run: the crossing rule is half-open in z, and a run covers
// centres in [x_enter, x_exit). Cost O(edges + rows + crossings log
// crossings), counting only the crossings of edges that reach over the grid
// (an edge wholly beside it is counted per row): a huge map polygon costs
// its edge count, not rows * edges.
void PolygonSpans(const geom::Polygon2& polygon, const GridSpec& spec, std::vector<Span>* spans);

// Sets every cell of `mask` whose centre is inside `polygon` to `value`.
void FillPolygon(const geom::Polygon2& polygon, std::uint8_t value, Mask* mask);

// ORs `bits` into every cell of `label` whose centre is inside `polygon`.
void OrPolygon(const geom::Polygon2& polygon, std::uint16_t bits, LabelBits* label);

// The reference's render_polygon: vertices to grid units (p - [x_min, z_min]) /
// res, rounded half to even (np.round), int32, then OpenCV fillConvexPoly with
// `value` (8-connected, no shift). Cell (r, c) stands for its lower corner.
// Concave rings are filled wrongly, exactly as the reference does.
void FillConvexPolyRoddick(const geom::Ring& ring, std::uint8_t value, Mask* mask);

// The reference's render_shapely_polygon for one polygon: the exterior with 1,
// then each hole with 0 (a hole clears its whole convex area, including cells
// set by earlier polygons of the same layer). Rings are passed closed (first
// vertex repeated), as Shapely hands them to the reference.
void FillPolygonRoddick(const geom::Polygon2& polygon, Mask* mask);

}  // namespace bev::raster
