#pragma once

#include <span>
#include <vector>

#include "geom/polygon.h"

namespace bev::geom {

// An axis-aligned rectangle [x_min, x_max] x [y_min, y_max] (closed: a point
// on its edge is inside), in whatever 2-D frame its owner states.
struct Rect {
  double x_min = 0, y_min = 0, x_max = 0, y_max = 0;
  Rect Grown(double margin) const { return {x_min - margin, y_min - margin, x_max + margin, y_max + margin}; }
};

// A polyline; `closed`: its last vertex joins its first (the closing edge is
// part of it; the first vertex is not repeated at the end).
struct Polyline2 {
  std::vector<Point2> points;
  bool closed = false;
};

// The parts of `line` inside `rect`, in order along the line. A part that is
// cut at the rectangle's edge ends exactly on it (the cut coordinate is the
// edge's value, not a rounded interpolation). A closed line entirely inside
// stays one closed part; a closed line that leaves the rectangle gives open
// parts, the one through its first vertex joined across it. A line that
// leaves and re-enters gives one part per stay inside. Parts of zero length
// (a touch at a point) and repeated consecutive vertices are dropped; so is
// every part of a line with a non-finite vertex. Cost: linear in vertices.
std::vector<Polyline2> ClipPolylineToRect(std::span<const Point2> line, bool closed, const Rect& rect);

// Total length (a closed line's includes its closing edge).
double PolylineLength(const Polyline2& line);

// `n` >= 2 points equally spaced by arc length along `line`, the first and the
// last at its ends: a closed line is walked from its first vertex around back
// to it, so its first and last points coincide (MapTR's fixed-number
// sampling of a closed polyline). A line of zero length gives n copies of its
// first vertex.
std::vector<Point2> ResamplePolyline(const Polyline2& line, int n);

// The outline of the union of polygons: one entry per connected part of the
// union, its rings (the exterior first, then the holes; open rings, GEOS's
// vertex order) and the indices of the input polygons inside it (ascending).
struct UnionOutline {
  std::vector<Ring> rings;
  std::vector<int> members;
};
// GEOS unary union of `polygons` (each must be valid; invalid ones are
// skipped), snap-rounded to a grid of `grid_m` (> 0; GEOS OverlayNG): real
// maps have T-junctions (a vertex of one polygon on, but by floating point
// not exactly on, its neighbour's edge) that an exact union turns into
// sliver holes and spikes a few metres long and microns wide; snapping
// vertices to a 0.1 mm grid closes them. Output vertices lie on that grid.
// Where GEOS fails on the union (a topology error) every polygon is its own
// part, so an outline is never lost, only not merged.
inline constexpr double kUnionGridM = 1e-3;
std::vector<UnionOutline> UnionOutlines(std::span<const Polygon2> polygons, double grid_m = kUnionGridM);

}  // namespace bev::geom
