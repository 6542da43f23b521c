#pragma once

#include <array>
#include <cstddef>
#include <memory>
#include <span>
#include <vector>

#include "geom/polygon.h"

namespace bev::geom {

// A quadrilateral given by its 4 vertices in order (either orientation).
using Quad = std::array<Point2, 4>;

// One polygon offered to the index, in world (x, y) metres.
struct IndexedPolygon {
  Polygon2 polygon;
  int class_index = 0;
  bool valid = true;  // the reader's verdict; GEOS re-checks it
};

// The result of a window query.
struct PolygonQuery {
  std::vector<int> ids;  // valid polygons whose envelope meets the window's
  int num_invalid = 0;   // invalid polygons whose envelope meets it (skipped)
};

// A spatial index over the map polygons of one location, built once (GEOS
// STRtree, node capacity 10, one tree per class, insertion in input order).
// A polygon is skipped, and counted, when its `valid` flag is false, it has
// fewer than 3 exterior vertices, or GEOSisValid rejects it.
//
// Thread-safety: after construction the index is immutable and every const
// method may be called from many threads at once. The trees are built in the
// constructor (GEOS builds lazily on first query, which would race), and each
// thread uses its own GEOS context for queries and intersections.
class PolygonIndex {
 public:
  explicit PolygonIndex(std::span<const IndexedPolygon> polygons);
  ~PolygonIndex();
  PolygonIndex(const PolygonIndex&) = delete;
  PolygonIndex& operator=(const PolygonIndex&) = delete;

  int num_polygons() const { return static_cast<int>(polygons_.size()); }
  int num_invalid() const { return num_invalid_; }
  const Polygon2& polygon(int id) const { return polygons_[id].polygon; }
  int class_index(int id) const { return polygons_[id].class_index; }
  bool valid(int id) const { return geoms_[id] != nullptr; }

  // Polygons of class `class_index` whose envelope intersects the envelope of
  // `world_window`, in GEOS STRtree traversal order (which is the order the
  // reference's Shapely STRtree returns them in).
  PolygonQuery Query(int class_index, const Quad& world_window) const;

  // Polygon `id` intersected with `world_window` (GEOS overlay), split into its
  // polygonal parts; line or point parts of a mere touch are dropped. Rings
  // keep GEOS's vertex order, without the closing repeat.
  std::vector<Polygon2> ClipToQuad(int id, const Quad& world_window) const;

 private:
  struct Impl;
  std::vector<IndexedPolygon> polygons_;
  std::vector<void*> geoms_;  // GEOSGeometry*, nullptr when skipped
  std::unique_ptr<Impl> impl_;
  int num_invalid_ = 0;
};

// `polygon` intersected with `quad` by GEOS; polygonal parts only. An invalid
// input polygon gives an empty result.
std::vector<Polygon2> ClipPolygonToQuad(const Polygon2& polygon, const Quad& quad);

// The same for an axis-aligned rectangle [x_min, x_max) x [y_min, y_max).
std::vector<Polygon2> ClipPolygonToRect(const Polygon2& polygon, double x_min, double y_min,
                                        double x_max, double y_max);

}  // namespace bev::geom
