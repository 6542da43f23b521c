#include "geom/polygon_index.h"

#include <geos_c.h>

#include <algorithm>
#include <cstdint>
#include <limits>

#include "core/check.h"
#include "geom/geos_context.h"
#include "geom/geos_geometry.h"

namespace bev::geom {
namespace {

GEOSContextHandle_t Context() { return geom::ThreadGeosContext(); }

// A closed GEOS ring from an open ring; nullptr when GEOS refuses it.
GEOSGeometry* MakeRing(GEOSContextHandle_t ctx, const Ring& ring) {
  if (ring.size() < 3) return nullptr;
  std::vector<double> xy;
  xy.reserve(2 * (ring.size() + 1));
  for (const Point2& p : ring) {
    xy.push_back(p.x());
    xy.push_back(p.y());
  }
  xy.push_back(ring.front().x());
  xy.push_back(ring.front().y());
  GEOSCoordSequence* seq =
      GEOSCoordSeq_copyFromBuffer_r(ctx, xy.data(), ring.size() + 1, /*hasZ=*/0, /*hasM=*/0);
  if (seq == nullptr) return nullptr;
  return GEOSGeom_createLinearRing_r(ctx, seq);  // takes ownership of seq, even on failure
}

GEOSGeometry* MakePolygon(GEOSContextHandle_t ctx, const Polygon2& polygon) {
  GEOSGeometry* shell = MakeRing(ctx, polygon.exterior);
  if (shell == nullptr) return nullptr;
  std::vector<GEOSGeometry*> holes;
  for (const Ring& hole : polygon.holes) {
    GEOSGeometry* ring = MakeRing(ctx, hole);
    if (ring == nullptr) {
      GEOSGeom_destroy_r(ctx, shell);
      for (GEOSGeometry* h : holes) GEOSGeom_destroy_r(ctx, h);
      return nullptr;
    }
    holes.push_back(ring);
  }
  return GEOSGeom_createPolygon_r(ctx, shell, holes.data(), static_cast<unsigned>(holes.size()));
}

// The quad as a polygon. For a BEV window built from Shapely's box() the
// caller passes the vertices in box()'s order, so the overlay sees the same
// ring as the reference does.
GEOSGeometry* MakeQuad(GEOSContextHandle_t ctx, const Quad& quad) {
  Polygon2 p;
  p.exterior.assign(quad.begin(), quad.end());
  GEOSGeometry* g = MakePolygon(ctx, p);
  BEV_CHECK(g != nullptr);
  return g;
}

Ring ReadRing(GEOSContextHandle_t ctx, const GEOSGeometry* ring) {
  const GEOSCoordSequence* seq = GEOSGeom_getCoordSeq_r(ctx, ring);
  unsigned size = 0;
  BEV_CHECK(seq != nullptr && GEOSCoordSeq_getSize_r(ctx, seq, &size) == 1);
  Ring out;
  // Drop the closing repeat of the first vertex.
  for (unsigned i = 0; i + 1 < size; ++i) {
    double x = 0, y = 0;
    BEV_CHECK(GEOSCoordSeq_getXY_r(ctx, seq, i, &x, &y) == 1);
    out.emplace_back(x, y);
  }
  return out;
}

void CollectPolygons(GEOSContextHandle_t ctx, const GEOSGeometry* g, std::vector<Polygon2>* out) {
  if (GEOSisEmpty_r(ctx, g) == 1) return;
  const int type = GEOSGeomTypeId_r(ctx, g);
  if (type == GEOS_POLYGON) {
    Polygon2 p;
    p.exterior = ReadRing(ctx, GEOSGetExteriorRing_r(ctx, g));
    const int num_holes = GEOSGetNumInteriorRings_r(ctx, g);
    for (int i = 0; i < num_holes; ++i)
      p.holes.push_back(ReadRing(ctx, GEOSGetInteriorRingN_r(ctx, g, i)));
    out->push_back(std::move(p));
  } else if (type == GEOS_MULTIPOLYGON || type == GEOS_GEOMETRYCOLLECTION) {
    const int n = GEOSGetNumGeometries_r(ctx, g);
    for (int i = 0; i < n; ++i) CollectPolygons(ctx, GEOSGetGeometryN_r(ctx, g, i), out);
  }
  // Points and lines (a window that only touches the polygon) carry no area.
}

std::vector<Polygon2> Intersect(GEOSContextHandle_t ctx, const GEOSGeometry* polygon,
                                const Quad& quad) {
  GEOSGeometry* window = MakeQuad(ctx, quad);
  GEOSGeometry* clipped = GEOSIntersection_r(ctx, polygon, window);
  GEOSGeom_destroy_r(ctx, window);
  std::vector<Polygon2> out;
  if (clipped == nullptr) return out;  // GEOS topology failure: nothing drawable
  CollectPolygons(ctx, clipped, &out);
  GEOSGeom_destroy_r(ctx, clipped);
  return out;
}

GEOSGeometry* EnvelopeBox(GEOSContextHandle_t ctx, const Ring& ring) {
  double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
  for (const Point2& p : ring) {
    x0 = std::min(x0, p.x());
    y0 = std::min(y0, p.y());
    x1 = std::max(x1, p.x());
    y1 = std::max(y1, p.y());
  }
  if (ring.empty()) return nullptr;
  return GEOSGeom_createRectangle_r(ctx, x0, y0, x1, y1);
}

}  // namespace

GEOSGeometry* MakeGeosPolygon(GEOSContextHandle_t ctx, const Polygon2& polygon) {
  return MakePolygon(ctx, polygon);
}
Ring ReadGeosRing(GEOSContextHandle_t ctx, const GEOSGeometry* ring) { return ReadRing(ctx, ring); }
void CollectGeosPolygons(GEOSContextHandle_t ctx, const GEOSGeometry* g, std::vector<Polygon2>* out) {
  CollectPolygons(ctx, g, out);
}

struct PolygonIndex::Impl {
  // Per class: the tree of valid polygons and the tree of skipped ones (kept
  // apart so that the valid tree's shape, hence its query order, is the
  // reference's, which drops invalid polygons before building).
  std::vector<GEOSSTRtree*> valid_trees;
  std::vector<GEOSSTRtree*> invalid_trees;
  std::vector<GEOSGeometry*> invalid_envelopes;
};

PolygonIndex::PolygonIndex(std::span<const IndexedPolygon> polygons)
    : polygons_(polygons.begin(), polygons.end()),
      geoms_(polygons_.size(), nullptr),
      impl_(std::make_unique<Impl>()) {
  GEOSContextHandle_t ctx = Context();
  int num_classes = 0;
  for (const IndexedPolygon& p : polygons_) {
    BEV_CHECK(p.class_index >= 0);
    num_classes = std::max(num_classes, p.class_index + 1);
  }
  for (int c = 0; c < num_classes; ++c) {
    impl_->valid_trees.push_back(GEOSSTRtree_create_r(ctx, 10));
    impl_->invalid_trees.push_back(GEOSSTRtree_create_r(ctx, 10));
  }
  for (int id = 0; id < num_polygons(); ++id) {
    const IndexedPolygon& p = polygons_[id];
    GEOSGeometry* g = p.valid ? MakePolygon(ctx, p.polygon) : nullptr;
    if (g != nullptr && GEOSisValid_r(ctx, g) != 1) {
      GEOSGeom_destroy_r(ctx, g);
      g = nullptr;
    }
    if (g != nullptr) {
      geoms_[id] = g;
      GEOSSTRtree_insert_r(ctx, impl_->valid_trees[p.class_index], g, StrTreeItem(id));
      continue;
    }
    ++num_invalid_;
    if (GEOSGeometry* box = EnvelopeBox(ctx, p.polygon.exterior)) {
      impl_->invalid_envelopes.push_back(box);
      GEOSSTRtree_insert_r(ctx, impl_->invalid_trees[p.class_index], box, StrTreeItem(id));
    }
  }
  // GEOS builds a tree on its first query; do it here, single-threaded, so that
  // later concurrent queries only read.
  GEOSGeometry* probe = GEOSGeom_createRectangle_r(ctx, 0, 0, 1, 1);
  std::vector<int> ignored;
  for (GEOSSTRtree* tree : impl_->valid_trees)
    GEOSSTRtree_query_r(ctx, tree, probe, CollectStrTreeId, &ignored);
  for (GEOSSTRtree* tree : impl_->invalid_trees)
    GEOSSTRtree_query_r(ctx, tree, probe, CollectStrTreeId, &ignored);
  GEOSGeom_destroy_r(ctx, probe);
}

PolygonIndex::~PolygonIndex() {
  // A context of its own: an index with static storage may outlive the
  // destroying thread's thread_local context.
  GeosContext context;
  GEOSContextHandle_t ctx = context.get();
  for (GEOSSTRtree* tree : impl_->valid_trees) GEOSSTRtree_destroy_r(ctx, tree);
  for (GEOSSTRtree* tree : impl_->invalid_trees) GEOSSTRtree_destroy_r(ctx, tree);
  for (GEOSGeometry* g : impl_->invalid_envelopes) GEOSGeom_destroy_r(ctx, g);
  for (void* g : geoms_)
    if (g != nullptr) GEOSGeom_destroy_r(ctx, static_cast<GEOSGeometry*>(g));
}

PolygonQuery PolygonIndex::Query(int class_index, const Quad& world_window) const {
  PolygonQuery out;
  if (class_index < 0 || class_index >= static_cast<int>(impl_->valid_trees.size())) return out;
  GEOSContextHandle_t ctx = Context();
  GEOSGeometry* window = MakeQuad(ctx, world_window);
  GEOSSTRtree_query_r(ctx, impl_->valid_trees[class_index], window, CollectStrTreeId, &out.ids);
  std::vector<int> invalid;
  GEOSSTRtree_query_r(ctx, impl_->invalid_trees[class_index], window, CollectStrTreeId, &invalid);
  out.num_invalid = static_cast<int>(invalid.size());
  GEOSGeom_destroy_r(ctx, window);
  return out;
}

std::vector<Polygon2> PolygonIndex::ClipToQuad(int id, const Quad& world_window) const {
  BEV_CHECK(id >= 0 && id < num_polygons());
  if (geoms_[id] == nullptr) return {};
  return Intersect(Context(), static_cast<const GEOSGeometry*>(geoms_[id]), world_window);
}

std::vector<Polygon2> ClipPolygonToQuad(const Polygon2& polygon, const Quad& quad) {
  GEOSContextHandle_t ctx = Context();
  GEOSGeometry* g = MakePolygon(ctx, polygon);
  if (g == nullptr) return {};
  std::vector<Polygon2> out;
  if (GEOSisValid_r(ctx, g) == 1) out = Intersect(ctx, g, quad);
  GEOSGeom_destroy_r(ctx, g);
  return out;
}

std::vector<Polygon2> ClipPolygonToRect(const Polygon2& polygon, double x_min, double y_min,
                                        double x_max, double y_max) {
  // Shapely box() order: (max, min), (max, max), (min, max), (min, min).
  return ClipPolygonToQuad(polygon, Quad{Point2(x_max, y_min), Point2(x_max, y_max),
                                         Point2(x_min, y_max), Point2(x_min, y_min)});
}

}  // namespace bev::geom
