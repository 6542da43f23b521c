#include "geom/polyline.h"

#include <geos_c.h>

#include <algorithm>
#include <cmath>

#include "geom/geos_context.h"
#include "geom/geos_geometry.h"

namespace bev::geom {
namespace {

// Which edge of the rectangle a clip parameter came from: the cut point takes
// that edge's coordinate exactly.
enum class Edge { kNone, kXMin, kXMax, kYMin, kYMax };

struct SegmentClip {
  double t0 = 0, t1 = 1;
  Edge edge0 = Edge::kNone, edge1 = Edge::kNone;
};

// Liang-Barsky: the parameter range of a + t (b - a), t in [0, 1], inside the
// rectangle; false when none.
bool ClipSegment(const Point2& a, const Point2& b, const Rect& r, SegmentClip* clip) {
  const double dx = b.x() - a.x(), dy = b.y() - a.y();
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {a.x() - r.x_min, r.x_max - a.x(), a.y() - r.y_min, r.y_max - a.y()};
  const Edge edges[4] = {Edge::kXMin, Edge::kXMax, Edge::kYMin, Edge::kYMax};
  SegmentClip c;
  for (int k = 0; k < 4; ++k) {
    if (p[k] == 0) {
      if (q[k] < 0) return false;  // parallel to this edge and outside it
      continue;
    }
    const double t = q[k] / p[k];
    if (p[k] < 0) {
      if (t > c.t0) c.t0 = t, c.edge0 = edges[k];
    } else if (t < c.t1) {
      c.t1 = t, c.edge1 = edges[k];
    }
  }
  if (c.t0 > c.t1) return false;
  *clip = c;
  return true;
}

Point2 PointAt(const Point2& a, const Point2& b, double t, Edge edge, const Rect& r) {
  if (edge == Edge::kNone) return t == 0 ? a : b;
  Point2 p = a + t * (b - a);
  switch (edge) {
    case Edge::kXMin: p.x() = r.x_min; break;
    case Edge::kXMax: p.x() = r.x_max; break;
    case Edge::kYMin: p.y() = r.y_min; break;
    case Edge::kYMax: p.y() = r.y_max; break;
    case Edge::kNone: break;
  }
  // The interpolated other coordinate may overshoot by an ulp at a corner.
  p.x() = std::clamp(p.x(), r.x_min, r.x_max);
  p.y() = std::clamp(p.y(), r.y_min, r.y_max);
  return p;
}

void AppendDistinct(std::vector<Point2>* points, const Point2& p) {
  if (points->empty() || points->back() != p) points->push_back(p);
}

}  // namespace

std::vector<Polyline2> ClipPolylineToRect(std::span<const Point2> line, bool closed, const Rect& rect) {
  std::vector<Polyline2> parts;
  if (line.size() < 2) return parts;
  for (const Point2& p : line)
    if (!std::isfinite(p.x()) || !std::isfinite(p.y())) return parts;
  const std::size_t n = line.size();
  const std::size_t segments = closed ? n : n - 1;
  bool all_inside = true;
  // Whether the current part runs on from the previous segment's end vertex.
  bool continuing = false;
  bool first_part_at_start = false;  // the first part begins at vertex 0
  bool last_part_at_end = false;     // the last part ends at the last segment's end
  std::vector<Point2> current;
  const auto close_part = [&] {
    if (current.size() >= 2) parts.push_back({std::move(current), false});
    current.clear();
  };
  for (std::size_t s = 0; s < segments; ++s) {
    const Point2& a = line[s];
    const Point2& b = line[(s + 1) % n];
    SegmentClip clip;
    if (!ClipSegment(a, b, rect, &clip)) {
      all_inside = false;
      close_part();
      continuing = false;
      continue;
    }
    const bool starts_at_vertex = clip.t0 == 0 && clip.edge0 == Edge::kNone;
    const bool ends_at_vertex = clip.t1 == 1 && clip.edge1 == Edge::kNone;
    if (!starts_at_vertex || !ends_at_vertex) all_inside = false;
    if (!(continuing && starts_at_vertex)) {
      close_part();
      if (s == 0 && starts_at_vertex) first_part_at_start = true;
      AppendDistinct(&current, PointAt(a, b, clip.t0, clip.edge0, rect));
    }
    AppendDistinct(&current, PointAt(a, b, clip.t1, clip.edge1, rect));
    continuing = ends_at_vertex;
    if (s + 1 == segments) last_part_at_end = ends_at_vertex;
  }
  if (closed && all_inside) {
    std::vector<Point2> ring;
    for (const Point2& p : line) AppendDistinct(&ring, p);
    if (ring.size() > 1 && ring.back() == ring.front()) ring.pop_back();
    parts.clear();
    if (ring.size() >= 2) parts.push_back({std::move(ring), true});
    return parts;
  }
  close_part();
  // A ring cut open: its first part continues its last one through vertex 0.
  if (closed && first_part_at_start && last_part_at_end && parts.size() >= 2 &&
      parts.back().points.back() == parts.front().points.front()) {
    std::vector<Point2> joined = std::move(parts.back().points);
    for (std::size_t i = 1; i < parts.front().points.size(); ++i) joined.push_back(parts.front().points[i]);
    parts.pop_back();
    parts.front().points = std::move(joined);
  }
  return parts;
}

double PolylineLength(const Polyline2& line) {
  double length = 0;
  const std::size_t n = line.points.size();
  for (std::size_t i = 1; i < n; ++i) length += (line.points[i] - line.points[i - 1]).norm();
  if (line.closed && n > 1) length += (line.points.front() - line.points.back()).norm();
  return length;
}

std::vector<Point2> ResamplePolyline(const Polyline2& line, int n) {
  std::vector<Point2> points = line.points;
  if (points.empty() || n < 2) return {};
  if (line.closed) points.push_back(points.front());
  std::vector<double> along(points.size(), 0.0);  // arc length at each vertex
  for (std::size_t i = 1; i < points.size(); ++i) along[i] = along[i - 1] + (points[i] - points[i - 1]).norm();
  const double total = along.back();
  std::vector<Point2> out;
  out.reserve(n);
  out.push_back(points.front());
  std::size_t seg = 1;
  for (int k = 1; k + 1 < n; ++k) {
    const double s = total * k / (n - 1);
    while (seg + 1 < points.size() && along[seg] < s) ++seg;
    const double length = along[seg] - along[seg - 1];
    const double t = length > 0 ? (s - along[seg - 1]) / length : 0.0;
    out.push_back(points[seg - 1] + std::clamp(t, 0.0, 1.0) * (points[seg] - points[seg - 1]));
  }
  out.push_back(points.back());
  return out;
}

std::vector<UnionOutline> UnionOutlines(std::span<const Polygon2> polygons, double grid_m) {
  GEOSContextHandle_t ctx = ThreadGeosContext();
  std::vector<GEOSGeometry*> geoms;
  std::vector<int> index_of;  // geoms[g] is polygons[index_of[g]]
  for (std::size_t i = 0; i < polygons.size(); ++i) {
    GEOSGeometry* g = MakeGeosPolygon(ctx, polygons[i]);
    if (g == nullptr) continue;
    if (GEOSisValid_r(ctx, g) != 1) {
      GEOSGeom_destroy_r(ctx, g);
      continue;
    }
    geoms.push_back(g);
    index_of.push_back(static_cast<int>(i));
  }
  std::vector<UnionOutline> out;
  if (geoms.empty()) return out;
  const auto outline_of = [](const Polygon2& p) {
    UnionOutline o;
    o.rings.push_back(p.exterior);
    o.rings.insert(o.rings.end(), p.holes.begin(), p.holes.end());
    return o;
  };
  // Points strictly inside each input, to find the part that holds it.
  std::vector<GEOSGeometry*> inner_points;
  for (GEOSGeometry* g : geoms) inner_points.push_back(GEOSPointOnSurface_r(ctx, g));
  // The collection takes ownership of the polygons.
  GEOSGeometry* collection = GEOSGeom_createCollection_r(ctx, GEOS_GEOMETRYCOLLECTION, geoms.data(),
                                                         static_cast<unsigned>(geoms.size()));
  GEOSGeometry* merged = collection != nullptr ? GEOSUnaryUnionPrec_r(ctx, collection, grid_m) : nullptr;
  std::vector<Polygon2> parts;
  const int merged_type = merged != nullptr ? GEOSGeomTypeId_r(ctx, merged) : -1;
  // Polygons union to a Polygon or a MultiPolygon, whose parts are the
  // outlines in order; anything else is treated as a failure.
  if (merged_type == GEOS_POLYGON || merged_type == GEOS_MULTIPOLYGON)
    CollectGeosPolygons(ctx, merged, &parts);
  if (parts.empty()) {
    for (int i : index_of) {
      out.push_back(outline_of(polygons[i]));
      out.back().members = {i};
    }
  } else {
    const int num_parts = GEOSGetNumGeometries_r(ctx, merged);
    const bool single = merged_type == GEOS_POLYGON;
    for (const Polygon2& p : parts) out.push_back(outline_of(p));
    for (std::size_t g = 0; g < inner_points.size(); ++g) {
      int owner = 0;  // a single polygon owns every input
      if (!single && inner_points[g] != nullptr)
        for (int k = 0; k < num_parts && k < static_cast<int>(out.size()); ++k)
          if (GEOSIntersects_r(ctx, GEOSGetGeometryN_r(ctx, merged, k), inner_points[g]) == 1) {
            owner = k;
            break;
          }
      out[owner].members.push_back(index_of[g]);
    }
  }
  for (GEOSGeometry* p : inner_points)
    if (p != nullptr) GEOSGeom_destroy_r(ctx, p);
  if (merged != nullptr) GEOSGeom_destroy_r(ctx, merged);
  if (collection != nullptr) {
    GEOSGeom_destroy_r(ctx, collection);
  } else {
    for (GEOSGeometry* g : geoms) GEOSGeom_destroy_r(ctx, g);
  }
  return out;
}

}  // namespace bev::geom
